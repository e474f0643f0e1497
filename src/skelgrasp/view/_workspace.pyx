"""The default workspace's passes: the points its hull is taken of, and the lookup of points
in the hull's raster (:mod:`skelgrasp.view.workspace`)."""

import numpy as np

from libc.math cimport INFINITY
from libc.stdint cimport int64_t

from skelgrasp._rounding cimport nearestf


def gathered(const float[:, :] x, const float[:, :] y, const unsigned char[:, :] flags):
    """The flagged ``(x, y)`` as ``(n, 2)`` float32 rows, in row order."""
    cdef Py_ssize_t rows = flags.shape[0], cols = flags.shape[1], r, c, n = 0
    with nogil:
        for r in range(rows):
            for c in range(cols):
                n += flags[r, c] != 0
    out_array = np.empty((n, 2), dtype=np.float32)
    cdef float[:, ::1] out = out_array
    with nogil:
        n = 0
        for r in range(rows):
            for c in range(cols):
                if flags[r, c]:
                    out[n, 0], out[n, 1] = x[r, c], y[r, c]
                    n += 1
    return out_array


def outside_octagon(const float[:, :] xy):
    """Which of the ``(n, 2)`` points lie on or outside the octagon through the extreme
    points along x, y and the diagonals (all of them where that has fewer than 3 corners):
    Akl and Toussaint's filter, which leaves the convex hull to a few per cent of the
    points. The signs of the cross products are exact: float32 coordinates, their
    differences and products in float64."""
    cdef Py_ssize_t n = xy.shape[0], i, k, n_edges = 0, a, b
    cdef int64_t corners[8]
    cdef double best[8]
    cdef double values[8]
    cdef double edges[8][4]
    cdef double x, y, ax, ay, bx, by
    cdef bint inside
    keep_array = np.ones(n, dtype=np.bool_)
    cdef unsigned char[::1] keep = keep_array.view(np.uint8)
    with nogil:
        for k in range(8):
            corners[k], best[k] = 0, -INFINITY
        for i in range(n):
            x, y = xy[i, 0], xy[i, 1]
            # Counterclockwise: the inside lies left of each edge.
            values[0], values[1], values[2], values[3] = x, x + y, y, y - x
            values[4], values[5], values[6], values[7] = -x, -x - y, -y, x - y
            for k in range(8):
                if values[k] > best[k]:
                    best[k], corners[k] = values[k], i
        for k in range(8):
            a, b = corners[k], corners[(k + 1) % 8]
            ax, ay, bx, by = xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1]
            if ax != bx or ay != by:
                edges[n_edges][0], edges[n_edges][1] = ax, ay
                edges[n_edges][2], edges[n_edges][3] = bx - ax, by - ay
                n_edges += 1
        if n_edges >= 3:
            for i in range(n):
                x, y = xy[i, 0], xy[i, 1]
                inside = True
                for k in range(n_edges):
                    if not edges[k][2] * (y - edges[k][1]) - edges[k][3] * (x - edges[k][0]) > 0:
                        inside = False
                        break
                keep[i] = not inside
    return keep_array


def in_raster(const unsigned char[:, ::1] raster, const float[:, ::1] x, const float[:, ::1] y,
              float low_x, float low_y, float scale):
    """Which points ``(x, y)`` (float32) fall on a set cell of the ``raster`` whose cell
    ``(1, 1)`` is at ``(low_x, low_y)``, ``1 / scale`` across: the cell nearest each point,
    rounded half to even as OpenCV's ``remap`` rounds; beyond the raster (and NaN) is
    outside. A row's raster coordinates first (a loop the compiler vectorises), then its
    lookups."""
    cdef Py_ssize_t rows = raster.shape[0], cols = raster.shape[1], r, c
    cdef Py_ssize_t height = x.shape[0], width = x.shape[1]
    out_array = np.zeros((height, width), dtype=np.bool_)
    cdef unsigned char[:, ::1] out = out_array.view(np.uint8)
    cdef float[::1] across = np.empty(max(width, 1), np.float32)
    cdef float[::1] down = np.empty(max(width, 1), np.float32)
    cdef float i, j
    with nogil:
        for r in range(height):
            for c in range(width):
                across[c] = nearestf((x[r, c] - low_x) * scale + <float>1)
                down[c] = nearestf((y[r, c] - low_y) * scale + <float>1)
            for c in range(width):
                i, j = across[c], down[c]
                if 0 <= i < cols and 0 <= j < rows:
                    out[r, c] = raster[<Py_ssize_t>j, <Py_ssize_t>i] != 0
    return out_array
