"""What a benchmark's figures were measured on (shared by the benchmark scripts)."""

from __future__ import annotations

import os
import platform
from pathlib import Path

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                    "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "BLIS_NUM_THREADS")
"""The thread counts of OpenMP and the BLAS libraries NumPy and SciPy may use."""


def single_threaded() -> None:
    """One thread for each of :data:`THREAD_VARIABLES` (in this process and its children):
    call it before NumPy loads, so that the figures are per core."""
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"


def cpu_name() -> str:
    """The CPU's model name from ``/proc/cpuinfo`` (Linux), else the platform's guess."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"
