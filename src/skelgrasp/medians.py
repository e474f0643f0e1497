"""Medians of the flagged values of an array, as :func:`numpy.median` gives them, in one
pass where the loops are compiled (NumPy's median costs some twenty microseconds in Python
around a selection that takes a few)."""

from __future__ import annotations

import math

import numpy as np

from skelgrasp import compiled


def flagged_median(values: np.ndarray, flags: np.ndarray, *, of_deviations: bool = False
                   ) -> float:
    """The median of the flagged ``values`` (2-D float, no NaN where flagged; NaN for none),
    or with ``of_deviations`` their median absolute deviation, as :func:`numpy.median`
    gives it."""
    if compiled.enabled():
        return float(_median_loop(values, flags, of_deviations, False)[1])
    chosen = values[flags]
    if chosen.size == 0:
        return math.nan
    middle = np.median(chosen)
    return float(np.median(np.abs(chosen - middle)) if of_deviations else middle)


def valid_median(values: np.ndarray) -> tuple[int, float]:
    """How many of the 2-D ``values`` are depth (finite and above 0), and their median as
    :func:`flagged_median` gives it (NaN for none), in one pass where the loops are
    compiled."""
    if compiled.enabled():
        count, median = _median_loop(values, np.zeros((0, 0), np.bool_), False, True)
        return int(count), float(median)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(values) & (values > 0)
    return int(np.count_nonzero(ok)), flagged_median(values, ok)


@compiled.kernel
def _median_loop(values: np.ndarray, flags: np.ndarray, of_deviations: bool, depth: bool
                 ) -> tuple[int, float]:
    """How many values are flagged (with ``depth``: are depth, ``flags`` unused) and their
    median or median absolute deviation by selection (:mod:`skelgrasp.compiled`): a median
    is the middle value, or the mean of the two middle ones in the values' precision, as
    NumPy's."""
    chosen = np.empty(values.size, dtype=values.dtype)
    n = 0
    for r in range(values.shape[0]):
        for c in range(values.shape[1]):
            value = values[r, c]
            if (np.isfinite(value) and value > 0) if depth else flags[r, c]:
                chosen[n] = value
                n += 1
    if n == 0:
        return 0, np.nan
    chosen = chosen[:n]
    middle = chosen[0]
    for deviations in range(2 if of_deviations else 1):
        if deviations:
            for i in range(n):
                chosen[i] = abs(chosen[i] - middle)
        part = np.partition(chosen, n // 2)
        middle = part[n // 2]
        if n % 2 == 0:
            lower = part[0]
            for i in range(1, n // 2):
                lower = max(lower, part[i])
            middle = (lower + middle) / chosen.dtype.type(2)
    return n, middle
