"""Test helpers shared by several test modules."""

import numpy as np

from losavoid.scenario import Scenario, load_scenario


def with_changes(data: dict, **changes) -> dict:
    """``data`` with path changes, e.g. ``avoidance__gain=2``, ``obstacles__0__radius=1``
    (changed in place and returned)."""
    for key, value in changes.items():
        node = data
        parts = key.split("__")
        for p in parts[:-1]:
            node = node[int(p)] if isinstance(node, list) else node[p]
        node[parts[-1]] = value
    return data


def scenario_with(base: str | dict, **changes) -> Scenario:
    """A built-in scenario (or dict) with dotted-path changes, e.g. ``avoidance__gain=2``."""
    data = load_scenario(base).model_dump() if isinstance(base, str) else dict(base)
    return Scenario.model_validate(with_changes(data, **changes))


def small_robot_spec(obstacle_speed: float = 0.01, gain: float = 1.0) -> dict:
    """A certify spec mapping: a small fast-turning robot (the certify tests' common spec)."""
    return {
        "robot": {
            "speed_min": 0.2,
            "speed_max": 0.5,
            "turn_rate_limit": 2.0,
            "tracking_turn_rate_bound": 0.2,
            "turn_rate_error": 0.05,
        },
        "obstacle": {"speed_max": obstacle_speed},
        "safety_distance": 0.3,
        "detection_radius": 2.0,
        "law": {"gain": gain, "dd": 0.5, "cd": 0.3, "lambda_v": 0.1},
    }


# the time-varying falsifier's settings, small enough for a test
SMALL_ADVERSARY = {
    "duration": 40.0,
    "estimate_grid": (40, 72),
    "ce_starts": 2,
    "ce_iterations": 3,
    "ce_population": 16,
}


def attack_certified_cells(spec, res, cells: np.ndarray, seed: int, n: int = 24) -> None:
    """Start the time-varying falsifier from n random points of random ``cells`` (a mask over
    ``res``'s grid) and assert none goes below its cell's certified value."""
    from losavoid.certify import adversary

    rng = np.random.default_rng(seed)
    i, j = np.nonzero(cells)
    pick = rng.choice(len(i), size=n, replace=False)
    i, j = i[pick], j[pick]
    d0 = rng.uniform(res.d_edges[i], res.d_edges[i + 1])
    e0 = rng.uniform(res.eta_edges[j], res.eta_edges[j + 1])
    out = adversary.attack_states(
        spec, d0, e0, 1.0, spec.obstacle.speed_max, free_entry=False, **SMALL_ADVERSARY
    )
    assert np.all(out.entry_minima >= res.value[i, j] - 1e-6)
