"""Reading YAML input files with one-line errors (scenario, sweep and certify files)."""

from __future__ import annotations

from pathlib import Path

import yaml


def read_yaml(path: str | Path, error: type[Exception]) -> object:
    """The parsed content of a YAML file; any problem raises ``error`` with one line.

    Messages: ``{path}: cannot read: {reason}`` and
    ``{path}: not valid YAML at line N: {problem}``.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise error(f"{path}: cannot read: {err.strerror}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise error(f"{path}: not valid YAML{where}: {problem}") from None
