"""The organised cloud and the depth's sparse counts, one pass each (:mod:`skelgrasp.cloud`)."""

import numpy as np

from libc.math cimport INFINITY, NAN, isfinite
from libc.stdint cimport int64_t

ctypedef fused real:
    float
    double


def organised_cloud(const real[:, :] depth, double fx, double fy, double cx, double cy,
                    Py_ssize_t stride):
    """The points (``h x w x 3`` float64, NaN where the depth is not finite and above 0)
    and pixels (``h x w x 2`` int64 ``(x, y)``) of every ``stride``-th pixel's depth, the
    arithmetic in float64 in NumPy's order: ``(x - cx) * z / fx``."""
    cdef Py_ssize_t rows = (depth.shape[0] + stride - 1) // stride
    cdef Py_ssize_t cols = (depth.shape[1] + stride - 1) // stride, r, c
    points_array = np.empty((rows, cols, 3))
    pixels_array = np.empty((rows, cols, 2), dtype=np.int64)
    cdef double[:, :, ::1] points = points_array
    cdef int64_t[:, :, ::1] pixels = pixels_array
    cdef double z
    with nogil:
        for r in range(rows):
            for c in range(cols):
                z = depth[r * stride, c * stride]
                if not (isfinite(z) and z > 0):
                    z = NAN
                points[r, c, 0] = (c * stride - cx) * z / fx
                points[r, c, 1] = (r * stride - cy) * z / fy
                points[r, c, 2] = z
                pixels[r, c, 0] = c * stride
                pixels[r, c, 1] = r * stride
    return points_array, pixels_array


def depth_counts(const real[:, :] depth, Py_ssize_t step, double limit):
    """How many depth values of every ``step``-th row and column hold a measurement (finite
    and above 0), and how many of those exceed ``limit`` (rounded to the depth's type).

    Counted without a branch: where depth drops out, a branch per value mispredicts at
    every hole's edge."""
    cdef Py_ssize_t valid = 0, far = 0, r, c
    cdef Py_ssize_t rows = (depth.shape[0] + step - 1) // step
    cdef Py_ssize_t cols = (depth.shape[1] + step - 1) // step
    cdef real bound = <real>limit, value
    cdef bint measured
    with nogil:
        for r in range(rows):
            for c in range(cols):
                value = depth[r * step, c * step]
                measured = (value > 0) & (value < INFINITY)  # neither NaN nor infinite
                valid += measured
                far += measured & (value > bound)
    return valid, far
