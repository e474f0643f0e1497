"""The per-label tallies of a labelling and its lookups, one pass over its labels each
(:mod:`skelgrasp.masks`)."""

import numpy as np

from libc.stdint cimport int64_t


def part_areas(const int[:, ::1] labels, Py_ssize_t count):
    """Cells per label (int64, ``max(count, largest label + 1)`` of them; NumPy's
    bincount first copies the labels to 64 bits). The background, most of an image, is
    counted in a register: one count in memory for a run of a label waits for the one
    before."""
    cdef Py_ssize_t rows = labels.shape[0], cols = labels.shape[1], r, c, background = 0
    cdef int largest = -1, label
    with nogil:
        for r in range(rows):
            for c in range(cols):
                largest = max(largest, labels[r, c])
    areas_array = np.zeros(max(count, largest + 1), dtype=np.int64)
    cdef int64_t[::1] areas = areas_array
    with nogil:
        for r in range(rows):
            for c in range(cols):
                label = labels[r, c]
                if label == 0:
                    background += 1
                else:
                    areas[label] += 1
        if areas.shape[0]:
            areas[0] += background
    return areas_array


def relabelled(const int[:, ::1] labels, const int[::1] table):
    """Each cell's label looked up in ``table`` (int32; every label must index it): one
    pass, where NumPy's ``table[labels]`` takes the labels' indices to 64 bits first."""
    cdef Py_ssize_t rows = labels.shape[0], cols = labels.shape[1], r, c
    out_array = np.empty((rows, cols), dtype=np.int32)
    cdef int[:, ::1] out = out_array
    with nogil:
        for r in range(rows):
            for c in range(cols):
                out[r, c] = table[labels[r, c]]
    return out_array


def part_summary(const int[:, ::1] labels, Py_ssize_t count,
                 const unsigned char[:, ::1] covered, const unsigned char[:, ::1] objects,
                 const float[:, ::1] heights):
    """Per label (all below ``count``): its cells, its ``covered`` cells (int64) and the
    highest of the ``heights`` on its ``objects`` cells (float32, -inf for none)."""
    areas_array = np.zeros(count, dtype=np.int64)
    seen_array = np.zeros(count, dtype=np.int64)
    top_array = np.full(count, -np.inf, dtype=np.float32)
    cdef int64_t[::1] areas = areas_array, seen = seen_array
    cdef float[::1] top = top_array
    cdef Py_ssize_t r, c
    cdef int label
    with nogil:
        for r in range(labels.shape[0]):
            for c in range(labels.shape[1]):
                label = labels[r, c]
                areas[label] += 1
                if covered[r, c]:
                    seen[label] += 1
                if objects[r, c] and heights[r, c] > top[label]:
                    top[label] = heights[r, c]
    return areas_array, seen_array, top_array


def part_extents(const int[:, :] labels, Py_ssize_t count, const unsigned char[::1] wanted):
    """Per label (all below ``count``), the rows and the columns its cells span (int64;
    0 for a label not ``wanted`` or without cells)."""
    cdef Py_ssize_t rows = labels.shape[0], cols = labels.shape[1], r, c, k
    cdef int64_t[::1] top = np.full(count, rows, dtype=np.int64)
    cdef int64_t[::1] bottom = np.full(count, -1, dtype=np.int64)
    cdef int64_t[::1] left = np.full(count, cols, dtype=np.int64)
    cdef int64_t[::1] right = np.full(count, -1, dtype=np.int64)
    tall_array = np.empty(count, dtype=np.int64)
    wide_array = np.empty(count, dtype=np.int64)
    cdef int64_t[::1] tall = tall_array, wide = wide_array
    cdef int label
    with nogil:
        for r in range(rows):
            for c in range(cols):
                label = labels[r, c]
                if wanted[label]:
                    top[label] = min(top[label], r)
                    bottom[label] = max(bottom[label], r)
                    left[label] = min(left[label], c)
                    right[label] = max(right[label], c)
        for k in range(count):
            tall[k] = max(bottom[k] - top[k] + 1, 0)
            wide[k] = max(right[k] - left[k] + 1, 0)
    return tall_array, wide_array


ctypedef fused value:
    int
    float


def part_maxima(const int[:, ::1] labels, const value[:, ::1] values, Py_ssize_t count):
    """Per label from 1 below ``count``, the largest of its cells' ``values`` (the values'
    dtype; the dtype's lowest, -inf for floats, for a label with no cells). A NaN value is
    never the largest."""
    dtype = np.int32 if value is int else np.float32
    lowest = np.iinfo(np.int32).min if value is int else -np.inf
    out_array = np.full(max(count - 1, 0), lowest, dtype=dtype)
    cdef value[::1] out = out_array
    cdef Py_ssize_t r, c
    cdef int label
    with nogil:
        for r in range(labels.shape[0]):
            for c in range(labels.shape[1]):
                label = labels[r, c]
                if 0 < label < count and values[r, c] > out[label - 1]:
                    out[label - 1] = values[r, c]
    return out_array
