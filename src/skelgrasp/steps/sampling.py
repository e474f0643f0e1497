"""Evenly spaced sample positions, as the steps' footprints and lines are sampled."""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=64)
def evenly(start: float, stop: float, count: int, dtype: type = np.float64) -> np.ndarray:
    """``np.linspace(start, stop, count)`` as a read-only array, made once per arguments:
    the steps ask for a few sizes on every batch of candidates, and ``np.linspace`` costs
    about as much as a small batch's arithmetic."""
    positions = np.linspace(start, stop, count, dtype=dtype)
    positions.flags.writeable = False
    return positions
