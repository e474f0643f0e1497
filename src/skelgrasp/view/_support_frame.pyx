"""The raised samples' thin pieces (:mod:`skelgrasp.view.support_frame`)."""

import numpy as np

from libc.stdint cimport int64_t


def raised(const unsigned char[:, ::1] above, const unsigned char[:, ::1] rim,
           const unsigned char[:, ::1] opened, Py_ssize_t least):
    """The raised samples (``above``) that the opening left (``opened``, 0 or 1), or that
    lie beyond its ``rim`` in a piece (8-connected) of at least ``least`` of them
    (``h x w`` bool): a pass over the samples and a search through the few beyond the rim
    (a few dozen of them, where a labelling of every sample costs some eighty
    microseconds)."""
    cdef Py_ssize_t rows = above.shape[0], cols = above.shape[1], r, c, i, j, k, m
    cdef Py_ssize_t n = 0, first, size, done
    out_array = np.empty((rows, cols), dtype=np.bool_)
    cdef unsigned char[:, ::1] out = out_array.view(np.uint8)
    with nogil:
        for r in range(rows):
            for c in range(cols):
                out[r, c] = opened[r, c] != 0
                n += above[r, c] & (rim[r, c] ^ 1)
    if n == 0:
        return out_array
    cdef int64_t[::1] at = np.empty(n, dtype=np.int64)
    cdef int64_t[::1] piece = np.empty(n, dtype=np.int64)
    cdef unsigned char[:, ::1] taken = np.zeros((rows, cols), dtype=np.uint8)
    with nogil:
        k = 0
        for r in range(rows):
            for c in range(cols):
                if above[r, c] and not rim[r, c]:
                    at[k] = r * cols + c
                    k += 1
        # Each piece found from its first sample, its samples gathered into ``piece``.
        for k in range(n):
            first = at[k]
            if taken[first // cols, first % cols]:
                continue
            taken[first // cols, first % cols] = True
            piece[0], size, done = first, 1, 0
            while done < size:
                r, c = piece[done] // cols, piece[done] % cols
                done += 1
                for i in range(max(r - 1, 0), min(r + 2, rows)):
                    for j in range(max(c - 1, 0), min(c + 2, cols)):
                        if above[i, j] and not rim[i, j] and not taken[i, j]:
                            taken[i, j] = True
                            piece[size] = i * cols + j
                            size += 1
            if size >= least:
                for m in range(size):
                    out[piece[m] // cols, piece[m] % cols] = True
    return out_array
