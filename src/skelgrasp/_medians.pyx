"""Medians by selection, in one pass over the values (:mod:`skelgrasp.medians`)."""

import numpy as np

from libc.math cimport NAN, fabs, isfinite

from skelgrasp._selection cimport median, real


cdef real _middle(real* chosen, Py_ssize_t n, bint of_deviations) noexcept nogil:
    """The median of the ``n`` chosen values or, with ``of_deviations``, of their absolute
    deviations from it (NaN for none)."""
    cdef real middle
    cdef Py_ssize_t i
    if n == 0:
        return NAN
    middle = median(chosen, n)
    if of_deviations:
        for i in range(n):
            chosen[i] = fabs(chosen[i] - middle)
        middle = median(chosen, n)
    return middle


def flagged_median(const real[:, :] values, const unsigned char[:, :] flags,
                   bint of_deviations):
    """The median (or median absolute deviation) of the ``values`` where ``flags`` (0/1, of
    the same shape) are set: ``(count, median)``, NaN for none."""
    chosen_array = np.empty(values.shape[0] * values.shape[1],
                            dtype=np.float32 if real is float else np.float64)
    cdef real[::1] chosen = chosen_array
    cdef Py_ssize_t n = 0, r, c
    cdef real middle
    with nogil:
        for r in range(values.shape[0]):
            for c in range(values.shape[1]):
                if flags[r, c]:
                    chosen[n] = values[r, c]
                    n += 1
        middle = _middle(&chosen[0], n, of_deviations) if n else NAN
    return n, middle


def valid_median(const real[:, :] values):
    """How many of the ``values`` are depth (finite and above 0), and their median:
    ``(count, median)``, NaN for none."""
    chosen_array = np.empty(values.shape[0] * values.shape[1],
                            dtype=np.float32 if real is float else np.float64)
    cdef real[::1] chosen = chosen_array
    cdef Py_ssize_t n = 0, r, c
    cdef real value, middle
    with nogil:
        for r in range(values.shape[0]):
            for c in range(values.shape[1]):
                value = values[r, c]
                if isfinite(value) and value > 0:
                    chosen[n] = value
                    n += 1
        middle = _middle(&chosen[0], n, False) if n else NAN
    return n, middle
