"""The region step's passes over the depth: its deep pixels, the pixels near the surface
and the surface between depth steps (:mod:`skelgrasp.steps.region`)."""

import numpy as np

from libc.math cimport INFINITY, fabsf, isfinite

ctypedef fused real:
    float
    double


def any_deep(const unsigned char[:, :] inside, const real[:, :] depth, real floor):
    """Whether a pixel ``inside`` has depth (finite, above 0) deeper than ``floor``: a scan
    that stops at the first (most regions have none)."""
    cdef Py_ssize_t r, c
    cdef real z
    cdef bint found = False
    with nogil:
        for r in range(depth.shape[0]):
            for c in range(depth.shape[1]):
                z = depth[r, c]
                if inside[r, c] and z > floor and z > 0 and z < INFINITY:
                    found = True
                    break
            if found:
                break
    return found


def near_surface(const real[:, ::1] depth, real deepest):
    """The pixels with depth (finite, above 0), and those of them no deeper than
    ``deepest`` (``h x w`` bool each)."""
    cdef Py_ssize_t rows = depth.shape[0], cols = depth.shape[1], r, c
    ok_array = np.empty((rows, cols), dtype=np.bool_)
    near_array = np.empty((rows, cols), dtype=np.bool_)
    cdef unsigned char[:, ::1] ok = ok_array.view(np.uint8), near = near_array.view(np.uint8)
    cdef real z
    cdef bint valid
    with nogil:
        for r in range(rows):
            for c in range(cols):
                z = depth[r, c]
                valid = isfinite(z) and z > 0
                ok[r, c] = valid
                near[r, c] = valid and z <= deepest
    return ok_array, near_array


def surface(const float[:, ::1] smooth_z, const unsigned char[:, ::1] near, float step):
    """The pixels ``near``, with a smoothed depth ``smooth_z`` (float32, 0 for none) less
    than ``step`` from each 4-neighbour's (``h x w`` bool), in three passes: the steps along
    and down the rows a row of flags at a time, taken off both cells (loops the compiler
    vectorises)."""
    cdef Py_ssize_t rows = smooth_z.shape[0], cols = smooth_z.shape[1], r, c
    out_array = np.empty((rows, cols), dtype=np.bool_)
    cdef unsigned char[:, ::1] out = out_array.view(np.uint8)
    cdef unsigned char[::1] step_at = np.empty(max(cols, 1), dtype=np.uint8)
    with nogil:
        for r in range(rows):
            for c in range(cols):
                out[r, c] = near[r, c] & (smooth_z[r, c] > 0)
        for r in range(rows):
            for c in range(cols - 1):
                step_at[c] = fabsf(smooth_z[r, c + 1] - smooth_z[r, c]) >= step
            for c in range(cols - 1):
                out[r, c] &= step_at[c] ^ 1
            for c in range(cols - 1):
                out[r, c + 1] &= step_at[c] ^ 1
        for r in range(rows - 1):
            for c in range(cols):
                step_at[c] = fabsf(smooth_z[r + 1, c] - smooth_z[r, c]) >= step
            for c in range(cols):
                out[r, c] &= step_at[c] ^ 1
                out[r + 1, c] &= step_at[c] ^ 1
    return out_array
