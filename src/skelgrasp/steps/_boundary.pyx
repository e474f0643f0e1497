"""The boundary step's passes over the organised cloud: the windows, the judged points,
the prefilter's planes and verdict, the candidates' groups and their scores
(:mod:`skelgrasp.steps.boundary`)."""

import numpy as np

from libc.math cimport INFINITY, ceil, fmax, isfinite, sqrt, sqrtf
from libc.stdint cimport int64_t

cdef enum:
    # Points this close along a row (grid cells) are scored as one run, with those between.
    RUN_GAP = 16


def window_cells(const double[:, :, :] points, double reach_px, double radius_m,
                 Py_ssize_t stride):
    """Per point, the half-size in grid cells of the image window that holds its
    neighbours (``h x w`` int64, 0 where the point is missing): ``ceil(reach_px
    sqrt(1 + tan^2) / (max(z - r, z / 4) stride))``, at least 1, where ``reach_px`` is the
    radius times the focal length."""
    cdef Py_ssize_t rows = points.shape[0], cols = points.shape[1], r, c
    out_array = np.zeros((rows, cols), dtype=np.int64)
    cdef int64_t[:, ::1] out = out_array
    cdef double x, y, z, tan2, nearest, reach
    with nogil:
        for r in range(rows):
            for c in range(cols):
                x, y, z = points[r, c, 0], points[r, c, 1], points[r, c, 2]
                if not isfinite(z):
                    continue
                tan2 = (x * x + y * y) / (z * z)
                nearest = fmax(z - radius_m, 0.25 * z)
                reach = reach_px * sqrt(1.0 + tan2) / (nearest * stride)
                out[r, c] = <int64_t>fmax(ceil(reach), 1.0)
    return out_array


def judged(const double[:, :, :] points, const int64_t[:, :, :] pixels, double reach_px,
           double radius_m, Py_ssize_t height, Py_ssize_t width):
    """``h x w`` bool: the points whose neighbourhood sphere (``reach_px / max(z - r,
    1e-6)`` pixels around its pixel) lies wholly inside the ``height x width`` image."""
    cdef Py_ssize_t rows = points.shape[0], cols = points.shape[1], r, c
    out_array = np.zeros((rows, cols), dtype=np.bool_)
    cdef unsigned char[:, ::1] out = out_array.view(np.uint8)
    cdef double z, reach, x, y
    with nogil:
        for r in range(rows):
            for c in range(cols):
                z = points[r, c, 2]
                if not isfinite(z):
                    continue
                reach = reach_px / fmax(z - radius_m, 1e-6)
                x, y = pixels[r, c, 0], pixels[r, c, 1]
                out[r, c] = (x - reach >= 0 and x + reach <= width - 1 and y - reach >= 0
                             and y + reach <= height - 1)
    return out_array


def planes(const double[:, :, :] points, Py_ssize_t pad):
    """The cloud's coordinates as three flat float32 planes (``3 x (h + 2 pad)(w + 2
    pad)``) with a border ``pad`` points wide. Missing points (and the border) sit far
    away, at 1000 m: never inside a sphere, no NaN checks in the scores."""
    cdef Py_ssize_t h = points.shape[0], w = points.shape[1], r, c, axis
    out_array = np.full((3, h + 2 * pad, w + 2 * pad), np.float32(1e3), dtype=np.float32)
    cdef float[:, :, ::1] out = out_array
    cdef double value
    with nogil:
        for axis in range(3):
            for r in range(h):
                for c in range(w):
                    value = points[r, c, axis]
                    if isfinite(value):
                        out[axis, r + pad, c + pad] = <float>value
    return out_array.reshape(3, -1)


def scores(const float[:, ::1] planes, const int64_t[::1] base, const int64_t[::1] offsets,
           float r2, Py_ssize_t min_neighbors, Py_ssize_t width):
    """The boundary score of the points at ``base`` in the flat ``planes`` (``width``
    wide): the sum R of the unit vectors (float32, added in window order) to the
    neighbours at the window's ``offsets`` within ``sqrt(r2)``, and ``|R| / k`` in float64
    (the squares added in turn), 0 for fewer than ``min_neighbors`` neighbours.

    The points go by runs along the planes' rows (``base`` ascending within a row): every
    point of a run, and those between them, takes each window offset in turn. The
    offset's neighbours of a run are then contiguous, a loop the compiler vectorises (one
    point at a time, each neighbour is a load from anywhere and a branch), and each point
    still adds its neighbours in window order. The points between cost a little; scoring
    them is several times faster overall (a boundary band is dense along the rows)."""
    cdef Py_ssize_t n = base.shape[0], first = 0, end, row, start, span, t, i, j, at
    out_array = np.empty(n)
    cdef double[::1] out = out_array
    cdef float[::1] sum_x = np.empty(width, np.float32), sum_y = np.empty(width, np.float32)
    cdef float[::1] sum_z = np.empty(width, np.float32)
    cdef int64_t[::1] inside = np.empty(width, np.int64)
    cdef const float* x = &planes[0, 0]
    cdef const float* y = &planes[1, 0]
    cdef const float* z = &planes[2, 0]
    cdef float dx, dy, dz, dist2, inverse
    cdef double rx, ry, rz, count
    cdef bint near
    with nogil:
        while first < n:
            row = base[first] // width
            end = first + 1
            while (end < n and base[end] // width == row
                   and 0 < base[end] - base[end - 1] <= RUN_GAP):
                end += 1
            start = base[first]
            span = base[end - 1] + 1 - start
            for t in range(span):
                sum_x[t] = sum_y[t] = sum_z[t] = 0
                inside[t] = 0
            for j in range(offsets.shape[0]):
                at = start + offsets[j]
                for t in range(span):
                    dx = x[at + t] - x[start + t]
                    dy = y[at + t] - y[start + t]
                    dz = z[at + t] - z[start + t]
                    dist2 = dx * dx + dy * dy + dz * dz
                    near = (dist2 <= r2) & (dist2 > 0)
                    inverse = (<float>1 / sqrtf(dist2)) if near else <float>0
                    inside[t] += near
                    sum_x[t] = sum_x[t] + inverse * dx
                    sum_y[t] = sum_y[t] + inverse * dy
                    sum_z[t] = sum_z[t] + inverse * dz
            for i in range(first, end):
                t = base[i] - start
                rx, ry, rz = sum_x[t], sum_y[t], sum_z[t]
                count = <double>inside[t]
                out[i] = (sqrt(rx * rx + ry * ry + rz * rz) / count
                          if count >= min_neighbors else 0.0)
            first = end
    return out_array


def depth_planes(const double[:, :, :] points):
    """The prefilter's depth planes of the ``h x w x 3`` points, the depth in float32:
    where depth is (bool), the depth there (0 elsewhere), and 1 there (0 elsewhere)."""
    cdef Py_ssize_t rows = points.shape[0], cols = points.shape[1], r, c
    valid_array = np.empty((rows, cols), dtype=np.bool_)
    filled_array = np.empty((rows, cols), dtype=np.float32)
    weight_array = np.empty((rows, cols), dtype=np.float32)
    cdef unsigned char[:, ::1] valid = valid_array.view(np.uint8)
    cdef float[:, ::1] filled = filled_array, weight = weight_array
    cdef float z
    cdef bint ok
    with nogil:
        for r in range(rows):
            for c in range(cols):
                z = <float>points[r, c, 2]
                ok = isfinite(z)
                valid[r, c] = ok
                filled[r, c] = z if ok else 0
                weight[r, c] = 1 if ok else 0
    return valid_array, filled_array, weight_array


def levels(const float[:, ::1] sums, const float[:, ::1] weight):
    """The prefilter's smoothed depth (the 3 x 3 ``sums`` over their ``weight``, float32)
    where any was seen, and 0 (the highest's input) or inf (the lowest's) elsewhere."""
    cdef Py_ssize_t rows = sums.shape[0], cols = sums.shape[1], r, c
    high_array = np.empty((rows, cols), dtype=np.float32)
    low_array = np.empty((rows, cols), dtype=np.float32)
    cdef float[:, ::1] high = high_array, low = low_array
    cdef float smooth
    cdef bint seen
    with nogil:
        for r in range(rows):
            for c in range(cols):
                seen = weight[r, c] > 0
                smooth = sums[r, c] / weight[r, c] if seen else 0
                high[r, c] = smooth
                low[r, c] = smooth if seen else INFINITY
    return high_array, low_array


def stepped(const unsigned char[:, ::1] valid, const float[:, ::1] high,
            const float[:, ::1] low, const unsigned char[:, ::1] missing, float step):
    """The prefilter's verdict (``h x w`` bool): depth here, and a range (``high - low``,
    float32) over ``step`` or missing depth in the window."""
    cdef Py_ssize_t rows = valid.shape[0], cols = valid.shape[1], r, c
    out_array = np.empty((rows, cols), dtype=np.bool_)
    cdef unsigned char[:, ::1] out = out_array.view(np.uint8)
    with nogil:
        for r in range(rows):
            for c in range(cols):
                out[r, c] = valid[r, c] and (high[r, c] - low[r, c] > step
                                             or missing[r, c] != 0)
    return out_array


def size_groups(const int64_t[:, :] cells, const unsigned char[:, :] candidates):
    """The candidates grouped by window size (``cells``), in two passes: the sizes that
    occur (ascending), where each one's points start in the rows and columns that follow
    (and where the last ends), and those rows and columns, in row order within each size
    (``np.unique`` alone costs tens of microseconds)."""
    cdef Py_ssize_t rows = cells.shape[0], cols = cells.shape[1], r, c, k, size, n = 0
    cdef int64_t largest = 0
    with nogil:
        for r in range(rows):
            for c in range(cols):
                if candidates[r, c]:
                    largest = max(largest, cells[r, c])
    cdef int64_t[::1] at = np.zeros(largest + 2, dtype=np.int64)
    with nogil:
        # How many of each size, then where each size's points start.
        for r in range(rows):
            for c in range(cols):
                if candidates[r, c]:
                    at[cells[r, c] + 1] += 1
        for size in range(largest + 1):
            n += at[size + 1] > 0
            at[size + 1] += at[size]
    sizes_array = np.empty(n, dtype=np.int64)
    starts_array = np.empty(n + 1, dtype=np.int64)
    rows_array = np.empty(at[largest + 1], dtype=np.int64)
    cols_array = np.empty(at[largest + 1], dtype=np.int64)
    cdef int64_t[::1] sizes = sizes_array, starts = starts_array
    cdef int64_t[::1] at_rows = rows_array, at_cols = cols_array
    with nogil:
        k = 0
        for size in range(largest + 1):
            if at[size + 1] > at[size]:
                sizes[k], starts[k] = size, at[size]
                k += 1
        starts[n] = at[largest + 1]
        for r in range(rows):
            for c in range(cols):
                if candidates[r, c]:
                    k = at[cells[r, c]]
                    at_rows[k], at_cols[k] = r, c
                    at[cells[r, c]] = k + 1
    return sizes_array, starts_array, rows_array, cols_array
