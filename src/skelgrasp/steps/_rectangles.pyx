"""The line fits' moment sums and the arithmetic around their arctangent
(:mod:`skelgrasp.steps.rectangles`)."""

import numpy as np

from libc.math cimport M_PI, copysign, fabs, fmod, isnan


def pair_sums(const double[:, :] points, const double[:, :] moments,
              const double[:, :] centres, double radius_sq):
    """``(m, 6)`` sums of the points' ``moments`` (one row per point) over the points
    within ``sqrt(radius_sq)`` of each centre, one pair at a time, in point order."""
    cdef Py_ssize_t i, j, q
    sums_array = np.zeros((centres.shape[0], moments.shape[1]))
    cdef double[:, ::1] sums = sums_array
    cdef double dx, dy
    with nogil:
        for i in range(centres.shape[0]):
            for j in range(points.shape[0]):
                dx = centres[i, 0] - points[j, 0]
                dy = centres[i, 1] - points[j, 1]
                if dx * dx + dy * dy <= radius_sq:
                    for q in range(moments.shape[1]):
                        sums[i, q] += moments[j, q]
    return sums_array


def scatter_terms(const double[:, :] sums):
    """From each row of the moment sums (count, x, y, x^2, y^2, xy): twice the scatter's
    s_xy, s_xx - s_yy, and whether the scatter is below rounding noise (isotropic, no
    direction to fit: ``|s_xx - s_yy| + |s_xy| < 1e-9 max(s_xx + s_yy, 1)``, NaN
    propagating through the maximum as NumPy's)."""
    cdef Py_ssize_t m = sums.shape[0], i
    double_sxy_array, spread_array = np.empty(m), np.empty(m)
    tiny_array = np.empty(m, dtype=np.bool_)
    cdef double[::1] double_sxy = double_sxy_array, spread = spread_array
    cdef unsigned char[::1] tiny = tiny_array.view(np.uint8)
    cdef double n, mx, my, sxx, syy, sxy, total, floor
    with nogil:
        for i in range(m):
            n = sums[i, 0]
            mx = sums[i, 1] / n
            my = sums[i, 2] / n
            sxx = sums[i, 3] - n * mx * mx
            syy = sums[i, 4] - n * my * my
            sxy = sums[i, 5] - n * mx * my
            total = sxx + syy
            floor = total if total >= 1.0 or isnan(total) else 1.0
            tiny[i] = fabs(sxx - syy) + fabs(sxy) < 1e-9 * floor
            double_sxy[i] = 2 * sxy
            spread[i] = sxx - syy
    return double_sxy_array, spread_array, tiny_array


cdef inline double _remainder(double a, double b) noexcept nogil:
    """``a % b`` as Python (and NumPy's ``mod``) take it: the sign of ``b``."""
    cdef double mod = fmod(a, b)
    if mod:
        if (b < 0) != (mod < 0):
            mod += b
    else:
        mod = copysign(0.0, b)
    return mod


def directions(const double[::1] theta2, const unsigned char[::1] tiny):
    """Half of each ``theta2`` (0 where ``tiny``), folded into ``(-pi/2, pi/2]`` as
    :func:`skelgrasp.steps.rectangles.fold_angle` folds it."""
    cdef Py_ssize_t i
    out_array = np.empty(theta2.shape[0])
    cdef double[::1] out = out_array
    cdef double half_pi = M_PI / 2, angle, folded
    with nogil:
        for i in range(theta2.shape[0]):
            angle = 0.0 if tiny[i] else 0.5 * theta2[i]
            folded = _remainder(angle + half_pi, M_PI) - half_pi
            out[i] = folded + M_PI if folded <= -half_pi + 1e-12 else folded
    return out_array
