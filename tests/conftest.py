"""Shared test setup: make ``tests/`` importable, so that tests can ``import helpers.render``."""

import sys
from pathlib import Path

_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)


def pytest_collection_modifyitems(items):
    """Every test of a ``test_sim_*.py`` file runs the simulator: ``-m "not sim"`` skips them."""
    import pytest

    for item in items:
        if item.path.name.startswith("test_sim_"):
            item.add_marker(pytest.mark.sim)
