"""Render: the camera samples seen by the view's virtual camera, on render cells.

A render cell is ``block x block`` view cells (:func:`skelgrasp.view.sampling.sampling`):
as high as its highest sample, an object's where an object sample is on top. The render
cells are then repeated onto the view's cells (:func:`repeat`, :func:`layers`).
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from skelgrasp import compiled
from skelgrasp.masks import box_of
from skelgrasp.morphology import close_ellipse
from skelgrasp.types import VIRTUAL_HEIGHT_M, CameraIntrinsics

UNSEEN_M = -1e3
"""Height of an unseen cell while the view is built (below anything real)."""

Points = tuple[np.ndarray, np.ndarray, np.ndarray]
"""Samples' support coordinates ``(x, y, h)``, each ``h x w`` float32 metres."""

Flags = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""Per sample ``(ok, on_object, blocking, in_space)``, each ``h x w`` bool (:func:`render`)."""


class RenderGrid(NamedTuple):
    """The view's camera as the render loops take it (a tuple: the compiled loops take it
    as it is)."""

    cx: np.float64
    """The principal point, view cells (the projection's offset, in float64)."""
    cy: np.float64
    focal: np.float32
    """The focal length, view cells (the samples' projection, in float32)."""
    block: int
    """View cells per side of a render cell."""
    rows: int
    """Render cells down the view."""
    cols: int
    """Render cells across it."""

    @classmethod
    def of(cls, camera: CameraIntrinsics, block: int) -> RenderGrid:
        """The grid of the view's camera.

        Parameters
        ----------
        camera
            The view's virtual camera, its width and height multiples of ``block``.
        block
            View cells per side of a render cell.

        Returns
        -------
        The grid.
        """
        return cls(np.float64(camera.cx), np.float64(camera.cy), np.float32(camera.fx), block,
                   camera.height // block, camera.width // block)



def layers(heights: np.ndarray, filled: np.ndarray, shadowed: np.ndarray, block: int,
           over: np.float32) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                      np.ndarray]:
    """The view's cells from its render cells.

    Parameters
    ----------
    heights
        ``rows x cols`` float32 render cells, metres above the support (:data:`UNSEEN_M`
        where unseen).
    filled, shadowed
        ``rows x cols`` bool, the render cells filled, and filled as shadows.
    block
        View cells per side of a render cell.
    over
        float32 metres, the frame's object height.

    Returns
    -------
    ``(rows * block) x (cols * block)`` view cells: depth from the virtual camera (float32
    metres, 0 where unseen), height (float32 metres, NaN where unseen), whether raised
    above ``over``, whether filled, whether shadowed (bool).
    """
    return (_layers_loop if compiled.enabled() else _layers)(heights, filled, shadowed, block,
                                                             over)


def _layers(heights: np.ndarray, filled: np.ndarray, shadowed: np.ndarray, block: int,
            over: np.float32) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                       np.ndarray]:
    """The view's cells from its render cells (``heights``, float32, ``UNSEEN_M`` where unseen,
    and the ``filled`` and ``shadowed`` flags, repeated onto their ``block x block`` view
    cells): depth from the virtual camera (0 where unseen), height (NaN where unseen),
    whether raised above ``over``, whether filled and whether shadowed."""
    top, filled, shadowed = (repeat(a, block) for a in (heights, filled, shadowed))
    seen = top > UNSEEN_M / 2
    return (np.where(seen, VIRTUAL_HEIGHT_M - top, 0.0).astype(np.float32),
            np.where(seen, top, np.nan).astype(np.float32), seen & (top > over), filled,
            shadowed)


@compiled.kernel
def _layers_loop(heights: np.ndarray, filled: np.ndarray, shadowed: np.ndarray, block: int,
                 over: np.float32) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                            np.ndarray]:
    """:func:`_layers` one render cell at a time, row after row (:mod:`skelgrasp.compiled`),
    in float32."""
    coarse_h, coarse_w = heights.shape
    shape = (coarse_h * block, coarse_w * block)
    depth = np.empty(shape, dtype=np.float32)
    height = np.empty(shape, dtype=np.float32)
    raised = np.empty(shape, dtype=np.bool_)
    out_filled = np.empty(shape, dtype=np.bool_)
    out_shadowed = np.empty(shape, dtype=np.bool_)
    top_m, unseen = np.float32(VIRTUAL_HEIGHT_M), np.float32(UNSEEN_M / 2)
    zero, nan = np.float32(0.0), np.float32(np.nan)
    # A render row's values first, then onto the view cells.
    d_row = np.empty(coarse_w, dtype=np.float32)
    h_row = np.empty(coarse_w, dtype=np.float32)
    up_row = np.empty(coarse_w, dtype=np.bool_)
    for i in range(coarse_h):
        r = i * block  # the first of the render cell's view rows, copied to the others
        for j in range(coarse_w):
            top = heights[i, j]
            seen = top > unseen
            d_row[j], h_row[j] = (top_m - top, top) if seen else (zero, nan)
            up_row[j] = seen and top > over
        if block == 2:
            # Both view cells of a render cell in one write, of twice the width: a loop
            # that the compiler vectorises (cell by cell it does not), several times faster
            # at the 2 that 640 x 480 and 1280 x 720 frames get.
            pair32, pair8 = np.uint64(0x100000001), np.uint16(0x101)
            d_bits, h_bits = d_row.view(np.uint32), h_row.view(np.uint32)
            up, f, s = up_row.view(np.uint8), filled[i].view(np.uint8), shadowed[i].view(np.uint8)
            d_out, h_out = depth[r].view(np.uint64), height[r].view(np.uint64)
            up_out, f_out = raised[r].view(np.uint16), out_filled[r].view(np.uint16)
            s_out = out_shadowed[r].view(np.uint16)
            for j in range(coarse_w):
                d_out[j] = np.uint64(d_bits[j]) * pair32
                h_out[j] = np.uint64(h_bits[j]) * pair32
                up_out[j] = np.uint16(up[j]) * pair8
                f_out[j] = np.uint16(f[j]) * pair8
                s_out[j] = np.uint16(s[j]) * pair8
        else:
            for j in range(coarse_w):
                for c in range(j * block, (j + 1) * block):
                    depth[r, c] = d_row[j]
                    height[r, c] = h_row[j]
                    raised[r, c] = up_row[j]
                    out_filled[r, c] = filled[i, j]
                    out_shadowed[r, c] = shadowed[i, j]
        for k in range(r + 1, r + block):
            depth[k] = depth[r]
            height[k] = height[r]
            raised[k] = raised[r]
            out_filled[k] = out_filled[r]
            out_shadowed[k] = out_shadowed[r]
    return depth, height, raised, out_filled, out_shadowed


def closed(mask: np.ndarray, size: int, *, within: np.ndarray | None = None,
            block: int = 1) -> np.ndarray:
    """The mask closed by an ellipse ``size`` cells across, and, with ``within``, only in those
    render cells.

    Computed on the mask's box grown by twice the radius: the dilation reaches a radius beyond
    the mask, and the erosion of a cell within that reach looks no farther than another
    radius, so the box gives the closing exactly (the view's own edge is the same edge) at a
    fraction of the cost on a view that is mostly the margin around its objects. Only the
    box's render cells are repeated onto view cells.

    Parameters
    ----------
    mask
        ``H x W`` bool view cells.
    size
        The ellipse's size, cells (odd).
    within
        ``(H / block) x (W / block)`` bool render cells, or None.
    block
        View cells per side of a render cell.

    Returns
    -------
    ``H x W`` bool.
    """
    out = np.zeros(mask.shape, dtype=bool)
    box = box_of(mask, 2 * (size // 2))
    if box is None:
        return out
    closed = close_ellipse(mask[box], size).view(bool)
    if within is not None:
        rows, cols = box
        top, left = rows.start // block, cols.start // block
        cells = repeat(within[top:(rows.stop - 1) // block + 1,
                               left:(cols.stop - 1) // block + 1], block)
        row, col = rows.start - top * block, cols.start - left * block
        closed &= cells[row:row + closed.shape[0], col:col + closed.shape[1]]
    out[box] = closed
    return out


def view_cells(lx: np.ndarray, ly: np.ndarray, h: np.ndarray, flags: np.ndarray,
                camera: CameraIntrinsics, shape: tuple[int, int]) -> np.ndarray:
    """The view cells where the flagged samples fall, projected by the view's camera as
    :func:`render` does.

    Parameters
    ----------
    lx, ly, h
        ``h x w`` float32 support coordinates of the samples, metres.
    flags
        ``h x w`` bool.
    camera
        The view's virtual camera.
    shape
        The view's ``(H, W)``, cells.

    Returns
    -------
    ``H x W`` bool.
    """
    out = np.zeros(shape, dtype=bool)
    distance = np.float32(VIRTUAL_HEIGHT_M) - h[flags]
    u = np.rint(camera.cx + np.float32(camera.fx) * lx[flags] / distance).astype(np.int64)
    v = np.rint(camera.cy - np.float32(camera.fy) * ly[flags] / distance).astype(np.int64)
    inside = (u >= 0) & (u < shape[1]) & (v >= 0) & (v < shape[0])
    out[v[inside], u[inside]] = True
    return out


def render(points: Points, flags: Flags, grid: RenderGrid, over: np.float32
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The camera samples seen by the view's camera, on render cells.

    Parameters
    ----------
    points
        The samples' support coordinates ``(x, y, h)``: each ``h x w`` float32, metres.
    flags
        ``(ok, on_object, blocking, in_space)``, each ``h x w`` bool: the samples with
        depth; those of objects; those raised but not objects; those in the workspace.
    grid
        The view's camera and its render cells.
    over
        float32 metres: a ``blocking`` sample more than this above a cell's highest object
        sample makes the cell not an object's (an arm reaching over an object, a rim over
        its edge, are not the object).

    Returns
    -------
    heights
        ``rows x cols`` float32, per render cell the highest sample (metres above the
        support, :data:`UNSEEN_M` for none).
    objects
        ``rows x cols`` bool: an ``on_object`` sample falls in the cell, none ``blocking``
        lies more than ``over`` above it.
    cells
        ``rows x cols`` bool: an ``in_space`` sample falls in the cell.
    fine
        ``(rows * block) x (cols * block)`` bool, per view cell: an ``on_object`` sample
        falls in it.
    """
    return (_render_loop if compiled.enabled() else _render)(points, flags, grid, over)


def _render(points: Points, flags: Flags, grid: RenderGrid, over: np.float32
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`render` in NumPy: the samples projected in float32, offset in float64."""
    lx, ly, h = points
    ok, on_object, blocking, in_space = flags
    cx, cy, focal, block, coarse_h, coarse_w = grid
    # The samples with depth, by index: each flag below is then one gather.
    sampled = np.flatnonzero(ok)
    seen_h = h.ravel()[sampled]
    distance = np.float32(VIRTUAL_HEIGHT_M) - seen_h
    u = np.rint(cx + focal * lx.ravel()[sampled] / distance).astype(np.int64)
    v = np.rint(cy - focal * ly.ravel()[sampled] / distance).astype(np.int64)
    view_h, view_w = coarse_h * block, coarse_w * block
    inside = (u >= 0) & (u < view_w) & (v >= 0) & (v < view_h)
    sampled, u, v, seen_h = sampled[inside], u[inside], v[inside], seen_h[inside]
    objects = on_object.ravel()[sampled]
    coarse = (coarse_h, coarse_w)
    flat = (v // block) * coarse_w + u // block
    heights = np.full(coarse_h * coarse_w, UNSEEN_M, dtype=np.float32)
    np.maximum.at(heights, flat, seen_h)
    object_top = np.full(coarse_h * coarse_w, UNSEEN_M, dtype=np.float32)
    np.maximum.at(object_top, flat[objects], seen_h[objects])
    blocks = blocking.ravel()[sampled]
    blocker_top = np.full(coarse_h * coarse_w, UNSEEN_M, dtype=np.float32)
    np.maximum.at(blocker_top, flat[blocks], seen_h[blocks])
    on_top = (object_top > UNSEEN_M) & (object_top + over >= blocker_top)
    return (heights.reshape(coarse), on_top.reshape(coarse),
            _cells(flat, in_space.ravel()[sampled], coarse),
            _cells(v * view_w + u, objects, (view_h, view_w)))


@compiled.kernel
def _render_loop(points: Points, flags: Flags, grid: RenderGrid, over: np.float32
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_render` one sample at a time (:mod:`skelgrasp.compiled`), in the same
    precisions: a row's projections first, for every sample (a loop the compiler
    vectorises), then its samples with depth into their cells."""
    lx, ly, h = points
    ok, on_object, blocking, in_space = flags
    cx, cy, focal, block = grid.cx, grid.cy, grid.focal, grid.block
    coarse_h, coarse_w = grid.rows, grid.cols
    view_h, view_w = coarse_h * block, coarse_w * block
    heights = np.full((coarse_h, coarse_w), UNSEEN_M, dtype=np.float32)
    object_top = np.full((coarse_h, coarse_w), UNSEEN_M, dtype=np.float32)
    blocker_top = np.full((coarse_h, coarse_w), UNSEEN_M, dtype=np.float32)
    cells = np.zeros((coarse_h, coarse_w), dtype=np.bool_)
    fine = np.zeros((view_h, view_w), dtype=np.bool_)
    top = np.float32(VIRTUAL_HEIGHT_M)
    across, down = np.empty(h.shape[1]), np.empty(h.shape[1])
    for row in range(h.shape[0]):
        h_row, x_row, y_row = h[row], lx[row], ly[row]
        for col in range(h.shape[1]):
            distance = top - h_row[col]
            across[col] = np.rint(cx + focal * x_row[col] / distance)
            down[col] = np.rint(cy - focal * y_row[col] / distance)
        for col in range(h.shape[1]):
            if not ok[row, col]:
                continue
            seen = h[row, col]
            u, v = int(across[col]), int(down[col])
            if u < 0 or u >= view_w or v < 0 or v >= view_h:
                continue
            i, j = v // block, u // block
            heights[i, j] = max(heights[i, j], seen)
            if on_object[row, col]:
                object_top[i, j] = max(object_top[i, j], seen)
                fine[v, u] = True
            elif blocking[row, col]:
                blocker_top[i, j] = max(blocker_top[i, j], seen)
            if in_space[row, col]:
                cells[i, j] = True
    objects = (object_top > UNSEEN_M) & (object_top + over >= blocker_top)
    return heights, objects, cells, fine


def _cells(flat: np.ndarray, flags: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``shape`` bool: the view cells that a flagged sample falls in."""
    out = np.zeros(shape[0] * shape[1], dtype=bool)
    out[flat[flags]] = True
    return out.reshape(shape)


def repeat(array: np.ndarray, block: int) -> np.ndarray:
    """Each render cell onto its ``block x block`` view cells (OpenCV's nearest-neighbour resize
    by a whole factor, which is np.repeat on both axes in one pass).

    Parameters
    ----------
    array
        ``rows x cols`` render cells, bool or float32.
    block
        View cells per side of a render cell.

    Returns
    -------
    ``(rows * block) x (cols * block)``, the array's dtype.
    """
    if block == 1:
        return array
    if array.dtype == bool:
        if compiled.enabled():
            return _repeat_loop(array.view(np.uint8), block).view(bool)
        return repeat(array.view(np.uint8), block).view(bool)
    return cv2.resize(array, None, fx=block, fy=block, interpolation=cv2.INTER_NEAREST_EXACT)


@compiled.kernel
def _repeat_loop(array: np.ndarray, block: int) -> np.ndarray:
    """:func:`repeat` of a uint8 array (:mod:`skelgrasp.compiled`): at a block of 2 both
    view cells of a render cell in one write of twice the width, which the compiler
    vectorises (OpenCV's resize goes cell by cell, ten times slower)."""
    rows, cols = array.shape
    out = np.empty((rows * block, cols * block), dtype=np.uint8)
    pair = np.uint16(0x101)
    for i in range(rows):
        r = i * block
        if block == 2:
            wide = out[r].view(np.uint16)
            for j in range(cols):
                wide[j] = np.uint16(array[i, j]) * pair
        else:
            for j in range(cols):
                out[r, j * block:(j + 1) * block] = array[i, j]
        for k in range(r + 1, r + block):
            out[k] = out[r]
    return out
