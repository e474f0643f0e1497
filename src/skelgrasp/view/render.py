"""Render: the camera samples seen by the view's virtual camera, on render cells.

A render cell is ``block x block`` view cells (:func:`skelgrasp.view.sampling.sampling`):
as high as its highest sample, an object's where an object sample is on top. The render
cells are then repeated onto the view's cells (:func:`repeat`, :func:`layers`).
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from skelgrasp.masks import as_cells, box_of
from skelgrasp.morphology import close_ellipse
from skelgrasp.types import VIRTUAL_HEIGHT_M, CameraIntrinsics
from skelgrasp.view import _render

UNSEEN_M = -1e3
"""Height of an unseen cell while the view is built (below anything real)."""

Points = tuple[np.ndarray, np.ndarray, np.ndarray]
"""Samples' support coordinates ``(x, y, h)``, each ``h x w`` float32 metres."""

Flags = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""Per sample ``(ok, on_object, blocking, in_space)``, each ``h x w`` bool (:func:`render`)."""


class RenderGrid(NamedTuple):
    """The view's camera as the render kernel takes it (a tuple)."""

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
    return _render.layers(*(np.ascontiguousarray(a) for a in (
        heights, as_cells(filled), as_cells(shadowed))), block, over,
                          VIRTUAL_HEIGHT_M, UNSEEN_M / 2)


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
    # (Rows in a row: the kernel's loops run along them in SIMD lanes.)
    return _render.render(tuple(np.ascontiguousarray(p) for p in points),
                          tuple(np.ascontiguousarray(as_cells(f)) for f in flags), grid, over,
                          VIRTUAL_HEIGHT_M, UNSEEN_M)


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
        return _render.repeat(array.view(np.uint8), block).view(bool)
    return cv2.resize(array, None, fx=block, fy=block, interpolation=cv2.INTER_NEAREST_EXACT)
