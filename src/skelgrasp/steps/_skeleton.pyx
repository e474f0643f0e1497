"""The mask's count and coordinate sums for its centroid (:mod:`skelgrasp.steps.skeleton`)."""

from libc.stdint cimport int64_t


def cell_sums(const unsigned char[:, :] cells):
    """How many of the 0/1 ``cells`` are set, and the sums of their columns and rows: the
    moments the centroid needs, of the ten up to the third order that OpenCV's
    ``moments`` computes (integers: exact, as OpenCV's are)."""
    cdef int64_t count = 0, sum_x = 0, sum_y = 0, row_count, row_x
    cdef Py_ssize_t r, c
    with nogil:
        for r in range(cells.shape[0]):
            row_count = row_x = 0
            for c in range(cells.shape[1]):
                row_count += cells[r, c]
                row_x += cells[r, c] * c
            count += row_count
            sum_x += row_x
            sum_y += row_count * r
    return count, sum_x, sum_y
