"""The walls' hypotheses' scores, their tests for flat surfaces, and the samples' spacing
(:mod:`skelgrasp.view.walls`)."""

import numpy as np

from libc.math cimport NAN, fabsf, hypotf, isnan, sqrtf
from libc.stdint cimport int64_t

from skelgrasp._selection cimport median


def plane_counts(const float[:, ::1] normals, const float[::1] offsets,
                 const float[:, ::1] points, float tolerance):
    """For each plane ``normals[i] . p + offsets[i] = 0`` (float32), how many of the
    ``(3, n)`` points lie within ``tolerance`` of it: the distance summed as NumPy sums
    ``a * x + b * y + c * h + d`` element by element, in float32 (no product matrix)."""
    cdef Py_ssize_t m = normals.shape[0], n = points.shape[1], i, j
    counts_array = np.zeros(m, dtype=np.int64)
    cdef int64_t[::1] counts = counts_array
    cdef const float[::1] x = points[0], y = points[1], h = points[2]
    cdef float a, b, c, d
    cdef int64_t within
    with nogil:
        for i in range(m):
            a = normals[i, 0]
            b = normals[i, 1]
            c = normals[i, 2]
            d = offsets[i]
            within = 0
            for j in range(n):
                within += fabsf(((a * x[j] + b * y[j]) + c * h[j]) + d) <= tolerance
            counts[i] = within
    return counts_array


cdef inline float _slope(const float[:, ::1] v, Py_ssize_t r, Py_ssize_t c, bint down) noexcept nogil:
    """NumPy's gradient of ``v`` at (r, c), down the rows or along them (unit spacing):
    central differences inside, one-sided at the ends."""
    cdef Py_ssize_t n = v.shape[0] if down else v.shape[1]
    cdef Py_ssize_t i = r if down else c
    cdef float before, after
    if i == 0:
        return (v[r + 1, c] - v[r, c]) if down else (v[r, c + 1] - v[r, c])
    if i == n - 1:
        return (v[r, c] - v[r - 1, c]) if down else (v[r, c] - v[r, c - 1])
    if down:
        before, after = v[r - 1, c], v[r + 1, c]
    else:
        before, after = v[r, c - 1], v[r, c + 1]
    return (after - before) / <float>2


cdef inline unsigned char _up(float r0, float r1, float r2, float c0, float c1, float c2,
                              double cos_limit) noexcept nogil:
    """Whether the normal of the tangents down the rows ``(r0, r1, r2)`` and along them
    ``(c0, c1, c2)``, their cross product, faces up by more than ``cos_limit``."""
    cdef float n0 = r1 * c2 - r2 * c1, n1 = r2 * c0 - r0 * c2, n2 = r0 * c1 - r1 * c0
    return <double>(fabsf(n2) / sqrtf((n0 * n0 + n1 * n1) + n2 * n2)) > cos_limit


cdef inline unsigned char _faces_up(const float[:, ::1] sx, const float[:, ::1] sy,
                                    const float[:, ::1] sh, const unsigned char[:, ::1] seen,
                                    Py_ssize_t r, Py_ssize_t c, double cos_limit
                                    ) noexcept nogil:
    """:func:`flat` at one cell on the grid's edge, where a slope may be one-sided."""
    if not seen[r, c]:
        return 0
    return _up(_slope(sx, r, c, True), _slope(sy, r, c, True), _slope(sh, r, c, True),
               _slope(sx, r, c, False), _slope(sy, r, c, False), _slope(sh, r, c, False),
               cos_limit)


def flat(const float[:, ::1] sx, const float[:, ::1] sy, const float[:, ::1] sh,
         const unsigned char[:, ::1] seen, double cos_limit):
    """The cells ``seen`` where the surface through the grid of points ``(sx, sy, sh)``
    (float32) faces up by more than ``cos_limit`` (the cosine of its normal to the
    vertical, compared in double): the normal is the cross product of the grid's tangents
    down and along its rows, as NumPy's gradient, cross and norm take them in float32.
    ``h x w`` bool; none on a grid under 2 x 2."""
    cdef Py_ssize_t rows = sx.shape[0], cols = sx.shape[1], r, c
    out_array = np.zeros((rows, cols), dtype=np.bool_)
    cdef unsigned char[:, ::1] out = out_array.view(np.uint8)
    if rows < 2 or cols < 2:
        return out_array
    with nogil:
        for r in range(rows):
            if 0 < r < rows - 1:
                # Inside rows, inside columns: central differences alone, and every cell
                # taken and then masked by ``seen``, so that the loop runs in SIMD lanes.
                for c in range(1, cols - 1):
                    out[r, c] = (seen[r, c] != 0) & _up(
                        (sx[r + 1, c] - sx[r - 1, c]) / <float>2,
                        (sy[r + 1, c] - sy[r - 1, c]) / <float>2,
                        (sh[r + 1, c] - sh[r - 1, c]) / <float>2,
                        (sx[r, c + 1] - sx[r, c - 1]) / <float>2,
                        (sy[r, c + 1] - sy[r, c - 1]) / <float>2,
                        (sh[r, c + 1] - sh[r, c - 1]) / <float>2, cos_limit)
                out[r, 0] = _faces_up(sx, sy, sh, seen, r, 0, cos_limit)
                out[r, cols - 1] = _faces_up(sx, sy, sh, seen, r, cols - 1, cos_limit)
            else:
                for c in range(cols):
                    out[r, c] = _faces_up(sx, sy, sh, seen, r, c, cos_limit)
    return out_array


def reached(const unsigned char[:, ::1] seeds, const unsigned char[:, ::1] allowed,
            Py_ssize_t steps):
    """The ``allowed`` cells (``h x w`` bool) within ``steps`` 8-connected steps of the
    ``seeds`` through ``allowed`` cells: what ``steps`` rounds of a 3 x 3 dilation,
    each cut to ``allowed``, reach (seeds outside ``allowed`` are kept, and grow). A
    breadth-first walk, ring by ring, in place of the rounds over the whole grid."""
    cdef Py_ssize_t rows = seeds.shape[0], cols = seeds.shape[1], r, c, rr, cc
    cdef Py_ssize_t head = 0, tail = 0, ring_end, ring, i, dy, dx
    out_array = np.array(seeds, dtype=np.bool_)
    cdef unsigned char[:, ::1] out = out_array.view(np.uint8)
    cdef Py_ssize_t[::1] queue = np.empty(max(rows * cols, 1), dtype=np.intp)
    with nogil:
        for r in range(rows):
            for c in range(cols):
                if out[r, c]:
                    queue[tail] = r * cols + c
                    tail += 1
        for ring in range(steps):
            ring_end = tail
            if head == ring_end:
                break
            while head < ring_end:
                i = queue[head]
                head += 1
                r = i // cols
                c = i - r * cols
                for dy in range(-1, 2):
                    rr = r + dy
                    if rr < 0 or rr >= rows:
                        continue
                    for dx in range(-1, 2):
                        cc = c + dx
                        if cc < 0 or cc >= cols or out[rr, cc] or not allowed[rr, cc]:
                            continue
                        out[rr, cc] = 1
                        queue[tail] = rr * cols + cc
                        tail += 1
    return out_array


def row_spacing(const float[:, :] x, const float[:, :] y):
    """The median distance between neighbours along the rows of the grid of points
    ``(x, y)`` (float32), over the pairs both seen (not NaN): NumPy's ``nanmedian`` of
    ``hypot(diff(x, axis=1), diff(y, axis=1))``, with the same ``hypotf``. NaN for none."""
    cdef Py_ssize_t rows = x.shape[0], cols = x.shape[1], r, c, n = 0
    steps_array = np.empty(max(rows * (cols - 1), 1), dtype=np.float32)
    cdef float[::1] steps = steps_array
    cdef float step, result = NAN
    with nogil:
        for r in range(rows):
            for c in range(cols - 1):
                step = hypotf(x[r, c + 1] - x[r, c], y[r, c + 1] - y[r, c])
                if not isnan(step):
                    steps[n] = step
                    n += 1
        if n:
            result = median(&steps[0], n)
    return result
