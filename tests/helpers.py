"""Test helpers shared by several test modules."""

from losavoid.scenario import Scenario, load_scenario


def scenario_with(base: str | dict, **changes) -> Scenario:
    """A built-in scenario (or dict) with dotted-path changes, e.g. ``avoidance__gain=2``."""
    data = load_scenario(base).model_dump() if isinstance(base, str) else dict(base)
    for key, value in changes.items():
        node = data
        parts = key.split("__")
        for p in parts[:-1]:
            node = node[int(p)] if isinstance(node, list) else node[p]
        node[parts[-1]] = value
    return Scenario.model_validate(data)
