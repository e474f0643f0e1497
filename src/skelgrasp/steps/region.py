"""Step 1c: the object's region in the image plane, from its closed contour."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from skelgrasp.cloud import valid_depth
from skelgrasp.config import DetectorConfig
from skelgrasp.masks import Box, as_cells, box_of, filled_from, largest_part, part_areas
from skelgrasp.morphology import ellipse
from skelgrasp.steps import _region


@dataclass(frozen=True)
class RegionParams:
    """How the region is filled, grown and smoothed: the
    :class:`~skelgrasp.config.DetectorConfig` fields of these names (:meth:`from_config`)."""

    fill: Literal["flood", "polygon"]
    """Flood fill from the loop's mean pixel with the inversion rule (the paper), or a
    direct even-odd fill of the loop."""
    hole_depth_m: float
    """How far beyond the loop's deepest point a pixel sees through the object."""
    smooth_px: int
    """The radius of the opening that removes the rim's spurs."""
    grow_step_m: float
    """The largest depth step of the surface the region grows over (0: no growing)."""
    grow_depth_m: float
    """How far below the loop's deepest point the region grows."""
    region_reach_px: int
    """How far beyond the loop's bounding box the object may reach."""

    @classmethod
    def from_config(cls, config: DetectorConfig, **fields: object) -> RegionParams:
        """The config's fields of these names, ``fields`` in place of some."""
        values = {f.name: getattr(config, f.name) for f in dataclasses.fields(cls)}
        return cls(**{**values, **fields})


def object_region(loop_px: np.ndarray, depth: np.ndarray, *, loop_depth_m: float,
                  params: RegionParams) -> np.ndarray:
    """The ``H x W`` bool mask of the object enclosed by the loop (paper Section III-A-3).

    ``loop_px`` is the ``(n, 2)`` int ``(x, y)`` pixels of the contour in walk order.
    With ``params.fill`` ``flood`` (the paper, Parameters ii): draw the loop as a closed
    polyline and flood-fill from the seed = the loop's mean pixel; if the fill covers more
    than half the image the seed was outside the object, so the mask is inverted. A seed
    that lands on the line itself falls back to ``polygon``, a direct even-odd fill of the
    loop.

    Holes: pixels inside the loop whose depth is more than ``params.hole_depth_m`` beyond
    ``loop_depth_m`` (the deepest contour point, metres) see through the object (a ring,
    a mug's opening) and are removed with the missing depth around them (:func:`holes`),
    so a seed in a hole still yields the object.

    Then, unless ``params.grow_step_m`` is 0, the region grows over the smooth surface it
    lies on (:func:`grow_to_surface`) down to ``params.grow_depth_m`` below the loop's
    deepest point. Last, an opening with a disc of radius ``params.smooth_px`` removes the
    one-pixel spurs that sensor noise leaves along the rim (each would grow a skeleton
    branch), and only the largest connected part is kept. The object is taken to lie
    within ``params.region_reach_px`` of the loop's bounding box (a gripper's length and
    more): the region stays inside that window, where all the work is done, so the cost
    does not grow with the image (the half-image rule counts the image beyond the window).

    Parameters
    ----------
    loop_px : (n, 2) int array, pixels
        The contour's ``(x, y)`` in walk order.
    depth : (H, W) float array, metres
        The image's depth (0 or NaN where unknown).
    loop_depth_m : float, metres
        The contour's deepest point.
    params : RegionParams
        The config's fill, hole depth, smoothing, growth and reach.
    """
    p = params
    reach_px = p.region_reach_px
    height, width = depth.shape
    (x0, y0), (x1, y1) = loop_px.min(axis=0) - reach_px, loop_px.max(axis=0) + reach_px + 1
    window = (slice(max(y0, 0), min(y1, height)), slice(max(x0, 0), min(x1, width)))
    origin = np.array([window[1].start, window[0].start])
    local = (loop_px - origin).reshape(-1, 1, 2).astype(np.int32)
    shape = (window[0].stop - window[0].start, window[1].stop - window[1].start)
    line = np.zeros(shape, dtype=np.uint8)
    cv2.polylines(line, [local], isClosed=True, color=1, thickness=1)
    # The loop's mean pixel rounded half to even, as np.round rounds np.mean's: the sums
    # are whole numbers and the quotient of two is correctly rounded either way.
    sum_x, sum_y = loop_px.sum(axis=0).tolist()
    seed_x = round(sum_x / len(loop_px)) - int(origin[0])
    seed_y = round(sum_y / len(loop_px)) - int(origin[1])
    if p.fill == "flood" and not line[seed_y, seed_x]:
        flood = np.zeros((shape[0] + 2, shape[1] + 2), dtype=np.uint8)
        cv2.floodFill(line.copy(), flood, (seed_x, seed_y), 2, flags=4 | (1 << 8)
                      | cv2.FLOODFILL_MASK_ONLY)
        filled = flood[1:-1, 1:-1].astype(bool)
        # The window holds the whole loop with a margin: a fill that reaches the window's
        # edge is the loop's outside, which also covers the whole image beyond the window.
        outside = filled[0].any() or filled[-1].any() or filled[:, 0].any() or \
            filled[:, -1].any()
        area = int(filled.sum()) + (height * width - line.size if outside else 0)
        part = ~filled if area > height * width / 2 else filled | line.view(bool)
    else:
        inside = np.zeros(shape, dtype=np.uint8)
        cv2.fillPoly(inside, [local], color=1)
        part = inside.view(bool) | line.view(bool)
    # (A copy: the kernels below run several times faster on contiguous rows.)
    z = np.ascontiguousarray(depth[window])
    part &= ~holes(part, z, floor_m=loop_depth_m + p.hole_depth_m)
    if p.grow_step_m > 0 and part.any():
        part = grow_to_surface(part, z, deepest_m=loop_depth_m + p.grow_depth_m,
                               step_m=p.grow_step_m)
    region = np.zeros(depth.shape, dtype=bool)
    region[window] = largest_part(smooth(part, radius_px=p.smooth_px))
    return region


def smooth(mask: np.ndarray, *, radius_px: int, keep_thin: bool = False,
           within: Box | None = None) -> np.ndarray:
    """Morphological opening of the mask with a disc of ``radius_px`` (0: unchanged).

    With ``keep_thin``, where the opening would leave no piece of at least half the mask
    (the mask is thinner than the disc nearly all along: a tube's wall, a ring, a bracket
    seen edge-on, not something wider with spurs on its rim), smaller discs are tried, and
    at the last the mask stays as it is. ``within``: as in :func:`skelgrasp.masks.bounding_rect`.

    Parameters
    ----------
    mask : (H, W) bool array
        The region.
    radius_px : int, pixels
        The disc's radius.
    keep_thin : bool
        Try smaller discs where the opening would break a thin mask.
    within : Box, optional
        A box that holds the mask.

    Returns
    -------
    (H, W) bool array
        The opened mask (``mask`` itself for radius 0 or an empty mask).
    """
    if radius_px <= 0:
        return mask
    # Only the mask's box (and the disc around it) can change: a sliver of a large image.
    box = box_of(mask, radius_px + 1, within=within)
    if box is None:
        return mask
    part = as_cells(mask[box])
    out = np.zeros(mask.shape, dtype=bool)
    out[box] = mask[box]  # the mask as it is, if every disc breaks it
    whole = int(np.count_nonzero(part))
    for radius in range(radius_px, 0, -1) if keep_thin else (radius_px,):
        size = 2 * radius + 1
        opened = cv2.morphologyEx(part, cv2.MORPH_OPEN, ellipse(size))
        if not keep_thin or 2 * _largest_area(opened) >= whole:
            out[box] = opened.view(bool)
            break
    return out


def _largest_area(mask: np.ndarray) -> int:
    """Cells of the largest 8-connected part of a ``uint8`` mask (0 when empty)."""
    count, labels = cv2.connectedComponents(mask, connectivity=8)
    return int(part_areas(labels, count)[1:].max()) if count > 1 else 0


def holes(mask: np.ndarray, depth: np.ndarray, *, floor_m: float) -> np.ndarray:
    """Pixels of ``mask`` that see through the object: deeper than ``floor_m`` (metres),
    together with the missing depth that touches them (sensors drop the pixels along a
    hole's rim, which would otherwise line the hole with "object").

    Parameters
    ----------
    mask : (H, W) bool array
        The region.
    depth : (H, W) float array, metres
        The image's depth (0 or NaN where unknown).
    floor_m : float, metres
        The depth beyond which a pixel sees through the object.

    Returns
    -------
    (H, W) bool array
        The holes' pixels, within ``mask``.
    """
    out = np.zeros(mask.shape, dtype=bool)
    # All of it lies in the mask's box: the parts there are the parts.
    box = box_of(mask, 0)
    if box is None:
        return out
    inside, z = mask[box], depth[box]
    # (The floor in the depth's precision, as NumPy compares the depth with it.)
    if not _region.any_deep(as_cells(inside), z, z.dtype.type(floor_m)):
        return out  # (most regions: a scan that stops at the first deep pixel)
    ok = valid_depth(z)
    with np.errstate(invalid="ignore"):
        deep = inside & ok & (z > floor_m)
    if not deep.any():
        return out
    open_area = (inside & (deep | ~ok)).view(np.uint8)
    count, labels = cv2.connectedComponents(open_area, connectivity=4)
    through = np.zeros(count, dtype=bool)
    through[np.unique(labels[deep])] = True
    through[0] = False
    out[box] = np.take(through, labels)
    return out


def grow_to_surface(mask: np.ndarray, depth: np.ndarray, *, deepest_m: float,
                    step_m: float = 0.006) -> np.ndarray:
    """The smooth surface the contour's region lies on: ``mask`` grown to its object's rim.

    The walk sometimes closes around part of an object (it can cut across a thin arm, and
    it follows the boundary band's inner rows). The pixels of a smooth surface form one
    connected set between depth steps: those with depth, no deeper than ``deepest_m``
    (metres, the loop's deepest point plus a tolerance) and less than ``step_m`` from
    each 4-neighbour on the 5 x 5 median of the depth (sensor noise alone must not break
    the surface). Of these sets, the one that overlaps the mask most is the object.

    Parameters
    ----------
    mask : (H, W) bool array
        The contour's region.
    depth : (H, W) float array, metres
        The image's depth (0 or NaN where unknown).
    deepest_m : float, metres
        The deepest a surface pixel may be.
    step_m : float, metres
        The least depth step between 4-neighbours that parts two surfaces.

    Returns
    -------
    (H, W) bool array
        The surface that overlaps ``mask`` most, or ``mask`` itself where none does.
    """
    # Nothing else can be surface. (The bound in the depth's precision, as NumPy compares.)
    ok, near = _region.near_surface(np.ascontiguousarray(depth), depth.dtype.type(deepest_m))
    # The surface lies in the box of those pixels; their steps need the median one pixel
    # beyond it, and the median there the depth two beyond that (the 5 x 5 window; at the
    # image's edge, replicated as on the whole image). On an even box the parts are
    # numbered in the order they are on the whole image (ties of the overlap alike).
    box = box_of(near, 3, even=True)
    if box is None:
        return mask
    ok, near, inside = ok[box], near[box], mask[box]
    z = np.where(ok, depth[box], 0.0).astype(np.float32, copy=False)
    # (The step in the depth's precision, as NumPy compares a float32 array with it.)
    surface = _region.surface(cv2.medianBlur(z, 5), np.ascontiguousarray(near).view(np.uint8),
                              np.float32(step_m))
    seeds = inside & surface
    first = int(np.argmax(seeds))
    if not seeds.flat[first]:
        return mask
    # Mostly one set meets the mask: the one of its first cell, flood-filled, is then the
    # answer, at a fraction of the cost of labelling every set in the box.
    part = filled_from(surface, divmod(first, surface.shape[1]))
    if (seeds & ~part).any():
        count, labels = cv2.connectedComponents(surface.view(np.uint8), connectivity=4)
        overlap = np.bincount(labels[seeds], minlength=count)
        overlap[0] = 0
        part = labels == int(np.argmax(overlap))
    out = mask.copy()
    out[box] |= part
    return out


def split_at_steps(mask: np.ndarray, heights_m: np.ndarray, *, step_m: float,
                   within: Box | None = None) -> np.ndarray:
    """The part of a region on its highest surface, cut from what lies a step below it.

    A contour can wrap touching objects whose tops differ by less than the walk's link
    radius (a pile): the region then covers them all. Cut as :func:`step_parts` cuts it,
    the part holding its highest cell is the object (0: no cut; a region the steps do not
    cut is returned whole). ``within``: as in :func:`skelgrasp.masks.bounding_rect`.

    Parameters
    ----------
    mask : (H, W) bool array
        The region, view cells.
    heights_m : (H, W) float array, metres
        Heights above the support (NaN where nothing was seen).
    step_m : float, metres
        The least step that cuts.
    within : Box, optional
        A box that holds the region.

    Returns
    -------
    (H, W) bool array
        The highest part, or ``mask`` where nothing cuts it.
    """
    parts = step_parts(mask, heights_m, step_m=step_m, within=within)
    return parts[0] if len(parts) > 1 else mask


def step_parts(mask: np.ndarray, heights_m: np.ndarray, *, step_m: float,
               within: Box | None = None) -> list[np.ndarray]:
    """A region cut at the steps inside it: its parts, each a mask, highest first.

    A cell whose 8-neighbour in the region stands more than ``step_m`` higher lies at the
    foot of a step; those cells cut the region into 4-connected parts (the foot cells
    belong to none). Noise rarely closes a cut line, and a round object's rim, which also
    falls steeply, loses at most its outermost cells. Parts are ordered by their highest
    cell (ties: the first in row order). ``[mask]`` where nothing cuts it (or ``step_m``
    is 0), ``[]`` for an empty one. ``within``: as in :func:`skelgrasp.masks.bounding_rect`.

    Parameters
    ----------
    mask : (H, W) bool array
        The region, view cells.
    heights_m : (H, W) float array, metres
        Heights above the support (NaN where nothing was seen).
    step_m : float, metres
        The least step that cuts (0: none).
    within : Box, optional
        A box that holds the region.

    Returns
    -------
    list of (H, W) bool arrays
        The parts, highest first.
    """
    box = box_of(mask, 1, within=within)
    if box is None:
        return []
    if step_m <= 0:
        return [mask]
    inside = mask[box]
    h = np.where(inside, np.nan_to_num(heights_m[box], nan=-np.inf), -np.inf).astype(np.float32)
    higher = cv2.dilate(h, np.ones((3, 3), np.uint8))
    with np.errstate(invalid="ignore"):  # -inf - -inf outside the region
        foot = inside & (higher - h > step_m)
    count, labels = cv2.connectedComponents((inside & ~foot).view(np.uint8), connectivity=4)
    if count <= 2:
        return [mask]
    kept = (inside & ~foot).ravel()
    # The cells highest first (ties in row order): each part ranks by its first cell there.
    by_height = labels.ravel()[kept][np.lexsort((np.flatnonzero(kept), -h.ravel()[kept]))]
    firsts = np.unique(by_height, return_index=True)[1]
    parts = []
    for label in by_height[np.sort(firsts)]:
        part = np.zeros(mask.shape, dtype=bool)
        part[box] = labels == label
        parts.append(part)
    return parts
