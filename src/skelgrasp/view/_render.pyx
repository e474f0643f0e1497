"""The render's passes: the samples onto render cells, and the render cells onto view
cells (:mod:`skelgrasp.view.render`)."""

import numpy as np

from libc.math cimport NAN
from libc.string cimport memcpy

from skelgrasp._rounding cimport nearest


def render(tuple points, tuple flags, grid, float over, float top, float unseen):
    """The samples (``points``: ``x``, ``y``, ``h``, float32; ``flags``: ``ok``,
    ``on_object``, ``blocking``, ``in_space``, uint8) seen by the view's camera (``grid``:
    ``cx``, ``cy``, ``focal``, ``block``, ``rows``, ``cols``) from ``top`` metres, on
    render cells: the highest sample (``unseen`` for none), whether an object's (none
    blocking more than ``over`` above it), whether in the workspace, and per view cell
    whether an object sample falls there. The projection in float32, its offset in float64,
    rounded half to even; a row's projections first, for every sample (a loop the compiler
    vectorises), then its samples with depth into their cells."""
    cdef const float[:, ::1] lx = points[0], ly = points[1], h = points[2]
    cdef const unsigned char[:, ::1] ok = flags[0], on_object = flags[1]
    cdef const unsigned char[:, ::1] blocking = flags[2], in_space = flags[3]
    cdef double cx = grid[0], cy = grid[1]
    cdef float focal = grid[2]
    cdef Py_ssize_t block = grid[3], coarse_h = grid[4], coarse_w = grid[5]
    cdef Py_ssize_t view_h = coarse_h * block, view_w = coarse_w * block
    cdef Py_ssize_t rows = h.shape[0], cols = h.shape[1], r, c, u, v, i, j
    heights_array = np.full((coarse_h, coarse_w), unseen, dtype=np.float32)
    objects_array = np.empty((coarse_h, coarse_w), dtype=np.bool_)
    cells_array = np.zeros((coarse_h, coarse_w), dtype=np.bool_)
    fine_array = np.zeros((view_h, view_w), dtype=np.bool_)
    cdef float[:, ::1] heights = heights_array
    cdef float[:, ::1] object_top = np.full((coarse_h, coarse_w), unseen, dtype=np.float32)
    cdef float[:, ::1] blocker_top = np.full((coarse_h, coarse_w), unseen, dtype=np.float32)
    cdef unsigned char[:, ::1] objects = objects_array.view(np.uint8)
    cdef unsigned char[:, ::1] cells = cells_array.view(np.uint8)
    cdef unsigned char[:, ::1] fine = fine_array.view(np.uint8)
    cdef double[::1] across = np.empty(max(cols, 1)), down = np.empty(max(cols, 1))
    cdef float distance, seen
    with nogil:
        for r in range(rows):
            for c in range(cols):
                distance = top - h[r, c]
                across[c] = nearest(cx + <double>(focal * lx[r, c] / distance))
                down[c] = nearest(cy - <double>(focal * ly[r, c] / distance))
            for c in range(cols):
                # (NaN and the infinite fail the comparisons: off the view.)
                if not (ok[r, c] and across[c] >= 0 and across[c] < view_w and down[c] >= 0
                        and down[c] < view_h):
                    continue
                seen = h[r, c]
                u, v = <Py_ssize_t>across[c], <Py_ssize_t>down[c]
                i, j = v // block, u // block
                if seen > heights[i, j]:
                    heights[i, j] = seen
                if on_object[r, c]:
                    if seen > object_top[i, j]:
                        object_top[i, j] = seen
                    fine[v, u] = True
                elif blocking[r, c]:
                    if seen > blocker_top[i, j]:
                        blocker_top[i, j] = seen
                if in_space[r, c]:
                    cells[i, j] = True
        for i in range(coarse_h):
            for j in range(coarse_w):
                objects[i, j] = (object_top[i, j] > unseen) & (
                    object_top[i, j] + over >= blocker_top[i, j])
    return heights_array, objects_array, cells_array, fine_array


def layers(const float[:, ::1] heights, const unsigned char[:, ::1] filled,
           const unsigned char[:, ::1] shadowed, Py_ssize_t block, float over, float top,
           float unseen):
    """The view's cells from its render cells (``heights``, float32, below ``unseen``
    where unseen, and the ``filled`` and ``shadowed`` flags, repeated onto their ``block x
    block`` view cells): depth from the virtual camera ``top`` metres up (0 where unseen),
    height (NaN where unseen), whether raised above ``over``, whether filled and whether
    shadowed, in float32; a render row's values first, then onto its view cells."""
    cdef Py_ssize_t coarse_h = heights.shape[0], coarse_w = heights.shape[1]
    cdef Py_ssize_t rows = coarse_h * block, cols = coarse_w * block, i, j, r, c, k
    depth_array = np.empty((rows, cols), dtype=np.float32)
    height_array = np.empty((rows, cols), dtype=np.float32)
    raised_array = np.empty((rows, cols), dtype=np.bool_)
    filled_array = np.empty((rows, cols), dtype=np.bool_)
    shadowed_array = np.empty((rows, cols), dtype=np.bool_)
    cdef float[:, ::1] depth = depth_array, height = height_array
    cdef unsigned char[:, ::1] raised = raised_array.view(np.uint8)
    cdef unsigned char[:, ::1] out_filled = filled_array.view(np.uint8)
    cdef unsigned char[:, ::1] out_shadowed = shadowed_array.view(np.uint8)
    cdef float[::1] d_row = np.empty(max(coarse_w, 1), dtype=np.float32)
    cdef float[::1] h_row = np.empty(max(coarse_w, 1), dtype=np.float32)
    cdef unsigned char[::1] up_row = np.empty(max(coarse_w, 1), dtype=np.uint8)
    cdef float value
    cdef bint seen
    if cols == 0:
        return depth_array, height_array, raised_array, filled_array, shadowed_array
    with nogil:
        for i in range(coarse_h):
            r = i * block  # the first of the render cell's view rows, copied to the others
            for j in range(coarse_w):
                value = heights[i, j]
                seen = value > unseen
                d_row[j] = top - value if seen else 0
                h_row[j] = value if seen else NAN
                up_row[j] = seen and value > over
            if block == 2:
                # Both view cells of a render cell side by side: a loop the compiler
                # vectorises (the general one it does not), several times faster at the 2
                # that 640 x 480 and 1280 x 720 frames get.
                for j in range(coarse_w):
                    depth[r, 2 * j] = depth[r, 2 * j + 1] = d_row[j]
                    height[r, 2 * j] = height[r, 2 * j + 1] = h_row[j]
                    raised[r, 2 * j] = raised[r, 2 * j + 1] = up_row[j]
                    out_filled[r, 2 * j] = out_filled[r, 2 * j + 1] = filled[i, j]
                    out_shadowed[r, 2 * j] = out_shadowed[r, 2 * j + 1] = shadowed[i, j]
            else:
                for j in range(coarse_w):
                    for c in range(j * block, (j + 1) * block):
                        depth[r, c] = d_row[j]
                        height[r, c] = h_row[j]
                        raised[r, c] = up_row[j]
                        out_filled[r, c] = filled[i, j]
                        out_shadowed[r, c] = shadowed[i, j]
            for k in range(r + 1, r + block):
                memcpy(&depth[k, 0], &depth[r, 0], cols * sizeof(float))
                memcpy(&height[k, 0], &height[r, 0], cols * sizeof(float))
                memcpy(&raised[k, 0], &raised[r, 0], cols)
                memcpy(&out_filled[k, 0], &out_filled[r, 0], cols)
                memcpy(&out_shadowed[k, 0], &out_shadowed[r, 0], cols)
    return depth_array, height_array, raised_array, filled_array, shadowed_array


def repeat(const unsigned char[:, :] cells, Py_ssize_t block):
    """Each of the uint8 ``cells`` onto its ``block x block`` (OpenCV's nearest-neighbour
    resize goes cell by cell, ten times slower)."""
    cdef Py_ssize_t rows = cells.shape[0], cols = cells.shape[1], i, j, r, c, k
    out_array = np.empty((rows * block, cols * block), dtype=np.uint8)
    cdef unsigned char[:, ::1] out = out_array
    if cols == 0:
        return out_array
    with nogil:
        for i in range(rows):
            r = i * block
            if block == 2:  # (as in layers: a loop the compiler vectorises)
                for j in range(cols):
                    out[r, 2 * j] = out[r, 2 * j + 1] = cells[i, j]
            else:
                for j in range(cols):
                    for c in range(j * block, (j + 1) * block):
                        out[r, c] = cells[i, j]
            for k in range(r + 1, r + block):
                memcpy(&out[k, 0], &out[r, 0], cols * block)
    return out_array
