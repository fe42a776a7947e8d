"""Shared test set-up: headless plotting, small helpers."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
# DDS in the tests binds the loopback interface only (ROS 2's default would multicast on the
# machine's interfaces); the netns test of the default configuration clears it for itself.
os.environ.setdefault("LOSAVOID_ROS2_LOCALHOST", "1")

import pytest
from hypothesis import HealthCheck, settings

# Timing-free property tests: a loaded 2-core CI machine must not make them flaky. The
# examples are the same every run (derandomize), so `make test` passes or fails the same way
# on every machine; LOSAVOID_HYPOTHESIS_EXPLORE=1 draws new examples each run to hunt for bugs.
settings.register_profile(
    "losavoid",
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=os.environ.get("LOSAVOID_HYPOTHESIS_EXPLORE") != "1",
)
settings.load_profile("losavoid")

# `make test` spreads the tests over the machine's cores (pytest-xdist, --dist loadgroup),
# one file to a worker: a file's tests share the kernels numba compiled for its first test,
# where two workers would each compile them. The files that open DDS participants run in one
# worker, one after another: their domain ids are drawn from the process id, and two workers
# could draw the same one and hear each other. tests/test_test_setup.py checks that every
# file opening a participant is listed.
DDS_TEST_FILES = frozenset(
    {
        "test_robot_ros2.py",
        "test_ros2_case2.py",
        "test_ros2_cli.py",
        "test_ros2_default_discovery.py",
        "test_ros2_discovery_config.py",
        "test_ros2_topics.py",
        "test_sim_ros2.py",
    }
)


def pytest_collection_modifyitems(config, items):
    """One xdist group per test file, and one group "dds" for all the DDS files."""
    for item in items:
        name = item.path.name
        item.add_marker(pytest.mark.xdist_group("dds" if name in DDS_TEST_FILES else name))


@pytest.fixture
def hold_course() -> dict:
    """A minimal hold-course encounter: robot at the origin heading +x, static obstacle ahead."""
    return {
        "name": "hold",
        "duration": 12.0,
        "dt": 0.01,
        "robot": {
            "start": {"x": 0.0, "y": 0.0, "heading": 0.0},
            "speed": 0.5,
            "turn_rate_limit": 2.0,
        },
        "path": {"kind": "none"},
        "avoidance": {"gain": 1.5, "trigger": "range", "detection_radius": 1.5},
        "safety_distance": 0.3,
        "obstacles": [{"start": {"x": 4.0, "y": 0.1}}],
    }
