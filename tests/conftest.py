"""Shared test setup: make ``tests/`` importable, so that tests can ``import helpers.render``;
run the NumPy code, the reference, unless ``SKELGRASP_COMPILED`` says otherwise."""

import os
import sys
from pathlib import Path

# The suite tests the NumPy code, and ``test_compiled.py`` that the compiled loops give the
# same bit for bit, in a process of its own; the command lines the tests start then do not
# load numba either (``SKELGRASP_COMPILED=1 pytest`` runs the whole suite compiled).
os.environ.setdefault("SKELGRASP_COMPILED", "0")

_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)


def pytest_collection_modifyitems(items):
    """Every test of a ``test_sim_*.py`` file runs the simulator: ``-m "not sim"`` skips them."""
    import pytest

    for item in items:
        if item.path.name.startswith("test_sim_"):
            item.add_marker(pytest.mark.sim)
