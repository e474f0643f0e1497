"""The compiled loops give what the NumPy code gives, bit for bit: the cases of
``compiled_cases.py``, run by pytest in a process of their own.

With numba loaded in the test process, the command line's Ctrl-C tests (the live view's,
the RealSense run's) failed in 3 of 5 runs of the whole suite, in children that never
load numba themselves; this keeps numba out of it (README, "Speed")."""

import subprocess
import sys
from pathlib import Path

import pytest

CASES = Path(__file__).with_name("compiled_cases.py")


def test_the_compiled_loops_are_the_numpy_code_bit_for_bit():
    pytest.importorskip("numba")
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                             str(CASES)], cwd=CASES.parent.parent, capture_output=True,
                            text=True, check=False, timeout=900)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]
    assert " passed" in result.stdout and "skipped" not in result.stdout
