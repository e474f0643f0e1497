"""A shadow's top, cell by cell (:mod:`skelgrasp.view.shadows`)."""

import numpy as np

from libc.stdint cimport int64_t

from skelgrasp._rounding cimport nearest


def shadow_top(tuple cells, const double[::1] reached, const double[:, ::1] levels, view,
               sensor, const double[:, :] pose, const float[:, :] z, double tolerance):
    """Per render cell (``cells``: rows and columns), the highest of the ``levels`` up to
    ``reached`` at which the camera saw something more than ``tolerance`` nearer than the
    cell's point, from the top down to the first that is blocked: that level's top, 0
    where none. ``levels`` holds a row each of the levels ``L`` (metres above the support,
    ascending), the view camera's height above them ``V - L`` and their tops (a step
    above). ``view`` is the view's camera (``block``, ``half_block``, ``cx``, ``cy``,
    ``focal``, view cells), ``sensor`` the depth camera (``fx``, ``fy``, ``cx``, ``cy``,
    pixels, and the samples' ``stride``), ``pose`` the support frame in the camera frame
    and ``z`` the samples' depth (float32, NaN where missing: not blocked). A cell's point
    at level L in the camera frame is linear in L: ``(V - L) q + L r_z + t``."""
    cdef const int64_t[::1] rows = cells[0], cols = cells[1]
    cdef Py_ssize_t block = view[0]
    cdef double half_block = view[1], view_cx = view[2], view_cy = view[3], focal = view[4]
    cdef double fx = sensor[0], fy = sensor[1], cx = sensor[2], cy = sensor[3]
    cdef Py_ssize_t stride = sensor[4]
    cdef Py_ssize_t n = rows.shape[0], n_levels = levels.shape[1]
    cdef Py_ssize_t z_rows = z.shape[0], z_cols = z.shape[1], i, k, index
    highest_array = np.zeros(n)
    cdef double[::1] highest = highest_array
    cdef double[:, ::1] offsets = np.empty((max(n_levels, 1), 3))
    cdef double q[3]
    # A power of two divides exactly as its reciprocal multiplies, at a fraction of the
    # cost (the sample step is 2 on a 640 x 480 frame, 4 on a 1280 x 720 one).
    cdef bint halving = stride & (stride - 1) == 0
    cdef double inverse = 1.0 / stride
    cdef double across, down, lift, x, y, depth, u, v, col, row
    with nogil:
        # What a level adds to every cell's point, once per level.
        for index in range(n_levels):
            for k in range(3):
                offsets[index, k] = levels[0, index] * pose[k, 2] + pose[k, 3]
        for i in range(n):
            across = (cols[i] * block + half_block - view_cx) / focal
            down = -(rows[i] * block + half_block - view_cy) / focal
            for k in range(3):
                q[k] = across * pose[k, 0] + down * pose[k, 1]
            for index in range(n_levels - 1, -1, -1):
                if not reached[i] >= levels[0, index]:
                    continue
                lift = levels[1, index]
                x = lift * q[0] + offsets[index, 0]
                y = lift * q[1] + offsets[index, 1]
                depth = lift * q[2] + offsets[index, 2]
                u, v = fx * x / depth + cx, fy * y / depth + cy
                if halving:
                    col, row = nearest(u * inverse), nearest(v * inverse)
                else:
                    col, row = nearest(u / stride), nearest(v / stride)
                if (depth > 0 and 0 <= col < z_cols and 0 <= row < z_rows
                        and z[<Py_ssize_t>row, <Py_ssize_t>col] < depth - tolerance):
                    highest[i] = levels[2, index]
                    break
    return highest_array
