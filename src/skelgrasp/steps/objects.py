"""Which of the view's object cells are objects: a region large or long enough to hold
(:func:`holdable`), not cut off by the image's border (:func:`cut_off`), and the parts of
object cells that the found regions leave (:func:`uncovered_parts`)."""

from __future__ import annotations

import math
from collections.abc import Iterator

import cv2
import numpy as np

from skelgrasp.config import DetectorConfig
from skelgrasp.masks import bounding_rect, box_of, part_areas, part_extents, part_summary
from skelgrasp.morphology import close_ellipse, ellipse
from skelgrasp.types import TopDownView

BRIDGE_M = 0.006
"""Gaps up to about this between small pieces of object cells in the view do not split an
outlined part."""


def cut_off(view: TopDownView, mask: np.ndarray) -> bool:
    """Whether the view's cells ``mask`` reach where a tote's pile runs on past the image's
    border (:attr:`TopDownView.cut_off`): an object there cannot be judged whole.

    Returns
    -------
    bool
        True where any of ``mask`` (the view's ``(H, W)`` cells) lies in the cut-off band.
    """
    return view.cut_off is not None and bool((mask & view.cut_off).any())


def holdable(area_m2: float | np.ndarray, length_m: float | np.ndarray,
             cfg: DetectorConfig) -> bool | np.ndarray:
    """Whether a region of the view is an object rather than a fragment: at least
    ``min_object_area_m2`` on the support, or its box's diagonal at least
    ``min_object_length_m`` (a thin wall is long, a fragment short as well as small).
    ``area_m2`` (square metres) and ``length_m`` (metres) are scalars or arrays of one
    shape, the result alike.

    Parameters
    ----------
    area_m2 : float or array, square metres
        The region's area on the support.
    length_m : float or array, metres
        Its bounding box's diagonal.
    cfg : DetectorConfig
        ``min_object_area_m2`` and ``min_object_length_m``.

    Returns
    -------
    bool or bool array
        Of ``area_m2``'s shape.
    """
    return (area_m2 >= cfg.min_object_area_m2) | (length_m >= cfg.min_object_length_m)


def holdable_cells(mask: np.ndarray, resolution_m: float, cfg: DetectorConfig, *,
                   box: tuple[int, int, int, int] | None = None) -> bool:
    """Whether the view's cells ``mask`` (cells of ``resolution_m``) are an object rather
    than a fragment (:func:`holdable`); ``box``: the mask's bounding box, where known.

    Parameters
    ----------
    mask : (H, W) bool array
        The cells, of the view's grid.
    resolution_m : float, metres
        The view's cell size.
    cfg : DetectorConfig
        ``min_object_area_m2`` and ``min_object_length_m``.
    box : (x, y, w, h) ints, cells, optional
        ``mask``'s bounding box (OpenCV's), where the caller has it.

    Returns
    -------
    bool
        Whether the cells are holdable (:func:`holdable`).
    """
    _, _, w, h = bounding_rect(mask) if box is None else box
    return bool(holdable(float(np.count_nonzero(mask)) * resolution_m ** 2,
                         math.hypot(w, h) * resolution_m, cfg))


def uncovered_parts(view: TopDownView, covered: np.ndarray, cfg: DetectorConfig
                    ) -> Iterator[np.ndarray]:
    """The view's connected parts of object cells (8-connected) that are objects
    (:func:`holdable`) and that ``covered`` leaves mostly (over half) uncovered, highest
    first (ties: the first in row order); made one by one, as they are asked for.

    Parameters
    ----------
    view
        The view, its ``H x W`` object cells and heights.
    covered
        ``H x W`` bool, the cells of the regions found so far.
    cfg
        The detector's config (``min_object_area_m2``, ``min_object_length_m``).

    Yields
    ------
    ``H x W`` bool masks, one per part; a part mostly covered gives the pieces the found
    regions leave of it, away from their rims.
    """
    cell_m2 = view.resolution_m ** 2
    min_cells = math.ceil(cfg.min_object_area_m2 / cell_m2)
    min_length_cells = cfg.min_object_length_m / view.resolution_m
    radius = max(1, int(round(0.5 * BRIDGE_M / view.resolution_m)))
    # Everything below happens within the objects' box (with room for the closing), which
    # numbers the parts as the whole view would; ``covered`` lies within it too.
    box = box_of(view.objects, 2 * radius + 1, even=True)
    if box is None:
        return
    objects, covered = view.objects[box], covered[box]
    # A thin wall seen through dropouts (a tube's, a bracket's) is a dotted line of object
    # cells: gaps up to BRIDGE_M between pieces smaller than min_cells do not split it.
    # (Parts that large stay apart: objects packed in a bin are that close.)
    count, labels = cv2.connectedComponents(objects.view(np.uint8), connectivity=8)
    # (np.take: a lookup per cell at about half the cost of indexing with an array.)
    pieces = objects & np.take(part_areas(labels, count) < min_cells, labels)
    bridged = close_ellipse(pieces, 2 * radius + 1)
    bridged |= (objects & ~pieces).view(np.uint8)
    count, labels = cv2.connectedComponents(bridged, connectivity=8)
    if count <= 1:
        return
    # Per part: its cells, its covered cells and its top (object cells are seen: finite).
    areas, seen_covered, top = part_summary(labels, count, covered, objects,
                                            view.height_m[box])
    # A part too small in area may still be long: its box's diagonal, from the cells of
    # those parts only (a part as long as that has at least as many cells).
    small = (areas < min_cells) & (areas >= min_length_cells)
    small[0] = False
    long_enough = np.zeros(count, dtype=bool)
    if small.any():
        extent = part_extents(labels, count, small)
        long_enough = small & holdable(areas * cell_m2, np.hypot(*extent) * view.resolution_m,
                                       cfg)
    holdable_part = [areas[k] >= min_cells or long_enough[k] for k in range(count)]
    kept = [k for k in range(1, count)
            if holdable_part[k] and seen_covered[k] <= 0.5 * areas[k]]
    # A part mostly covered holds a found object and what touches it (a box against a
    # ball): what the found regions leave of it, away from their rims, are objects too.
    rest = [k for k in range(1, count) if holdable_part[k] and seen_covered[k] > 0.5 * areas[k]
            and areas[k] - seen_covered[k] >= min_cells]
    pieces_of = _remainders(labels, rest, covered, min_cells, radius=2 * radius + 1)
    order = sorted([(-top[k], k, None) for k in kept]
                   + [(-float(np.max(view.height_m[box][piece])), k, i)
                      for k, pieces in pieces_of.items() for i, piece in enumerate(pieces)],
                   key=lambda item: (item[0], item[1], -1 if item[2] is None else item[2]))
    for _, k, i in order:
        part = np.zeros(view.objects.shape, dtype=bool)
        part[box] = labels == k if i is None else pieces_of[k][i]
        yield part


def _remainders(labels: np.ndarray, parts: list[int], covered: np.ndarray, min_cells: int, *,
                radius: int) -> dict[int, list[np.ndarray]]:
    """Per labelled part of ``parts``, the pieces of it that ``covered`` (grown by
    ``radius`` cells, and the pieces opened by as much, so that no sliver along a found
    region's rim is left) leaves of at least ``min_cells`` cells, largest first."""
    if not parts:
        return {}
    kernel = ellipse(2 * radius + 1)
    away = ~cv2.dilate(covered.view(np.uint8), kernel).view(bool)
    out: dict[int, list[np.ndarray]] = {}
    for k in parts:
        left = cv2.morphologyEx(((labels == k) & away).view(np.uint8), cv2.MORPH_OPEN, kernel)
        count, pieces = cv2.connectedComponents(left, connectivity=8)
        sizes = np.bincount(pieces.ravel(), minlength=count)
        out[k] = [pieces == j for j in sorted(range(1, count), key=lambda j: -sizes[j])
                  if sizes[j] >= min_cells]
    return out
