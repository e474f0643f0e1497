"""Shared test setup: make ``tests/`` importable, so that tests can ``import helpers`` (a ROS
master, a Foxglove client, optional extras)."""

import sys
from pathlib import Path

_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)


# Tests that share one pytest-xdist worker (``make test`` runs ``--dist loadgroup``), by file
# or by file::test: the ROS node's, which share their module's rosmaster and this process's
# rospy node. ``test_sim_sweep.py`` marks its own group, ``sweep``.
WORKER_GROUPS = {
    "test_ros_node.py": "ros_node",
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
