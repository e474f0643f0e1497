"""Fill: the view's cells that no camera sample fell in.

Gaps of a cell or two between samples take their highest seen neighbour, and the wider gaps
between a sparse surface's samples their mean height (:mod:`skelgrasp.view.sparse`). Other
holes inside the support's area are shadows (filled with the top of what could hide there,
:mod:`skelgrasp.view.shadows`), dropouts (the rim's lowest height: the support beside an
object) or an object's cavity (its rim's lowest height too). Holes outside the support's area
stay unknown.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from skelgrasp.masks import as_cells
from skelgrasp.view import _fill
from skelgrasp.view.render import UNSEEN_M
from skelgrasp.view.sparse import sparse_fill


def fill(heights: np.ndarray, area: np.ndarray,
          shadow_top: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None, *,
          object_height_m: float, reach: np.ndarray,
          sparse: tuple[np.ndarray, float] | None = None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Fill sampling gaps with their highest seen neighbour, then the holes a sparse
    surface covers (:func:`.sparse.sparse_fill`); then holes inside ``area``.

    A hole cell in an occlusion shadow may hide anything up to the line of sight: it is filled
    with the highest of its heights (every :data:`.shadows.SHADOW_STEP_M` up to the highest
    seen) at which the camera's view is blocked (``shadow_top``), plus a step. Behind an
    object that is a ramp from its top down to the support. (Filling shadows with the support
    instead lands fingers on hidden neighbours and on the far side of round objects: in the
    simulator, tilted 30 degrees, clutter success fell from 91 to 84 %.) A hole the camera
    sees down to the support is a dropout, and a hole ringed by one object alone is its
    cavity: both take their rim's lowest height.

    Parameters
    ----------
    heights
        ``rows x cols`` float32 render cells, metres above the support
        (:data:`.render.UNSEEN_M` where unseen).
    area
        ``rows x cols`` bool, the render cells over the support's area: holes elsewhere stay
        unseen.
    shadow_top
        The top of the hidden space at render cells (rows, columns, the highest level to try;
        :meth:`.shadows.Sightlines.top`), or None to fill shadows like dropouts.
    object_height_m
        The frame's object height, metres.
    reach
        ``rows x cols`` bool, the render cells within a gripper's reach of an object: shadows
        beyond it (where no finger or palm can come) are filled like dropouts.
    sparse
        The render cells of sparse surfaces' object samples (``rows x cols`` bool) and
        ``sparse_surface_m`` in render cells, or None for none.

    Returns
    -------
    The ``rows x cols`` float32 heights (metres), the cells filled either way, those filled
    as shadows and those filled as sparse surfaces (bool).
    """
    # (Contiguous rows: the kernels' loops run along them in SIMD lanes.)
    out, seen, gap, hole = _fill.gaps(np.ascontiguousarray(heights),
                                      np.ascontiguousarray(as_cells(area)), UNSEEN_M / 2)
    filled = gap.copy()
    shadowed = np.zeros_like(filled)
    covered = np.zeros_like(filled)
    if sparse is not None and hole.any():
        rows, cols, values = sparse_fill(out, sparse[0], hole, radius_cells=sparse[1])
        out[rows, cols] = values
        covered[rows, cols] = True
        filled |= covered
        seen |= covered
        hole &= ~covered
    if not hole.any():
        return out, filled, shadowed, covered
    count, labels = cv2.connectedComponents(hole.view(np.uint8), connectivity=4)
    n_parts, parts = cv2.connectedComponents((seen & (out > object_height_m)).view(np.uint8),
                                             connectivity=8)
    # A hole ringed by one object alone and no support is its cavity (a mug's inside, seen
    # past its near rim): left to the finger as a hollow the object holds open.
    hole_rows, hole_cols, value, asked, rim_top = _fill.holes(
        seen.view(np.uint8), (labels, count), out, (parts, n_parts), np.float32(object_height_m),
        np.ascontiguousarray(as_cells(reach)), PAIR_TABLE_CELLS)
    if shadow_top is not None and asked.size:
        # Every height from the support up to the hole's highest rim, in steps: a cell may
        # be hidden by a near object low down and by a taller one behind it higher up.
        rows, cols = hole_rows[asked], hole_cols[asked]
        highest = shadow_top(rows, cols, rim_top)
        shadow = highest > 0
        value[asked[shadow]] = highest[shadow]
        shadowed[rows[shadow], cols[shadow]] = True
    _fill.filled_in(out, filled.view(np.uint8), hole_rows, hole_cols, value)
    return out, filled, shadowed, covered


PAIR_TABLE_CELLS = 4_000_000
"""Up to this many (hole, part) combinations, the distinct pairs of the holes' rims are
marked in a table, which is several times faster than sorting them."""
