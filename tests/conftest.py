"""Shared test setup: make ``tests/`` importable, so that tests can ``import helpers`` (a ROS
master, a Foxglove client, optional extras)."""

import sys
from pathlib import Path

_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)


# Tests that share one pytest-xdist worker (``make test`` runs ``--dist loadgroup``), by file
# or by file::test: the ROS node's, which share their module's rosmaster and this process's
# rospy node; those whose children run the compiled loops, so that a fresh clone compiles
# them once, not in two workers at the same time (the loops are cached beside their
# modules). ``test_sim_sweep.py`` marks its own group, ``sweep``.
WORKER_GROUPS = {
    "test_ros_node.py": "ros_node",
    "test_compiled.py": "compiled",
    "test_cli.py::test_the_demo_says_when_its_first_frame_loaded_the_compiled_loops":
        "compiled",
    "test_speed_benchmark.py::test_speed_benchmark_writes_per_step_medians_on_every_default_frame":
        "compiled",
    "test_speed_benchmark.py::test_speed_benchmark_takes_frame_folders_and_frame_names":
        "compiled",
    "test_liveview.py::test_detect_view_serves_until_ctrl_c": "compiled",
    "test_realsense.py::test_ctrl_c_ends_the_run_cleanly": "compiled",
}


def pytest_collection_modifyitems(items):
    """Every test of a ``test_sim_*.py`` file runs the simulator: ``-m "not sim"`` skips them;
    the tests of :data:`WORKER_GROUPS` run on one worker (xdist hands out the groups with
    the most tests first, then the other tests one by one, in order)."""
    import pytest

    for item in items:
        if item.path.name.startswith("test_sim_"):
            item.add_marker(pytest.mark.sim)
        group = (WORKER_GROUPS.get(f"{item.path.name}::{item.originalname}")
                 or WORKER_GROUPS.get(item.path.name))
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
