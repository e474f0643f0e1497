"""Step 1c: the object's region in the image plane, from its closed contour."""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

from skelgrasp.cloud import valid_depth


def object_region(loop_px: np.ndarray, depth: np.ndarray, loop_depth_m: float,
                  fill: Literal["flood", "polygon"] = "flood", hole_depth_m: float = 0.03,
                  smooth_px: int = 2) -> np.ndarray:
    """The ``H x W`` bool mask of the object enclosed by the loop (paper Section III-A-3).

    ``loop_px`` is the ``(n, 2)`` int ``(x, y)`` pixels of the contour in walk order.
    ``flood`` (the paper, Parameters ii): draw the loop as a closed polyline and flood-fill
    from the seed = the loop's mean pixel; if the fill covers more than half the image the
    seed was outside the object, so the mask is inverted. A seed that lands on the line
    itself falls back to ``polygon``, a direct even-odd fill of the loop.

    Holes: pixels inside the loop whose depth is more than ``hole_depth_m`` beyond
    ``loop_depth_m`` (the deepest contour point, metres) see through the object (a ring,
    a mug's opening) and are removed with the missing depth around them (:func:`holes`),
    so a seed in a hole still yields the object.

    Last, an opening with a disc of radius ``smooth_px`` removes the one-pixel spurs that
    sensor noise leaves along the rim (each would grow a skeleton branch), and only the
    largest connected part is kept.
    """
    height, width = depth.shape
    line = np.zeros((height, width), dtype=np.uint8)
    polygon = loop_px.reshape(-1, 1, 2).astype(np.int32)
    cv2.polylines(line, [polygon], isClosed=True, color=1, thickness=1)
    seed = np.round(loop_px.mean(axis=0)).astype(int)
    seed_x = int(np.clip(seed[0], 0, width - 1))
    seed_y = int(np.clip(seed[1], 0, height - 1))
    if fill == "flood" and not line[seed_y, seed_x]:
        flood = np.zeros((height + 2, width + 2), dtype=np.uint8)
        cv2.floodFill(line.copy(), flood, (seed_x, seed_y), 2, flags=4 | (1 << 8)
                      | cv2.FLOODFILL_MASK_ONLY)
        filled = flood[1:-1, 1:-1].astype(bool)
        mask = ~filled if filled.sum() > height * width / 2 else filled | line.astype(bool)
    else:
        area = np.zeros((height, width), dtype=np.uint8)
        cv2.fillPoly(area, [polygon], color=1)
        mask = area.astype(bool) | line.astype(bool)
    return largest_part(smooth(mask & ~holes(mask, depth, loop_depth_m + hole_depth_m),
                               smooth_px))


def smooth(mask: np.ndarray, radius_px: int) -> np.ndarray:
    """Morphological opening of the mask with a disc of ``radius_px`` (0: unchanged)."""
    if radius_px <= 0:
        return mask
    size = 2 * radius_px + 1
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    return cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, kernel).astype(bool)


def largest_part(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected component of the mask (ties: the lowest label)."""
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8),
                                                               connectivity=8)
    if count <= 2:
        return mask
    keep = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels == keep


def holes(mask: np.ndarray, depth: np.ndarray, floor_m: float) -> np.ndarray:
    """Pixels of ``mask`` that see through the object: deeper than ``floor_m`` (metres),
    together with the missing depth that touches them (sensors drop the pixels along a
    hole's rim, which would otherwise line the hole with "object")."""
    ok = valid_depth(depth)
    with np.errstate(invalid="ignore"):
        deep = mask & ok & (depth > floor_m)
    if not deep.any():
        return deep
    open_area = (mask & (deep | ~ok)).astype(np.uint8)
    count, labels = cv2.connectedComponents(open_area, connectivity=4)
    through = np.zeros(count, dtype=bool)
    through[np.unique(labels[deep])] = True
    through[0] = False
    return through[labels]
