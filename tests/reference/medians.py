""":mod:`skelgrasp.medians` in NumPy."""

import math

import numpy as np


def flagged_median(values: np.ndarray, flags: np.ndarray, *, of_deviations: bool = False
                   ) -> float:
    chosen = values[flags]
    if chosen.size == 0:
        return math.nan
    middle = np.median(chosen)
    return float(np.median(np.abs(chosen - middle)) if of_deviations else middle)


def valid_median(values: np.ndarray) -> tuple[int, float]:
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(values) & (values > 0)
    return int(np.count_nonzero(ok)), flagged_median(values, ok)
