"""Medians of the flagged values of an array, as :func:`numpy.median` gives them, in one
compiled pass (``_medians.pyx``; NumPy's median costs some twenty microseconds in Python
around a selection that takes a few)."""

from __future__ import annotations

import numpy as np

from skelgrasp import _medians


def flagged_median(values: np.ndarray, flags: np.ndarray, *, of_deviations: bool = False
                   ) -> float:
    """The median of the flagged ``values`` (2-D float, no NaN where flagged; NaN for none),
    or with ``of_deviations`` their median absolute deviation, as :func:`numpy.median`
    gives it.

    Parameters
    ----------
    values : (H, W) float array
        The values, any units (the median's are theirs).
    flags : (H, W) bool array
        Which values count.
    of_deviations : bool
        Return the median absolute deviation from the median instead.

    Returns
    -------
    float
        NaN where no value is flagged.
    """
    return float(_medians.flagged_median(_floats(values), flags.view(np.uint8),
                                         of_deviations)[1])


def valid_median(values: np.ndarray) -> tuple[int, float]:
    """How many of the 2-D ``values`` are depth (finite and above 0), and their median as
    :func:`flagged_median` gives it (NaN for none).

    Returns
    -------
    count : int
        The values that are depth.
    median : float, the values' units
        Their median, NaN for none.
    """
    count, median = _medians.valid_median(_floats(values))
    return int(count), float(median)


def _floats(values: np.ndarray) -> np.ndarray:
    """``values`` as the kernels take them: float32 stays, anything else is float64."""
    return values if values.dtype in (np.float32, np.float64) else values.astype(np.float64)
