"""The robot config file (``robot.json``): the firmware's settings for one robot.

JSON, ``{SECTION: {name: value}}`` with the sections and names of the firmware's
``config.py`` (``ROBOT``, ``PID``, ``LIMITS``, ``WATCHDOG``, ``LOOP``, ``DRIVER``, ``SAFETY``,
``KILL``); what the file leaves out keeps config.py's value. The board reads it at boot
(``main.py``), the virtual robot with ``--robot-config``, and the bring-up commands write
their results into it (``losavoid bringup ...``). Copy it to the board with
``mpremote cp robot.json :robot.json`` and reset.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from losavoid.io.atomic import write_text
from losavoid.io.outputs import OutputError, check_file_target, output_lock
from losavoid_fw import config as fw_config


class RobotConfigError(ValueError):
    """A robot config file that cannot be used; one line naming the file, field and value."""


def _check(data: object, where: str) -> dict:
    if not isinstance(data, dict):
        raise RobotConfigError(f"{where}: expected an object of sections, got {data!r}")
    for section, values in data.items():
        if section not in fw_config.SECTIONS:
            known = ", ".join(fw_config.SECTIONS)
            raise RobotConfigError(f"{where}: unknown section {section!r} (known: {known})")
        if not isinstance(values, dict):
            raise RobotConfigError(f"{where}: {section}: expected an object, got {values!r}")
        base = getattr(fw_config, section)
        for name, value in values.items():
            if name not in base:
                raise RobotConfigError(f"{where}: {section}.{name}: unknown setting")
            want = type(base[name])
            ok = isinstance(value, str) if want is str else _is_number(value)
            if not ok:
                raise RobotConfigError(
                    f"{where}: {section}.{name}: {value!r} is not a {want.__name__}"
                )
    return data


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def load(path: str | Path | None) -> dict:
    """The file's sections ({} for None or a file that does not exist yet)."""
    if path is None:
        return {}
    path = Path(path)
    if not path.exists():
        return {}
    try:
        text = path.read_text()
    except OSError as err:
        raise RobotConfigError(f"{path}: cannot read: {err.strerror}") from None
    try:
        data = json.loads(text, parse_constant=_refuse_constant)
    except (json.JSONDecodeError, ValueError) as err:
        raise RobotConfigError(f"{path}: not valid JSON: {err}") from None
    return _check(data, str(path))


def _refuse_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number a robot can use")


def section(cfg: dict, name: str) -> dict:
    """One section's values in force: config.py's, with the file's on top."""
    return fw_config.merged(getattr(fw_config, name), cfg.get(name, {}))


def update(path: str | Path, changes: dict) -> dict:
    """Write ``changes`` ({SECTION: {name: value}}) into the file, keeping everything else.

    Checked like a loaded file, written atomically under the output lock. Returns the new
    contents.
    """
    path = Path(path)
    try:
        check_file_target(path)
        with output_lock(path):
            data = load(path)
            for sec, values in changes.items():
                data.setdefault(sec, {}).update(values)
            _check(data, str(path))
            write_text(path, json.dumps(data, indent=2, sort_keys=True) + "\n")
    except OSError as err:
        raise RobotConfigError(f"{path}: cannot write: {err.strerror}") from None
    except OutputError as err:
        raise RobotConfigError(str(err)) from None
    return data
