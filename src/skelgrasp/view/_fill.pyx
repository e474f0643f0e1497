"""The fill's passes: the sampling gaps, the holes and their rims, and the filled cells
(:mod:`skelgrasp.view.fill`)."""

import numpy as np

from libc.math cimport INFINITY, isfinite
from libc.stdint cimport int64_t


def gaps(const float[:, ::1] heights, const unsigned char[:, ::1] area, float unseen):
    """The sampling gaps (cells not above ``unseen``, with at least 3 seen of their 3 x 3,
    none beyond the edge) filled with the highest height of their 3 x 3: the heights
    (float32), the cells seen or filled so, the gap cells, and the holes left inside
    ``area`` (bool). In two passes: per row, each cell's seen count and highest height
    over its row's three; then per cell, those of the rows above and below with its own
    (loops the compiler vectorises)."""
    cdef Py_ssize_t rows = heights.shape[0], cols = heights.shape[1], r, c
    cdef unsigned char[:, ::1] count = np.empty((rows, cols), dtype=np.uint8)
    cdef float[:, ::1] top = np.empty((rows, cols), dtype=np.float32)
    out_array = np.empty((rows, cols), dtype=np.float32)
    seen_array = np.empty((rows, cols), dtype=np.bool_)
    gap_array = np.empty((rows, cols), dtype=np.bool_)
    hole_array = np.empty((rows, cols), dtype=np.bool_)
    cdef float[:, ::1] out = out_array
    cdef unsigned char[:, ::1] seen_out = seen_array.view(np.uint8)
    cdef unsigned char[:, ::1] gap = gap_array.view(np.uint8)
    cdef unsigned char[:, ::1] hole = hole_array.view(np.uint8)
    cdef unsigned char seen, filled, around
    cdef float highest, other
    with nogil:
        for r in range(rows):
            for c in range(cols):
                count[r, c] = heights[r, c] > unseen
                top[r, c] = heights[r, c]
            for c in range(1, cols):
                count[r, c] += heights[r, c - 1] > unseen
                other = heights[r, c - 1]
                top[r, c] = other if other > top[r, c] else top[r, c]
            for c in range(cols - 1):
                count[r, c] += heights[r, c + 1] > unseen
                other = heights[r, c + 1]
                top[r, c] = other if other > top[r, c] else top[r, c]
        for r in range(rows):
            for c in range(cols):
                around = count[r, c]
                highest = top[r, c]
                if r > 0:
                    around += count[r - 1, c]
                    highest = top[r - 1, c] if top[r - 1, c] > highest else highest
                if r + 1 < rows:
                    around += count[r + 1, c]
                    highest = top[r + 1, c] if top[r + 1, c] > highest else highest
                seen = heights[r, c] > unseen
                filled = (seen ^ 1) & (around >= 3)
                out[r, c] = highest if filled else heights[r, c]
                gap[r, c] = filled
                seen_out[r, c] = seen | filled
                hole[r, c] = ((seen | filled) ^ 1) & (area[r, c] != 0)
    return out_array, seen_array, gap_array, hole_array


cdef void _largest_around(const int[:, ::1] labels, int[:, ::1] across,
                          int[:, ::1] near) noexcept nogil:
    """The largest label in each cell's 3 x 3 window (``near``), in a row pass (into
    ``across``) and a column pass. (At the top and the bottom the row itself stands in for
    the missing one, which a maximum does not notice.)"""
    cdef Py_ssize_t rows = labels.shape[0], cols = labels.shape[1], r, c, up, down
    for r in range(rows):
        for c in range(cols):
            across[r, c] = labels[r, c]
        for c in range(1, cols):
            across[r, c] = max(across[r, c], labels[r, c - 1])
        for c in range(cols - 1):
            across[r, c] = max(across[r, c], labels[r, c + 1])
    for r in range(rows):
        up, down = max(r - 1, 0), min(r + 1, rows - 1)
        for c in range(cols):
            near[r, c] = max(max(across[up, c], across[r, c]), across[down, c])


def holes(const unsigned char[:, ::1] seen, tuple hole_labels, const float[:, ::1] out,
          tuple part_labels, float object_height, const unsigned char[:, ::1] reach,
          Py_ssize_t table_cells):
    """The holes (``hole_labels``: 4-connected labels and their count) as index lists in
    row order: their cells' rows and columns, the lowest height of ``out`` on each cell's
    hole's rim (float32; inf for none), and of the cells ``reach`` holds outside a cavity,
    the indices and the highest rim height (float64): what may hide in a shadow.

    A rim cell is seen with a hole in its 3 x 3, and takes the largest label there.
    ``part_labels`` labels the raised cells above ``object_height``: a hole ringed by one
    part alone and no support (no rim cell at or below ``object_height``) is its cavity.
    The distinct parts around each hole are marked in a table, where it has at most
    ``table_cells`` (hole, part) pairs, or counted over the sorted pairs."""
    cdef const int[:, ::1] labels = hole_labels[0]
    cdef const int[:, ::1] parts = part_labels[0]
    cdef Py_ssize_t count = hole_labels[1], n_parts = part_labels[1]
    cdef Py_ssize_t rows = labels.shape[0], cols = labels.shape[1], r, c, k, i
    cdef Py_ssize_t n_hole = 0, n_rim = 0, n_asked = 0
    cdef int[:, ::1] across = np.empty((rows, cols), dtype=np.int32)
    cdef int[:, ::1] near = np.empty((rows, cols), dtype=np.int32)
    cdef int label
    cdef float height
    cdef int64_t code
    with nogil:
        _largest_around(labels, across, near)
        for r in range(rows):  # (counted without branches: a loop the compiler vectorises)
            for c in range(cols):
                n_hole += labels[r, c] > 0
                n_rim += (labels[r, c] <= 0) & (seen[r, c] != 0) & (near[r, c] > 0)
    rows_array = np.empty(n_hole, dtype=np.int64)
    cols_array = np.empty(n_hole, dtype=np.int64)
    codes_array = np.empty(n_rim, dtype=np.int64)
    cdef int64_t[::1] hole_rows = rows_array, hole_cols = cols_array, codes = codes_array
    cdef float[::1] lowest = np.full(count, np.inf, dtype=np.float32)
    cdef float[::1] rim_top = np.zeros(count, dtype=np.float32)
    cdef int64_t[::1] support_around = np.zeros(count, dtype=np.int64)
    cdef int64_t[::1] objects_around = np.zeros(count, dtype=np.int64)
    with nogil:
        k = i = 0
        for r in range(rows):
            for c in range(cols):
                if labels[r, c] > 0:
                    hole_rows[k], hole_cols[k] = r, c
                    k += 1
                elif seen[r, c] and near[r, c] > 0:
                    label = near[r, c]
                    height = out[r, c]
                    if height < lowest[label]:
                        lowest[label] = height
                    if height > rim_top[label]:
                        rim_top[label] = height
                    if height <= object_height:
                        support_around[label] += 1
                    codes[i] = <int64_t>label * n_parts + parts[r, c]
                    i += 1
        lowest[0] = INFINITY
    cdef unsigned char[::1] table
    if count * n_parts <= table_cells:
        table = np.zeros(count * n_parts, dtype=np.uint8)
        with nogil:
            for i in range(n_rim):
                code = codes[i]
                if code % n_parts > 0 and not table[code]:
                    table[code] = True
                    objects_around[code // n_parts] += 1
    else:
        codes_array.sort()
        with nogil:
            for i in range(n_rim):
                if (i == 0 or codes[i] != codes[i - 1]) and codes[i] % n_parts > 0:
                    objects_around[codes[i] // n_parts] += 1
    value_array = np.empty(n_hole, dtype=np.float32)
    asked_array = np.empty(n_hole, dtype=np.int64)
    top_array = np.empty(n_hole, dtype=np.float64)
    cdef float[::1] value = value_array
    cdef int64_t[::1] asked = asked_array
    cdef double[::1] asked_top = top_array
    with nogil:
        for k in range(n_hole):
            r, c = hole_rows[k], hole_cols[k]
            label = labels[r, c]
            value[k] = lowest[label]
            if not (objects_around[label] == 1 and support_around[label] == 0) and reach[r, c]:
                asked[n_asked] = k
                asked_top[n_asked] = rim_top[label]
                n_asked += 1
    return rows_array, cols_array, value_array, asked_array[:n_asked], top_array[:n_asked]


def filled_in(float[:, :] out, unsigned char[:, :] filled, const int64_t[::1] rows,
              const int64_t[::1] cols, const float[::1] value):
    """The cells at ``rows``, ``cols`` whose ``value`` is finite take it in ``out`` and are
    flagged in ``filled`` (both in place)."""
    cdef Py_ssize_t k
    with nogil:
        for k in range(value.shape[0]):
            if isfinite(value[k]):
                out[rows[k], cols[k]] = value[k]
                filled[rows[k], cols[k]] = True
