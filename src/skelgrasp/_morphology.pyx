"""Binary closing and erosion by a stack of centred row runs on a mask packed 64 cells to a
word (:mod:`skelgrasp.morphology`)."""

import numpy as np

from libc.stdint cimport int64_t, uint64_t

cdef enum:
    WORD_BITS = 64


cdef void _pass(const uint64_t[:, ::1] packed, uint64_t[:, ::1] out, uint64_t[:, :, ::1] runs,
                uint64_t[::1] row, Py_ssize_t cols, const int64_t[::1] half,
                bint erode) noexcept nogil:
    """One dilation (or, with ``erode``, erosion) of the ``rows x words`` packed mask into
    ``out`` (cell ``c`` of a row is bit ``c % 64`` of word ``c // 64``; ``cols`` cells a
    row) by the ellipse of row runs ``half`` (-1: an empty row of the ellipse). Beyond the
    mask's edge is empty for a dilation and full for an erosion, as OpenCV's default
    border. ``runs`` (``widest + 1 x rows x words``) and ``row`` are scratch."""
    cdef Py_ssize_t rows = packed.shape[0], words = packed.shape[1]
    cdef Py_ssize_t reach = half.shape[0] // 2, widest = 0, r, k, j, width, other
    cdef uint64_t full = ~(<uint64_t>0), beyond = full if erode else 0, tail, before, after
    cdef uint64_t left, right
    cdef Py_ssize_t used = cols - (words - 1) * WORD_BITS  # cells in a row's last word
    for j in range(half.shape[0]):
        widest = max(widest, half[j])
    tail = full if used == WORD_BITS else ((<uint64_t>1) << used) - 1
    # Per row and half-width, the row's runs: each bit the OR (AND) of its run's bits.
    for r in range(rows):
        for k in range(words):
            row[k] = packed[r, k]
        # (The last word's cells beyond the row are the border's.)
        row[words - 1] = (row[words - 1] & tail) | (beyond & ~tail)
        for k in range(words):
            runs[0, r, k] = row[k]
        for width in range(1, widest + 1):
            for k in range(words):
                before = row[k - 1] if k > 0 else beyond
                after = row[k + 1] if k + 1 < words else beyond
                # Each bit's neighbour `width` cells left and right (0 < width < 64).
                left = (row[k] << width) | (before >> (WORD_BITS - width))
                right = (row[k] >> width) | (after << (WORD_BITS - width))
                if erode:
                    runs[width, r, k] = runs[width - 1, r, k] & left & right
                else:
                    runs[width, r, k] = runs[width - 1, r, k] | left | right
    for r in range(rows):
        for k in range(words):
            out[r, k] = beyond
        for j in range(half.shape[0]):
            other = r + j - reach
            # (Rows beyond the edge change neither an OR of empty nor an AND of full.)
            if half[j] < 0 or other < 0 or other >= rows:
                continue
            for k in range(words):
                if erode:
                    out[r, k] &= runs[half[j], other, k]
                else:
                    out[r, k] |= runs[half[j], other, k]


def _scratch(Py_ssize_t rows, Py_ssize_t words, const int64_t[::1] half):
    """The passes' scratch for a ``rows x words`` mask and the ellipse ``half``: the rows'
    runs and one row."""
    cdef Py_ssize_t widest = 0, j
    for j in range(half.shape[0]):
        widest = max(widest, half[j])
    return (np.empty((widest + 1, rows, words), dtype=np.uint64),
            np.empty(words, dtype=np.uint64))


def erode_packed(const uint64_t[:, ::1] packed, Py_ssize_t cols, const int64_t[::1] half):
    """The ``rows x words`` packed mask (``cols`` cells a row) eroded by the ellipse of row
    runs ``half`` (as :func:`close_packed` takes it), as OpenCV's ``erode`` with its
    default border (nothing erodes in from beyond the edge)."""
    cdef Py_ssize_t rows = packed.shape[0], words = packed.shape[1]
    eroded_array = np.empty((rows, words), dtype=np.uint64)
    cdef uint64_t[:, ::1] eroded = eroded_array
    cdef uint64_t[:, :, ::1] runs
    cdef uint64_t[::1] row
    runs, row = _scratch(rows, words, half)
    with nogil:
        _pass(packed, eroded, runs, row, cols, half, True)
    return eroded_array


def close_packed(const uint64_t[:, ::1] packed, Py_ssize_t cols, const int64_t[::1] half):
    """The ``rows x words`` packed mask (``cols`` cells a row) closed by the ellipse of
    row runs ``half`` (each row's half-width, -1 for none, all below 64): a dilation, then
    an erosion, as OpenCV's ``morphologyEx`` closes."""
    cdef Py_ssize_t rows = packed.shape[0], words = packed.shape[1]
    dilated_array = np.empty((rows, words), dtype=np.uint64)
    closed_array = np.empty((rows, words), dtype=np.uint64)
    cdef uint64_t[:, ::1] dilated = dilated_array, closed = closed_array
    cdef uint64_t[:, :, ::1] runs
    cdef uint64_t[::1] row
    runs, row = _scratch(rows, words, half)
    with nogil:
        _pass(packed, dilated, runs, row, cols, half, False)
        _pass(dilated, closed, runs, row, cols, half, True)
    return closed_array
