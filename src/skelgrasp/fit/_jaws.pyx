"""Whether the fitted jaws' centres are on the object (:mod:`skelgrasp.fit.jaws`)."""

import numpy as np

from libc.math cimport isfinite, rint
from libc.stdint cimport int64_t


def jaws_on_object(const int64_t[::1] verdict, const double[:, :] centres,
                   const unsigned char[:, :] mask, int64_t off):
    """``verdict`` with ``off`` wherever a finite centre (x, y), rounded to its cell
    (half to even), is off the image or off the ``mask``."""
    cdef Py_ssize_t height = mask.shape[0], width = mask.shape[1], i, row, col
    out_array = np.array(verdict, dtype=np.int64)
    cdef int64_t[::1] out = out_array
    cdef double x, y
    with nogil:
        for i in range(centres.shape[0]):
            x = centres[i, 0]
            y = centres[i, 1]
            if not (isfinite(x) and isfinite(y)):
                continue
            x = rint(x)
            y = rint(y)
            if not (0 <= x < width and 0 <= y < height):
                out[i] = off
                continue
            row = <Py_ssize_t>y
            col = <Py_ssize_t>x
            if not mask[row, col]:
                out[i] = off
    return out_array
