"""Hostile input files into every loader: a clear one-line error or a valid result, quickly.

Loaders: scenario files (``load_scenario``), sweep files (``load_plan``) and certify
specs (``load_spec``). Each raises its own error type, one line, for anything wrong.
"""

import time

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from losavoid.certify.spec import SpecError, load_spec
from losavoid.cli.app import app
from losavoid.experiments.sweep_spec import SweepSpecError
from losavoid.experiments.trials import load_plan
from losavoid.io.yamlio import MAX_FILE_BYTES, MAX_QUOTED, shorten
from losavoid.scenario import ScenarioError, load_scenario

SCENARIO = """name: tiny
duration: 2.0
dt: 0.01
robot: {start: {x: 0.0, y: 0.0, heading: 0.0}, speed: 0.5}
avoidance: {gain: 1.5, detection_radius: 1.0}
obstacles:
  - {start: {x: 1.0, y: 0.05}}
"""

SWEEP = """name: tiny-sweep
base: thesis-1
fixed: {duration: 1.0}
axes:
  avoidance.gain: {values: [1.0, 2.0]}
trials: 2
seed: 1
"""

SPEC = """robot: {speed_min: 0.2, speed_max: 0.5, turn_rate_limit: 2.0}
obstacle: {speed_max: 0.02}
safety_distance: 0.3
detection_radius: 2.0
"""

# 9 ** 9 = 387,420,489 strings once the last anchor (&i) is expanded
LAUGHS = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [{','.join(['*' + chr(97 + i)] * 9)}]\n" for i in range(8)
)

LOADERS = {
    "scenario": (load_scenario, ScenarioError, SCENARIO, "name"),
    "sweep": (load_plan, SweepSpecError, SWEEP, "name"),
    "certify": (load_spec, SpecError, SPEC, "safety_distance"),
}


def _load(kind: str, path):
    """Load ``path`` with loader ``kind``: the result, or the loader's error (re-raised as is)."""
    loader, _error, _valid, _field = LOADERS[kind]
    return loader(path)


def _assert_clean_error(kind: str, path, seconds: float = 5.0) -> str:
    _loader, error, _valid, _field = LOADERS[kind]
    t0 = time.perf_counter()
    with pytest.raises(error) as info:
        _load(kind, path)
    assert time.perf_counter() - t0 < seconds
    msg = str(info.value)
    assert "\n" not in msg and len(msg) < 400, msg
    return msg


def _hostile(kind: str) -> dict[str, bytes]:
    _loader, _error, valid, field = LOADERS[kind]
    bomb = LAUGHS + valid.replace(f"{field}:", f"{field}: *i\n#", 1)
    return {
        "latin-1": ("# caf\xe9\n" + valid).encode("latin-1"),
        "utf-16": valid.encode("utf-16"),
        "binary": bytes(range(256)) * 4,
        "nested-lists": b"[" * 100_000,
        "nested-maps": b"{a: " * 100_000,
        "bomb-document": LAUGHS.encode(),
        "bomb-field": bomb.encode(),
        "duplicate": (valid + f"{field}: 1\n").encode(),
        "too-large": valid.encode() + b"#" * (MAX_FILE_BYTES + 1),
    }


@pytest.mark.parametrize("kind", sorted(LOADERS))
@pytest.mark.parametrize(
    "case",
    [
        "latin-1",
        "utf-16",
        "binary",
        "nested-lists",
        "nested-maps",
        "bomb-document",
        "bomb-field",
        "duplicate",
        "too-large",
    ],
)
def test_hostile_files_give_one_line_quickly(tmp_path, kind, case):
    path = tmp_path / f"{kind}.yaml"
    path.write_bytes(_hostile(kind)[case])
    msg = _assert_clean_error(kind, path)
    assert str(path) in msg
    expected = {
        "latin-1": "not UTF-8",
        "utf-16": "not UTF-8",
        "binary": "not UTF-8",
        "nested-lists": "nested",
        "nested-maps": "nested",
        "bomb-field": "alias",
        "duplicate": "twice",
        "too-large": "too large",
    }.get(case)
    if expected:
        assert expected in msg


def test_duplicate_key_names_both_lines(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(SCENARIO + "dt: 0.02\n")
    msg = _assert_clean_error("scenario", path)
    assert "'dt' given twice (first at line 3)" in msg and "line 8" in msg


def test_merge_keys_still_override(tmp_path):
    """``<<: *base`` then a key of one's own is not a duplicate."""
    path = tmp_path / "s.yaml"
    path.write_text(
        SCENARIO.replace(
            "avoidance: {gain: 1.5, detection_radius: 1.0}",
            "avoidance:\n  <<: {gain: 1.5, detection_radius: 1.0}\n  gain: 2.5",
        )
    )
    assert load_scenario(path).avoidance.gain == 2.5


@pytest.mark.parametrize(
    ("kind", "old", "new"),
    [
        ("scenario", "dt: 0.01", "dt: true"),
        ("scenario", "speed: 0.5}", "speed: 0.5, speed_limits: [false, 1.0]}"),
        ("sweep", "trials: 2", "trials: true"),
        ("sweep", "seed: 1", "seed: false"),
        ("certify", "safety_distance: 0.3", "safety_distance: true"),
    ],
)
def test_booleans_are_not_numbers(tmp_path, kind, old, new):
    path = tmp_path / "f.yaml"
    path.write_text(LOADERS[kind][2].replace(old, new))
    assert "true/false is not a number" in _assert_clean_error(kind, path)


def test_booleans_stay_values_where_a_field_takes_them(tmp_path):
    """A sweep's ``values`` may list booleans (a bool-valued parameter)."""
    from losavoid.experiments.sweep_spec import Axis

    assert Axis.model_validate({"values": [True, False]}).grid_size == 2


def test_quoted_values_are_capped():
    assert len(shorten("x" * 10**7)) <= MAX_QUOTED + 3
    assert len(shorten(list(range(10**6)))) < 40
    assert shorten(1.5) == "1.5"


def test_a_long_wrong_value_is_quoted_short(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(SCENARIO.replace("dt: 0.01", "dt: " + "9" * 100_000 + "x"))
    msg = _assert_clean_error("scenario", path)
    assert len(msg) < 300


def test_odd_names_raise_scenario_error():
    for name in ("x" * 5000, "a\0b"):
        with pytest.raises(ScenarioError):
            load_scenario(name)


def test_a_folder_is_not_a_scenario(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path)


# ----------------------------------------------------------------------------- properties

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**20), 10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20),
)
structures = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.one_of(st.text(max_size=10), st.integers()), inner, max_size=4),
    ),
    max_leaves=25,
)


def _mutations(valid: str):
    """A valid file's mapping with one key (at any depth) replaced by a random structure."""
    base = yaml.safe_load(valid)
    paths = []

    def walk(node, path):
        if isinstance(node, dict):
            for k, v in node.items():
                paths.append((*path, k))
                walk(v, (*path, k))
        elif isinstance(node, list):
            for i, v in enumerate(node):
                paths.append((*path, i))
                walk(v, (*path, i))

    walk(base, ())

    @st.composite
    def mutate(draw):
        data = yaml.safe_load(valid)
        path = draw(st.sampled_from(paths))
        node = data
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = draw(structures)
        return data

    return mutate()


@pytest.mark.parametrize("kind", sorted(LOADERS))
@settings(max_examples=40)
@given(data=st.binary(max_size=400))
def test_random_bytes_give_a_clear_error_or_a_result(tmp_path_factory, kind, data):
    path = tmp_path_factory.mktemp("b") / "f.yaml"
    path.write_bytes(data)
    _loader, error, _valid, _field = LOADERS[kind]
    try:
        _load(kind, path)
    except error as err:
        assert "\n" not in str(err) and len(str(err)) < 400


@pytest.mark.parametrize("kind", sorted(LOADERS))
@settings(max_examples=40)
@given(data=structures)
def test_random_yaml_structures_give_a_clear_error_or_a_result(tmp_path_factory, kind, data):
    path = tmp_path_factory.mktemp("y") / "f.yaml"
    path.write_text(yaml.safe_dump(data))
    _loader, error, _valid, _field = LOADERS[kind]
    try:
        _load(kind, path)
    except error as err:
        assert "\n" not in str(err) and len(str(err)) < 400


@pytest.mark.parametrize("kind", sorted(LOADERS))
@settings(max_examples=30)
@given(data=st.data())
def test_valid_files_with_one_field_randomised(tmp_path_factory, kind, data):
    doc = data.draw(_mutations(LOADERS[kind][2]))
    path = tmp_path_factory.mktemp("m") / "f.yaml"
    path.write_text(yaml.safe_dump(doc))
    _loader, error, _valid, _field = LOADERS[kind]
    try:
        _load(kind, path)
    except error as err:
        assert "\n" not in str(err) and len(str(err)) < 400


# ----------------------------------------------------------------------------- the CLI

runner = CliRunner()


@pytest.mark.parametrize(
    ("command", "name", "kind"),
    [("run", "s.yaml", "scenario"), ("sweep", "w.yaml", "sweep"), ("certify", "c.yaml", "certify")],
)
def test_cli_says_one_line_and_exits_2(tmp_path, command, name, kind):
    path = tmp_path / name
    path.write_bytes(_hostile(kind)["bomb-field"])
    args = [command, str(path)]
    if command != "certify":
        args += ["--out", str(tmp_path / "out")]
    t0 = time.perf_counter()
    res = runner.invoke(app, args)
    assert time.perf_counter() - t0 < 10
    assert res.exit_code == 2, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "alias" in lines[0]


def test_a_parameter_path_with_a_newline_is_quoted(tmp_path):
    """Found by the randomised test above: a path key holding a newline stays one line."""
    from losavoid.experiments.sweep_spec import SweepSpecError
    from losavoid.experiments.trials import load_plan

    path = tmp_path / "f.yaml"
    doc = {"name": "n", "base": "thesis-1", "fixed": {"\n": 1.0}, "trials": 2, "seed": 1}
    doc["axes"] = {"avoidance.gain": {"values": [1.0, 2.0]}}
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(SweepSpecError) as err:
        load_plan(path)
    assert "\n" not in str(err.value) and "fixed.'\\n'" in str(err.value)
