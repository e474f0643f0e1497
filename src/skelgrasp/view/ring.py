"""The tote's ring: raised cells in the view around a floor larger than a gripper's opening.

Where the walls of a tote standing on the table enclose its floor, the pick area is the
floor inside them (:func:`container_inside`). A ring that holds less (a roll of tape, a mug
seen from above) is an object with a hole.
"""

from __future__ import annotations

import cv2
import numpy as np

from skelgrasp.masks import box_of, filled_from, padded, part_areas
from skelgrasp.morphology import close_ellipse
from skelgrasp.view import _ring

CLOSE_RADIUS = 3
"""Radius (cells) of the closing that seals pinholes in a tote's walls before its ring is
looked for."""


def container_inside(objects: np.ndarray, min_cells: int) -> np.ndarray | None:
    """The area within a ring of object cells around at least ``min_cells`` of other cells
    (a tote's walls around its floor), walls included, or None when no object encloses that
    much.

    A ring that holds less (a roll of tape, a mug seen from above) is an object with a hole.

    Parameters
    ----------
    objects
        ``H x W`` bool view cells, raised.
    min_cells
        The least area a ring must enclose (view cells).

    Returns
    -------
    ``H x W`` bool, the ring and all it encloses, or None.
    """
    # A ring lies within the objects' box and encloses less than the box holds. The rest
    # of the view is empty: the box with a border that the closing (a dilation, then an
    # erosion, each of CLOSE_RADIUS) cannot reach across gives the same rings.
    box = box_of(objects, 2 * CLOSE_RADIUS + 1)
    if box is None or (box[0].stop - box[0].start) * (box[1].stop - box[1].start) <= min_cells:
        return None
    rows, cols = box
    # A thin wall seen through noise has pinholes: close them before looking for a ring.
    closed = close_ellipse(objects[rows, cols], 2 * CLOSE_RADIUS + 1)
    # Outside every ring: the empty cells (4-connected, as around 8-connected parts) that
    # reach the view's edge. The rest falls into pieces, each an outermost part with all it
    # encloses (floor and the objects on it); the outermost part is the one beside outside.
    empty = padded(closed == 0, 1, True)
    outside = filled_from(empty, (0, 0))
    enclosed_empty = empty & ~outside
    if not enclosed_empty.any():
        return None  # no empty cell is enclosed (most frames: no ring at all)
    # What a ring encloses lies within the boxes of the empty cells it encloses (an object
    # inside it is ringed by empty cells too, or it would be part of the ring): where those
    # boxes hold fewer cells together, no ring encloses enough (the gaps in a pile).
    count, labels = cv2.connectedComponents(enclosed_empty.view(np.uint8), connectivity=8)
    if _ring.box_cells(labels, count) < min_cells:
        return None
    count, pieces = cv2.connectedComponents((~outside[1:-1, 1:-1]).view(np.uint8),
                                            connectivity=8)
    if count <= 1:
        return None
    n_parts, parts = cv2.connectedComponents(closed, connectivity=8)
    beside = cv2.dilate(outside.view(np.uint8), np.ones((3, 3), np.uint8))[1:-1, 1:-1]
    rim = closed.view(bool) & beside.view(bool)
    piece_of = np.zeros(n_parts, dtype=np.int64)
    piece_of[parts[rim]] = pieces[rim]
    outer = np.zeros(n_parts, dtype=bool)
    outer[parts[rim]] = True
    outer[0] = False
    enclosed = part_areas(pieces, count)[piece_of] - part_areas(parts, n_parts)
    rings = np.zeros(count, dtype=bool)
    rings[piece_of[outer & (enclosed >= min_cells)]] = True
    if not rings.any():
        return None
    out = np.zeros(objects.shape, dtype=bool)
    out[rows, cols] = np.take(rings, pieces)
    return out
