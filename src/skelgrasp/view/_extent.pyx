"""The view's extent: the object samples' bounds and their densest square
(:mod:`skelgrasp.view.extent`)."""

import numpy as np

from libc.math cimport INFINITY, floor
from libc.stdint cimport int64_t


def bounds(const float[:, ::1] x, const float[:, ::1] y, const unsigned char[:, ::1] flags):
    """The least and most flagged ``x`` and ``y`` (float32, no NaN where flagged), in
    float64 (inf and -inf for none)."""
    cdef double least_x = INFINITY, least_y = INFINITY, most_x = -INFINITY
    cdef double most_y = -INFINITY, u, v
    cdef Py_ssize_t r, c
    with nogil:
        for r in range(flags.shape[0]):
            for c in range(flags.shape[1]):
                if flags[r, c]:
                    u, v = x[r, c], y[r, c]
                    least_x = u if u < least_x else least_x
                    most_x = u if u > most_x else most_x
                    least_y = v if v < least_y else least_y
                    most_y = v if v > most_y else most_y
    return least_x, least_y, most_x, most_y


def densest(const float[:, :] lx, const float[:, :] ly, const unsigned char[:, :] flags,
            double least_x, double least_y, double cell, tuple grid, Py_ssize_t side):
    """On a ``grid`` (rows, columns) of ``cell`` from the flagged samples' least ``x`` and
    ``y``, the ``side`` cells square holding most of them (first in row order on a tie);
    the least and most ``x`` and ``y`` of those in it (float64). The counts' prefix sums
    in integers (OpenCV's integral of the same whole numbers gives the same windows)."""
    cdef Py_ssize_t rows = flags.shape[0], cols = flags.shape[1], n_j = grid[0], n_i = grid[1]
    cdef Py_ssize_t r, c, i, j, row = 0, col = 0
    cdef int64_t[:, ::1] sums = np.zeros((n_j + side + 1, n_i + side + 1), dtype=np.int64)
    cdef int64_t best = -1, inside
    cdef double start_x, start_y, end_x, end_y, x, y
    cdef double low_x = INFINITY, low_y = INFINITY, high_x = -INFINITY, high_y = -INFINITY
    with nogil:
        for r in range(rows):
            for c in range(cols):
                if flags[r, c]:
                    i = <Py_ssize_t>floor((<double>lx[r, c] - least_x) / cell)
                    j = <Py_ssize_t>floor((<double>ly[r, c] - least_y) / cell)
                    sums[j + 1, i + 1] += 1
        for j in range(1, sums.shape[0]):
            for i in range(1, sums.shape[1]):
                sums[j, i] += sums[j - 1, i] + sums[j, i - 1] - sums[j - 1, i - 1]
        for j in range(n_j):
            for i in range(n_i):
                inside = (sums[j + side, i + side] - sums[j, i + side] - sums[j + side, i]
                          + sums[j, i])
                if inside > best:
                    best, row, col = inside, j, i
        start_x, start_y = least_x + col * cell, least_y + row * cell
        end_x, end_y = start_x + side * cell, start_y + side * cell
        for r in range(rows):
            for c in range(cols):
                x, y = lx[r, c], ly[r, c]
                if flags[r, c] and start_x <= x < end_x and start_y <= y < end_y:
                    low_x = x if x < low_x else low_x
                    high_x = x if x > high_x else high_x
                    low_y = y if y < low_y else low_y
                    high_y = y if y > high_y else high_y
    return low_x, low_y, high_x, high_y
