"""The contour walk's neighbour lists, start and steps (:mod:`skelgrasp.steps.contour`)."""

import numpy as np

from libc.math cimport INFINITY, sqrt
from libc.stdint cimport int64_t


def neighbour_lists(const double[:, ::1] points, double radius_sq, Py_ssize_t k):
    """For each of the ``(n, 3)`` points, its ``k`` first others by (distance, index) among
    those whose squared distance is below ``radius_sq``: ``(n, k)`` int64, -1 padded.

    A sweep along x: the points in x order, each compared with those after it until their
    x alone is too far, each pair inserted into both rows' sorted lists."""
    cdef Py_ssize_t n = points.shape[0], a, b, i, j, side, row, other, end, slot, m
    out_array = np.full((n, k), -1, dtype=np.int64)
    cdef int64_t[:, ::1] out = out_array
    cdef double[:, ::1] kept = np.empty((n, k))
    cdef int64_t[::1] filled = np.zeros(n, dtype=np.int64)
    cdef int64_t[::1] order = np.argsort(points[:, 0], kind="stable").astype(np.int64)
    # The coordinates in the sweep's order, one contiguous row each: the inner loop reads
    # them in turn.
    cdef double[:, ::1] xyz = np.empty((3, n))
    cdef double dx, dy, dz, dist_sq, dist
    if k == 0:
        return out_array
    with nogil:
        for a in range(n):
            for m in range(3):
                xyz[m, a] = points[order[a], m]
        for a in range(n):
            i = order[a]
            for b in range(a + 1, n):
                dx = xyz[0, b] - xyz[0, a]
                if dx > 0 and dx * dx >= radius_sq:  # so is every later point's distance
                    break
                dy = xyz[1, a] - xyz[1, b]
                dz = xyz[2, a] - xyz[2, b]
                dist_sq = dx * dx + dy * dy + dz * dz
                if not dist_sq < radius_sq:
                    continue
                j = order[b]
                dist = sqrt(dist_sq)
                for side in range(2):
                    row, other = (i, j) if side == 0 else (j, i)
                    # Insert (dist, other) into the row's sorted list, dropping its last.
                    end = filled[row]
                    slot = end
                    while slot > 0 and (dist < kept[row, slot - 1] or (
                            dist == kept[row, slot - 1] and other < out[row, slot - 1])):
                        slot -= 1
                    if slot == k:
                        continue
                    for m in range(min(end, k - 1), slot, -1):
                        kept[row, m] = kept[row, m - 1]
                        out[row, m] = out[row, m - 1]
                    kept[row, slot] = dist
                    out[row, slot] = other
                    filled[row] = min(end + 1, k)
    return out_array


def walk_start(const double[:, :] points, const int64_t[:, :] neighbours,
               const unsigned char[::1] available, Py_ssize_t min_start_links,
               double min_extent_m, double link_radius_m):
    """The walk's start: the available point nearest the camera (least z; the first on a
    tie) with at least ``min_start_links`` neighbours (-1 for none), and per point whether
    it lies at least ``min_extent_m`` from the start and whether within ``link_radius_m``
    (``2 x n`` uint8; empty for no start)."""
    cdef Py_ssize_t n = points.shape[0], i, start = -1
    cdef double nearest = INFINITY, dx, dy, dz, reach
    with nogil:
        for i in range(n):
            if (available[i] and (min_start_links == 0
                                  or neighbours[i, min_start_links - 1] >= 0)
                    and points[i, 2] < nearest):
                start, nearest = i, points[i, 2]
    if start < 0:
        return -1, np.zeros((2, 0), dtype=np.uint8)
    marks_array = np.empty((2, n), dtype=np.uint8)
    cdef unsigned char[:, ::1] marks = marks_array
    with nogil:
        for i in range(n):
            dx = points[i, 0] - points[start, 0]
            dy = points[i, 1] - points[start, 1]
            dz = points[i, 2] - points[start, 2]
            reach = sqrt(dx * dx + dy * dy + dz * dz)
            marks[0, i] = reach >= min_extent_m
            marks[1, i] = reach <= link_radius_m
    return start, marks_array


def walk(const int64_t[:, :] neighbours, unsigned char[::1] free, int64_t[:, ::1] trail,
         int64_t[::1] state, const unsigned char[:, ::1] marks, Py_ssize_t min_points,
         bint check):
    """The walk's steps on its state: ``trail`` holds the path (row 0) and the points seen
    in order (row 1), ``state`` the path's and the seen points' lengths and how many far
    points (``marks`` row 0) the path holds; ``free`` the points not yet visited. Each
    step goes to the head's nearest free neighbour, or backtracks at a dead end.

    Stops where the path could close but for its width (True: it holds ``min_points``,
    has been far from the start, and its head is near it (``marks`` row 1); ``check``
    False skips that test at the head it starts from) or where it is empty (False)."""
    cdef Py_ssize_t n_path = state[0], n_seen = state[1], far = state[2], head, step, m
    cdef bint closing = False
    with nogil:
        while n_path > 0:
            head = trail[0, n_path - 1]
            if check and n_path >= min_points and far > 0 and marks[1, head]:
                closing = True
                break
            check = True
            step = -1
            for m in range(neighbours.shape[1]):
                if neighbours[head, m] < 0:
                    break
                if free[neighbours[head, m]]:
                    step = neighbours[head, m]
                    break
            if step < 0:
                n_path -= 1
                far -= marks[0, trail[0, n_path]]
                continue
            free[step] = False
            trail[1, n_seen] = step
            trail[0, n_path] = step
            n_seen += 1
            n_path += 1
            far += marks[0, step]
    state[0], state[1], state[2] = n_path, n_seen, far
    return closing
