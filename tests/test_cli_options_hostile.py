"""Every option of every command under hostile values: refused at parse (one usage error) or
accepted as a finite number within bounds, never an exception, never nan, inf or 1e300.

Parse only (the command is not run): the checks that need a run (a folder given for a file, a
FIFO, /dev/zero) are bench/hostile.py's classes 4 and 12.
"""

import math
import os

import pytest
import typer.main
from hypothesis import given, settings
from hypothesis import strategies as st

from losavoid.cli.app import app
from losavoid.cli.errors import click

ROOT = typer.main.get_command(app)
HOSTILE = ["nan", "inf", "-inf", "1e300", "-1e300", "-1", "0", "9" * 30, "", "ünïcødé", "1e-320"]
PLACEHOLDER = {"scenario": "thesis-1", "spec": "thesis-1", "results": "r.parquet",
               "log": "log.mcap", "mocap": "udp://127.0.0.1:0", "suite": "smoke"}  # fmt: skip


def _numeric(p) -> bool:
    ann = getattr(getattr(p, "type_descriptor", None), "annotation", None)
    return ann in (int, float)


def _options():
    for name, cmd in ROOT.commands.items():
        for p in cmd.params:
            if p.param_type_name == "option" and not getattr(p, "is_flag", False):
                yield name, cmd, p


def _required(cmd, skip) -> list[str]:
    args = []
    for p in cmd.params:
        if p is skip or not p.required:
            continue
        value = PLACEHOLDER.get(p.name, "x")
        args += [value] if p.param_type_name == "argument" else [p.opts[0], value]
    return args


def _parse(name, cmd, p, value):
    """ctx.params after parsing, or None if the value was refused as a usage error."""
    args = [*_required(cmd, p), p.opts[0], value]
    try:
        ctx = cmd.make_context(name, args, parent=click.Context(ROOT))
    except click.ClickException:
        return None
    return ctx.params


OPTIONS = list(_options())
NUMERIC = [(n, c, p) for n, c, p in OPTIONS if _numeric(p)]


def test_every_numeric_option_is_validated():
    assert len(NUMERIC) > 30
    for name, _cmd, p in NUMERIC:
        bounded = p.callback is not None or (p.min is not None and p.max is not None)
        assert bounded, f"{name} {p.opts[0]}: a number without bounds"


@pytest.mark.parametrize(
    ("name", "cmd", "p"), NUMERIC, ids=[f"{n} {p.opts[0]}" for n, _, p in NUMERIC]
)
def test_numeric_options_refuse_non_finite_and_huge(name, cmd, p):
    for value in ("nan", "inf", "-inf", "1e300", "-1e300", "9" * 30):
        assert _parse(name, cmd, p, value) is None, f"{name} {p.opts[0]} {value} accepted"


@settings(max_examples=300, deadline=None)
@given(
    st.sampled_from(OPTIONS),
    st.one_of(
        st.sampled_from(HOSTILE),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.integers(-(10**40), 10**40).map(str),
        st.text(max_size=20),
    ),
)
def test_any_option_any_value_is_a_usage_error_or_a_sane_value(option, value):
    name, cmd, p = option
    if "\x00" in value:
        value = value.replace("\x00", "")
    params = _parse(name, cmd, p, value)  # raises nothing but a usage error
    if params is None:
        return
    for v in params.values():
        if isinstance(v, float):
            assert math.isfinite(v) and abs(v) < 1e7, (name, p.opts[0], value, v)
        elif isinstance(v, int) and not isinstance(v, bool):
            assert abs(v) < 2**63, (name, p.opts[0], value, v)


def test_a_usage_error_is_one_line_naming_the_option(tmp_path, capfd):
    import subprocess
    import sys

    p = subprocess.run(
        [sys.executable, "-m", "losavoid.cli.app", "robot", "thesis-1", "--ttl", "inf"],
        capture_output=True, text=True, env={**os.environ, "COLUMNS": "80"},
    )  # fmt: skip
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "--ttl" in lines[0] and "inf" in lines[0], p.stderr


def test_fail_inside_a_runtime_error_handler_prints_once(capsys):
    """fail() raised typer's Exit (a RuntimeError), and `except RuntimeError: fail(...)` around
    it printed a second line `error: 2`. Now fail() raises a SystemExit."""
    from losavoid.cli.errors import fail

    with pytest.raises(SystemExit) as info:
        try:
            fail("the real error")
        except RuntimeError as err:  # what the command handlers do
            fail(str(err))
    assert info.value.code == 2
    assert capsys.readouterr().err.count("error:") == 1
