"""Evenly spaced sample positions, as the steps' footprints and lines are sampled."""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=64)
def evenly(start: float, stop: float, count: int, dtype: type = np.float64) -> np.ndarray:
    """``np.linspace(start, stop, count)`` as a read-only array, made once per arguments:
    the steps ask for a few sizes on every batch of candidates, and ``np.linspace`` costs
    about as much as a small batch's arithmetic.

    Parameters
    ----------
    start, stop : float
        The first and last position, in the caller's units.
    count : int
        How many positions.
    dtype : NumPy float type
        The array's type.

    Returns
    -------
    (count,) read-only array of ``dtype``
        Shared by every call with these arguments: never to be written.
    """
    positions = np.linspace(start, stop, count, dtype=dtype)
    positions.flags.writeable = False
    return positions
