"""The intruders' passes: the depth jumps between samples and the raised parts that touch
the view's edge (:mod:`skelgrasp.view.intruders`)."""

import numpy as np

from libc.math cimport fabsf
from libc.stdint cimport int32_t


def parts_touching(const unsigned char[:, :] mask, const unsigned char[:, :] seeds):
    """The 8-connected parts of ``mask`` that hold a ``seeds`` cell (``h x w`` bool), by a
    flood from the seeds: its cost is the parts', not the image's (an intruder is a small
    part of the view). The flood fills a row's run at a time and looks for runs in the
    rows above and below it (a tote's walls are tens of thousands of samples: cell by
    cell, with a stack entry each, it cost three times as much)."""
    cdef Py_ssize_t rows = mask.shape[0], cols = mask.shape[1]
    cdef Py_ssize_t r0, c0, r, c, rr, x, left, right, start, end, top, k
    out_array = np.zeros((rows, cols), dtype=np.bool_)
    cdef unsigned char[:, ::1] out = out_array.view(np.uint8)
    # A run is pushed at most once from the row above it and once from the row below.
    cdef int32_t[::1] stack_rows = np.empty(2 * rows * cols + 1, dtype=np.int32)
    cdef int32_t[::1] stack_cols = np.empty(2 * rows * cols + 1, dtype=np.int32)
    with nogil:
        for r0 in range(rows):
            for c0 in range(cols):
                if not (mask[r0, c0] and seeds[r0, c0]) or out[r0, c0]:
                    continue
                stack_rows[0], stack_cols[0] = r0, c0
                top = 1
                while top > 0:
                    top -= 1
                    r, c = stack_rows[top], stack_cols[top]
                    if out[r, c]:
                        continue  # filled since it was pushed
                    left, right = c, c
                    while left > 0 and mask[r, left - 1] and not out[r, left - 1]:
                        left -= 1
                    while right < cols - 1 and mask[r, right + 1] and not out[r, right + 1]:
                        right += 1
                    for k in range(left, right + 1):
                        out[r, k] = True
                    # 8-connected: the runs beside it reach one cell beyond its ends.
                    start, end = max(left - 1, 0), min(right + 1, cols - 1)
                    for rr in range(r - 1, r + 2, 2):
                        if rr < 0 or rr >= rows:
                            continue
                        x = start
                        while x <= end:
                            if mask[rr, x] and not out[rr, x]:
                                stack_rows[top], stack_cols[top] = rr, x
                                top += 1
                                while x <= end and mask[rr, x] and not out[rr, x]:
                                    x += 1
                            else:
                                x += 1
    return out_array


def jumps(const float[:, ::1] z, float share):
    """``h x w`` bool: the samples that step more than ``share`` of the depth ``z``
    (float32) to a 4-neighbour, a row of neighbours at a time: each pair's test into a row
    of flags, then onto both cells (loops the compiler vectorises)."""
    cdef Py_ssize_t rows = z.shape[0], cols = z.shape[1], r, c
    out_array = np.zeros((rows, cols), dtype=np.bool_)
    cdef unsigned char[:, ::1] out = out_array.view(np.uint8)
    cdef unsigned char[::1] step = np.empty(max(cols, 1), dtype=np.uint8)
    with nogil:
        for r in range(rows):
            for c in range(cols - 1):
                step[c] = fabsf(z[r, c + 1] - z[r, c]) > share * z[r, c + 1]
            for c in range(cols - 1):
                out[r, c + 1] |= step[c]
            for c in range(cols - 1):
                out[r, c] |= step[c]
            if r > 0:
                for c in range(cols):
                    step[c] = fabsf(z[r, c] - z[r - 1, c]) > share * z[r, c]
                for c in range(cols):
                    out[r, c] |= step[c]
                    out[r - 1, c] |= step[c]
    return out_array
