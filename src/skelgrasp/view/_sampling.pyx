"""The camera samples' passes: the samples of the depth, their camera-frame points, their
coordinates in the support's frame and their sparsest spacing there
(:mod:`skelgrasp.view.sampling`)."""

import numpy as np

from libc.math cimport INFINITY, NAN, fabsf, floor, isnan

from skelgrasp._selection cimport real, select


def samples(const real[:, :] depth, Py_ssize_t stride):
    """Every ``stride``-th pixel's depth as float32 (NaN where missing: not finite and
    above 0 in float32) and where it holds a measurement."""
    cdef Py_ssize_t rows = (depth.shape[0] + stride - 1) // stride
    cdef Py_ssize_t cols = (depth.shape[1] + stride - 1) // stride, r, c
    z_array = np.empty((rows, cols), dtype=np.float32)
    ok_array = np.empty((rows, cols), dtype=np.bool_)
    cdef float[:, ::1] z = z_array
    cdef unsigned char[:, ::1] ok = ok_array.view(np.uint8)
    cdef float value
    cdef bint good
    with nogil:
        for r in range(rows):
            for c in range(cols):
                value = <float>depth[r * stride, c * stride]
                good = (value > 0) & (value < INFINITY)  # neither NaN nor infinite
                z[r, c] = value if good else NAN
                ok[r, c] = good
    return z_array, ok_array


def camera_points(const float[:, :] z, const unsigned char[:, :] ok, const float[:] ray_x,
                  const float[:] ray_y):
    """The ``(n, 3)`` camera-frame points (float64, of float32 products) of the samples
    flagged ``ok``, in row order: depth ``z`` on the rays ``(ray_x, ray_y, 1)`` of their
    columns and rows."""
    cdef Py_ssize_t rows = z.shape[0], cols = z.shape[1], r, c, n = 0, k = 0
    with nogil:
        for r in range(rows):
            for c in range(cols):
                n += ok[r, c] != 0
    out_array = np.empty((n, 3))
    cdef double[:, ::1] out = out_array
    with nogil:
        for r in range(rows):
            for c in range(cols):
                if ok[r, c]:
                    out[k, 0] = ray_x[c] * z[r, c]
                    out[k, 1] = ray_y[r] * z[r, c]
                    out[k, 2] = z[r, c]
                    k += 1
    return out_array


def support_coordinates(const float[:, ::1] z, const float[::1] ray_x, const float[::1] ray_y,
                        const float[:, :] rotation, const float[:] shift):
    """The samples in the support's frame, ``x``, ``y`` and height (``h x w`` float32
    each): ``z`` times a combination of the ray, less the camera's position there
    (``rotation``'s columns and ``shift``), in float32 in NumPy's order."""
    cdef Py_ssize_t rows = z.shape[0], cols = z.shape[1], k, r, c
    out_array = np.empty((3, rows, cols), dtype=np.float32)
    cdef float[:, :, ::1] out = out_array
    cdef float a, b, d, lift, ray
    with nogil:
        for k in range(3):
            a, b, d, lift = rotation[0, k], rotation[1, k], rotation[2, k], shift[k]
            for r in range(rows):
                ray = b * ray_y[r]
                for c in range(cols):
                    out[k, r, c] = z[r, c] * (a * ray_x[c] + ray + d) - lift
    return out_array[0], out_array[1], out_array[2]


def sparse_spacing(const float[:, :] z, const float[:] ray_x, const float[:] ray_y,
                   const unsigned char[:, :] flags, const float[:] normal, float stride,
                   float focal_px, double quantile):
    """The ``quantile`` of the flagged samples' steps along the support, ``stride z |r|^2 /
    (f max(|n . r|, 0.05))`` in float32 in NumPy's order, interpolated as NumPy's linear
    percentile does (NaN where a step is, or for none), by selection."""
    cdef Py_ssize_t rows = z.shape[0], cols = z.shape[1], r, c, n = 0, i, below
    steps_array = np.empty(rows * cols, dtype=np.float32)
    cdef float[::1] steps = steps_array
    cdef float x, y, facing, least = 0.05, upper, lower, diff, result = NAN
    cdef double virtual, gamma
    with nogil:
        for r in range(rows):
            y = ray_y[r]
            for c in range(cols):
                if flags[r, c]:
                    x = ray_x[c]
                    facing = fabsf(normal[0] * x + normal[1] * y + normal[2])
                    # (A ray grazing the support within 3 degrees: an unbounded step.)
                    if facing < least:
                        facing = least
                    steps[n] = stride * z[r, c] * (x * x + y * y + <float>1) / (focal_px * facing)
                    n += 1
        for i in range(n):
            if isnan(steps[i]):
                n = 0  # NaN, as NumPy's percentile
                break
        if n:
            virtual = (n - 1) * quantile
            below = <Py_ssize_t>floor(virtual)
            if virtual >= n - 1:
                result = steps[0]
                for i in range(1, n):
                    result = max(result, steps[i])
            else:
                upper = select(&steps[0], n, below + 1)
                # The selection left the smaller ones before: their largest is the other.
                lower = steps[0]
                for i in range(1, below + 1):
                    lower = max(lower, steps[i])
                gamma = virtual - below
                diff = upper - lower
                if gamma >= 0.5:
                    result = upper - diff * <float>(1.0 - gamma)
                else:
                    result = lower + diff * <float>gamma
    return result
