"""The contacts' passes: where the surface along the lines through the jaws crosses the
fingertips' levels, and the arithmetic around the contacts' trigonometry
(:mod:`skelgrasp.fit.contacts`)."""

import numpy as np

from libc.math cimport INFINITY, M_PI, NAN, ceil, fabs, isfinite, isnan, rint

from skelgrasp._extrema cimport least, most

ctypedef fused real:
    float
    double

ctypedef fused level_real:
    float
    double


cdef inline double _crossing(real* line, Py_ssize_t count, level_real level,
                             bint reverse) noexcept nogil:
    """Where ``line`` (read from its end where ``reverse``) first reaches ``level``, in
    samples, interpolated linearly from the sample before; NaN where it never does. The
    step to the level in the wider precision of the two, the profile's own step in its
    precision (as NumPy's; a single operation in double rounded to float is float's)."""
    cdef Py_ssize_t first
    cdef real at, before
    cdef double fraction
    cdef bint single = real is float and level_real is float
    for first in range(count):
        at = line[count - 1 - first if reverse else first]
        if at >= level:
            if first == 0:
                return 0.0
            before = line[count - first if reverse else first - 1]
            fraction = 0.0
            if isfinite(before) and at > before:
                fraction = <double>at - <double>level
                if single:
                    fraction = <float>fraction
                fraction = fraction / <real>(at - before)
                if single:
                    fraction = <float>fraction
            return first - least(most(fraction, 0.0), 1.0)
    return NAN


def crossings(const real[:, :] heights, const unsigned char[:, :] shadowed,
              const double[:, ::1] lines, const double[::1] t, const double[::1] offsets,
              const level_real[:, ::1] levels):
    """Where the contacts are on the lines through ``n`` jaws: candidate ``i``'s lines
    through ``lines[0:2, i]`` (x, y) along ``lines[2:4, i]`` (cos, sin) at the shares
    ``t`` of ``lines[4, i]`` (half their length, pixels) either side, each ``offsets``
    across (the first 0: the closing axis), each sample rounded to its cell (off the view
    or unknown: -inf). Rows ``i`` are the lines as the first pad comes in along them,
    ``n + i`` as the second does; ``levels``: the tips' and the risen level (rows) of
    each.

    Returns the crossing of the tips on the closing axis and of the risen level, the
    crossings of the tips on the lines beside it (``(len(offsets) - 1, 2n)``, NaN where
    in a shadow) and whether the axis's crossing is in a shadow (the first sample at or
    past it, or the first sample where there is none)."""
    cdef Py_ssize_t n = lines.shape[1], count = t.shape[0], n_lines = offsets.shape[0]
    cdef Py_ssize_t height = heights.shape[0], width = heights.shape[1]
    cdef Py_ssize_t i, m, k, pad, row, level_of, sample, x, y
    low_array, high_array = np.empty(2 * n), np.empty(2 * n)
    beside_array = np.empty((n_lines - 1, 2 * n))
    shadow_array = np.empty(2 * n, dtype=np.bool_)
    cdef double[::1] low = low_array, high = high_array
    cdef double[:, ::1] beside = beside_array
    cdef unsigned char[::1] in_shadow = shadow_array.view(np.uint8)
    cdef real[::1] line = np.empty(max(count, 1), np.float32 if real is float else np.float64)
    cdef unsigned char[::1] hidden = np.empty(max(count, 1), np.uint8)
    cdef double along, at
    cdef real value
    cdef bint shaded
    with nogil:
        for i in range(n):
            for m in range(n_lines):
                for k in range(count):
                    along = t[k] * lines[4, i]
                    x = <Py_ssize_t>rint((lines[0, i] + along * lines[2, i])
                                         - offsets[m] * lines[3, i])
                    y = <Py_ssize_t>rint((lines[1, i] + along * lines[3, i])
                                         + offsets[m] * lines[2, i])
                    if 0 <= x < width and 0 <= y < height:
                        value = heights[y, x]
                        line[k] = value if isfinite(value) else -INFINITY
                        hidden[k] = shadowed[y, x]
                    else:
                        line[k] = -INFINITY
                        hidden[k] = 0
                for pad in range(2):
                    row = i + pad * n
                    for level_of in range(1 if m else 2):
                        at = _crossing(&line[0], count, levels[level_of, row], pad == 1)
                        if m == 0 and level_of == 1:
                            high[row] = at
                            continue
                        sample = 0 if isnan(at) else <Py_ssize_t>ceil(at)
                        sample = min(max(sample, 0), count - 1)
                        shaded = hidden[count - 1 - sample if pad else sample]
                        if m == 0:
                            low[row] = at
                            in_shadow[row] = isfinite(at) and shaded
                        else:
                            beside[m - 1, row] = NAN if shaded else at
    return low_array, high_array, beside_array, shadow_array


def runs(const double[::1] low, const double[::1] high, const double[:, ::1] beside,
         const double[::1] safe_half, Py_ssize_t count, double px_per_m):
    """The arithmetic before the contacts' trigonometry, one contact (row) at a time:
    the run to the rise (metres; the lines' ``count`` samples span twice ``safe_half``),
    the outline's slope over the lines ``beside`` the axis (pixels across them; over both,
    or where one misses the object, over the other and the axis; NaN for no lines) and
    whether it has one (finite)."""
    cdef Py_ssize_t m = low.shape[0], n = m // 2, row
    run_array, slope_array = np.empty(m), np.empty(m)
    turned_array = np.zeros(m, dtype=np.bool_)
    cdef double[::1] run_m = run_array, slope_px = slope_array
    cdef unsigned char[::1] turned = turned_array.view(np.uint8)
    cdef double cell, left, right, slope
    with nogil:
        for row in range(m):
            cell = 2 * safe_half[row % n] / (count - 1)  # pixels between samples
            run_m[row] = (high[row] - low[row]) * cell / px_per_m
            if beside.shape[0] == 0:
                slope_px[row] = NAN
                continue
            left = beside[0, row]
            right = beside[1, row]
            if isfinite(left) and isfinite(right):
                slope = fabs(left - right) / 2
            else:
                slope = fabs((left if isfinite(left) else right) - low[row])
            slope_px[row] = slope * cell
            turned[row] = isfinite(slope)
    return run_array, slope_array, turned_array


def cosines(const double[::1] cos_tilt, const double[::1] cos_turn,
            const unsigned char[::1] turned):
    """The cosine of each contact's angle to the closing axis, from its tilt's and its
    turn's (the turn's only where ``turned``), within [-1, 1] as NumPy clips (NaN
    stays)."""
    cdef Py_ssize_t m = cos_tilt.shape[0], row
    out_array = np.empty(m)
    cdef double[::1] out = out_array
    cdef double value
    with nogil:
        for row in range(m):
            value = cos_tilt[row] * (cos_turn[row] if turned[row] else 1.0)
            out[row] = least(most(value, -1.0), 1.0)
    return out_array


def worse(const double[::1] angle, const double[::1] tilt,
          const unsigned char[::1] in_shadow, double unseen_rad):
    """The worse contact of each candidate (rows ``i`` its first pad's, ``n + i`` its
    second's), its angle and its tilt: pi/2 where not finite, ``unseen_rad`` in a shadow,
    at least 0."""
    cdef Py_ssize_t n = angle.shape[0] // 2, row, i
    angle_array, tilt_array = np.zeros(n), np.zeros(n)
    cdef double[::1] worse_angle = angle_array, worse_tilt = tilt_array
    cdef double a, b
    with nogil:
        for row in range(2 * n):
            a = angle[row]
            b = tilt[row]
            if not isfinite(a):
                a = 0.5 * M_PI
            if not isfinite(b):
                b = 0.5 * M_PI
            if in_shadow[row]:
                a = unseen_rad
                b = unseen_rad
            i = row % n
            worse_angle[i] = most(worse_angle[i], a)
            worse_tilt[i] = most(worse_tilt[i], b)
    return angle_array, tilt_array
