"""The cells of a labelling's boxes (:mod:`skelgrasp.view.ring`)."""

import numpy as np

from libc.stdint cimport int64_t


def box_cells(const int[:, ::1] labels, Py_ssize_t count):
    """The cells of the bounding boxes of the parts of a labelling (``count`` labels with
    the background, all below it), together, in one pass over the labels (OpenCV's
    ``connectedComponentsWithStats`` gives the boxes at several times the labelling's
    cost)."""
    cdef Py_ssize_t rows = labels.shape[0], cols = labels.shape[1], r, c, label
    cdef int64_t[::1] top = np.full(count, rows, dtype=np.int64)
    cdef int64_t[::1] bottom = np.full(count, -1, dtype=np.int64)
    cdef int64_t[::1] left = np.full(count, cols, dtype=np.int64)
    cdef int64_t[::1] right = np.full(count, -1, dtype=np.int64)
    cdef int64_t total = 0
    with nogil:
        for r in range(rows):
            for c in range(cols):
                label = labels[r, c]
                if label > 0:
                    top[label] = min(top[label], r)
                    bottom[label] = max(bottom[label], r)
                    left[label] = min(left[label], c)
                    right[label] = max(right[label], c)
        for label in range(1, count):
            total += (bottom[label] - top[label] + 1) * (right[label] - left[label] + 1)
    return total
