"""One object's candidates between the steps: the window of the image that steps 2 to 4 see
(:func:`object_window`), the rectangles' sizes (step 3, :func:`rectangle_sizes`), and from
their verdicts and fitted jaws their scores, their order and the object's
:class:`~skelgrasp.types.ObjectRegion` (:func:`ranked_region`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from skelgrasp.clock import Clock
from skelgrasp.cloud import depth_at, median_depth_within, metres_to_pixels
from skelgrasp.config import DetectorConfig
from skelgrasp.fit.fingers import FingerFit
from skelgrasp.fit.score import centre_score, grasp_scores
from skelgrasp.steps.rectangles import rectangle_size_px
from skelgrasp.steps.selection import Judgement, object_zone, rank_by_distance
from skelgrasp.steps.skeleton import centroid, skeleton
from skelgrasp.types import (
    VERDICTS,
    VIRTUAL_HEIGHT_M,
    CameraIntrinsics,
    Candidates,
    GripperSpec,
    ObjectRegion,
)


@dataclass(frozen=True, eq=False)
class ObjectWindow:
    """One object's region as steps 2 to 4 see it: a window of the image around it (same
    results, a fraction of the pixels), in the window's pixels unless said."""

    full_mask: np.ndarray
    """``H x W`` bool, the object's region in the whole image."""
    window: tuple[slice, slice]
    """The window's rows and columns in the image."""
    mask: np.ndarray
    """``h x w`` bool, the region in the window."""
    depth: np.ndarray
    """``h x w`` metres, the image's depth in the window."""
    offset_px: np.ndarray
    """``(2,)`` the window's corner in the image, pixels ``(x, y)``."""
    centroid_px: tuple[float, float]
    skeleton: np.ndarray
    """``h x w`` bool, the region's skeleton (step 2)."""
    zone: np.ndarray
    """``h x w`` bool, the object's zone (step 4: the region and its margin)."""
    depth_m: float
    """The object's median depth, metres."""
    px_per_m: float
    """Image pixels per metre at the object's depth."""
    focal_px: float
    """The image's mean focal length, pixels."""


def object_window(full_mask: np.ndarray, depth: np.ndarray, camera: CameraIntrinsics, *,
                  box: tuple[int, int, int, int], loop_depth_m: float, cfg: DetectorConfig,
                  gripper: GripperSpec, clock: Clock) -> ObjectWindow | None:
    """The window of one object's region and step 2 on it, or None for an empty region.

    Parameters
    ----------
    full_mask
        ``H x W`` bool, the object's region.
    depth, camera
        The ``H x W`` image (metres) and its intrinsics.
    box
        The region's bounding box, OpenCV's ``(x, y, w, h)``.
    loop_depth_m
        The contour's depth (metres): the object's where the region has no valid depth.
    cfg, gripper
        The detector's config and gripper (the window's reach, the zone's margin).
    clock
        The detector's timings.
    """
    focal_px = 0.5 * (camera.fx + camera.fy)
    window = _window(full_mask, depth, focal_px, box, cfg=cfg, gripper=gripper)
    if window is None:
        return None
    # (Copies: the kernels' loops vectorise on contiguous rows.)
    mask = np.ascontiguousarray(full_mask[window])
    z = np.ascontiguousarray(depth[window])
    offset = np.array([window[1].start, window[0].start], dtype=float)
    with clock.step("skeleton"):
        centre = centroid(mask)
        skel = skeleton(mask)
        object_depth = median_depth_within(z, mask, fallback_m=loop_depth_m)
    margin_px = math.ceil(metres_to_pixels(cfg.mask_margin_m, object_depth, camera))
    return ObjectWindow(full_mask=full_mask, window=window, mask=mask, depth=z,
                        offset_px=offset, centroid_px=centre, skeleton=skel,
                        zone=object_zone(mask, margin_px=margin_px), depth_m=object_depth,
                        px_per_m=metres_to_pixels(1.0, object_depth, camera),
                        focal_px=focal_px)


def _window(mask: np.ndarray, depth: np.ndarray, focal_px: float,
            box: tuple[int, int, int, int], *, cfg: DetectorConfig, gripper: GripperSpec
            ) -> tuple[slice, slice] | None:
    """The mask's bounding ``box`` (OpenCV's ``x, y, w, h``) grown by a rectangle's
    length, or None for an empty mask.

    A rectangle centred on the object reaches less than its length beyond the box, so
    inside the image the window holds every sample of step 4; where the window meets
    the image border, so do the rectangles, and ``out_of_image`` stays exact.
    """
    x, y, w, h = box
    if w == 0:
        return None
    if cfg.rect_size == "fixed":
        reach = cfg.fixed_length_px
    else:
        under = depth[y:y + h, x:x + w][mask[y:y + h, x:x + w]]
        under = under[np.isfinite(under) & (under > 0)]
        nearest = float(under.min()) if under.size else float(np.nanmin(
            np.where(depth > 0, depth, np.nan)))
        reach = rectangle_size_px(nearest, max_opening_m=gripper.max_opening_m,
                                  finger_thickness_m=0.0, focal_px=focal_px)[0]
    pad = math.ceil(float(reach)) + 2
    height, width = mask.shape
    return (slice(max(y - pad, 0), min(y + h + pad, height)),
            slice(max(x - pad, 0), min(x + w + pad, width)))


def rectangle_sizes(centres_px: np.ndarray, window: ObjectWindow, *, cfg: DetectorConfig,
                    gripper: GripperSpec) -> tuple[np.ndarray, np.ndarray]:
    """Step 3: the rectangle's length and breadth (``(n,)`` pixels each) at each of the
    ``(n, 2)`` centres (window pixels), from the depth there (the object's median where
    the centre has none) or fixed (``rect_size``).

    Parameters
    ----------
    centres_px : (n, 2) float array, pixels
        The rectangles' centres ``(x, y)``, window pixels.
    window : ObjectWindow
        The object's window (its depth, median depth and focal length).
    cfg : DetectorConfig
        ``rect_size`` and the fixed sizes (pixels).
    gripper : GripperSpec
        The stroke and finger thickness (metres) that project to the sizes.

    Returns
    -------
    length_px, breadth_px : (n,) float arrays, pixels
    """
    if cfg.rect_size == "fixed":
        n = len(centres_px)
        return np.full(n, cfg.fixed_length_px), np.full(n, cfg.fixed_width_px)
    z = depth_at(window.depth, centres_px)
    z = np.where(np.isfinite(z), z, window.depth_m)
    return rectangle_size_px(z, max_opening_m=gripper.max_opening_m,
                             finger_thickness_m=gripper.finger_thickness_m,
                             focal_px=window.focal_px)


@dataclass(frozen=True)
class Proposed:
    """Step 3's rectangles for one object (window pixels, ``(n,)`` each but the ``(n, 2)``
    centres), with their verdicts."""

    centres: np.ndarray
    angles: np.ndarray
    lengths: np.ndarray
    widths: np.ndarray
    verdict: np.ndarray


@dataclass(frozen=True)
class Tried:
    """What the tries on one object made: the rectangles, step 4's judgement of them and,
    where the jaws were fitted, the fit (:func:`~skelgrasp.fit.jaws.fit_jaws`)."""

    proposed: Proposed
    judgement: Judgement
    fit: FingerFit | None


_Arrays = TypeVar("_Arrays", Proposed, Judgement, FingerFit)


def join(parts: list[_Arrays]) -> _Arrays:
    """One record of arrays from several, field by field, in order."""
    return type(parts[0])(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                             for f in dataclasses.fields(parts[0])})


def ranked_region(window: ObjectWindow, tried: Tried, loop_px: np.ndarray, *,
                  height_share: float, gripper: GripperSpec, cfg: DetectorConfig
                  ) -> tuple[ObjectRegion, np.ndarray]:
    """The object's region, its candidates scored and ranked.

    Parameters
    ----------
    window
        The object's window (:func:`object_window`).
    tried
        What the tries on it made (window pixels).
    loop_px
        ``(m, 2)`` its contour, image pixels ``(x, y)``.
    height_share
        The object's top as a share of the frame's highest object's (the score's height
        term; :func:`~skelgrasp.fit.score.grasp_scores`).
    gripper, cfg
        The detector's gripper and config (the score's stroke and friction).

    Returns
    -------
    region
        The :class:`~skelgrasp.types.ObjectRegion`, in image pixels; its ``best`` the first
        valid candidate, or None.
    zone
        ``H x W`` bool, the object's zone in the image.
    """
    proposed, judgement, fit = tried.proposed, tried.judgement, tried.fit
    offset, px_per_m = window.offset_px, window.px_per_m
    centres = proposed.centres + offset
    centre = (window.centroid_px[0] + offset[0], window.centroid_px[1] + offset[1])
    lengths, widths = proposed.lengths, judgement.object_width_px
    if fit is not None:
        fitted = np.isfinite(fit.opening_m)
        centres = np.where(fitted[:, None], fit.centre_px + offset, centres)
        lengths = np.where(fitted, fit.opening_m * px_per_m, lengths)
        widths = np.where(fitted, fit.object_width_m * px_per_m, widths)
    distance_m = np.hypot(centres[:, 0] - centre[0], centres[:, 1] - centre[1]) / px_per_m
    if fit is None:
        scores = centre_score(distance_m, max_opening_m=gripper.max_opening_m)
    else:
        scores = grasp_scores(fit, distance_m, height_share=height_share,
                              max_opening_m=gripper.max_opening_m,
                              friction_coefficient=cfg.friction_coefficient)
    # Candidates the jaws were not fitted to have no score of their own.
    scores = np.where(np.isfinite(scores), scores, 0.0)
    order = rank(centres, proposed.angles, centre, proposed.verdict, scores)
    rects = np.stack([centres[:, 0], centres[:, 1], proposed.angles, lengths,
                      proposed.widths], axis=1)
    candidates = candidate_list(
        order, rects, proposed.verdict, judgement.reference_depth_m, widths, scores,
        jaws=None if fit is None else (
            fit.opening_m, VIRTUAL_HEIGHT_M - judgement.reference_depth_m - fit.tips_m))
    valid = np.flatnonzero(candidates.verdicts == VERDICTS.index("valid"))
    full_skeleton = np.zeros_like(window.full_mask)
    full_skeleton[window.window] = window.skeleton
    full_zone = np.zeros_like(window.full_mask)
    full_zone[window.window] = window.zone
    region = ObjectRegion(loop_px=loop_px, mask=window.full_mask, centroid_px=centre,
                          skeleton=full_skeleton, candidates=candidates,
                          best=int(valid[0]) if valid.size else None)
    return region, full_zone


def rank(centres_px: np.ndarray, angles_rad: np.ndarray, centroid_px: tuple[float, float],
         verdict: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """The selection's order of one object's ``n`` candidates: the valid ones by score,
    highest first, then the others; ties (and the others) in the paper's order
    (:func:`~skelgrasp.steps.selection.rank_by_distance`). ``centres_px`` is ``(n, 2)``
    pixels, the rest ``(n,)``; returns ``(n,)`` indices.

    Parameters
    ----------
    centres_px : (n, 2) float array, pixels
        The candidates' centres ``(x, y)``.
    angles_rad : (n,) float array, radians
        Their closing axes' angles.
    centroid_px : (x, y) floats, pixels
        The object's centroid.
    verdict : (n,) int array
        Indices into :data:`VERDICTS`.
    scores : (n,) float array
        The grasp scores (:func:`~skelgrasp.fit.score.grasp_scores`), read for the valid ones.

    Returns
    -------
    (n,) int array
        Indices into the candidates, in the selection's order.
    """
    paper = rank_by_distance(centres_px, angles_rad, centroid_px)
    position = np.empty(len(paper), dtype=np.int64)
    position[paper] = np.arange(len(paper))
    valid = verdict == VERDICTS.index("valid")
    return np.lexsort((position, np.where(valid, -scores, np.inf)))


def candidate_list(order: np.ndarray, rects: np.ndarray, verdict: np.ndarray,
                   reference_depth_m: np.ndarray, object_widths_px: np.ndarray,
                   scores: np.ndarray, *,
                   jaws: tuple[np.ndarray, np.ndarray] | None) -> Candidates:
    """The :class:`~skelgrasp.types.Candidates` of one object, in ``order``.

    Parameters
    ----------
    order
        ``(n,)`` indices, the candidates' ranked order.
    rects
        ``(n, 5)`` ``(x_px, y_px, angle_rad, length_px, breadth_px)`` rectangles.
    verdict, reference_depth_m, object_widths_px, scores
        ``(n,)`` each: verdicts, the surface's depth (metres), the object's width (pixels)
        and the score.
    jaws
        ``(opening_m, finger_depth_m)``, ``(n,)`` metres each (NaN for a candidate the
        jaws were not fitted to), or None where the jaws were not fitted at all.
    """
    def floats(values: np.ndarray | None) -> np.ndarray:
        if values is None:
            return np.full(len(order), np.nan)
        return np.asarray(values, dtype=float)[order]

    opening_m, finger_depth_m = (None, None) if jaws is None else jaws
    return Candidates(rects=np.asarray(rects, dtype=float)[order],
                      verdicts=np.asarray(verdict, dtype=np.int64)[order],
                      reference_depth_m=floats(reference_depth_m),
                      object_width_px=floats(object_widths_px), score=floats(scores),
                      opening_m=floats(opening_m), finger_depth_m=floats(finger_depth_m))


def failures(objects: list[ObjectRegion] | tuple[ObjectRegion, ...]) -> str:
    """What failed on each object, counted: each object's most frequent verdict among its
    candidates (``"finger_collision on 3, object_too_wide on 1"``; ``"no candidates"``
    for an object that had none), the commonest first (ties in :data:`VERDICTS`' order).

    Returns
    -------
    str
        ``"VERDICT on N"`` items joined by commas; empty for no objects.
    """
    counts = np.zeros(len(VERDICTS) + 1, dtype=np.int64)  # the last: no candidates
    for region in objects:
        verdicts = region.candidates.verdicts
        counts[np.bincount(verdicts, minlength=len(VERDICTS)).argmax()
               if len(verdicts) else len(VERDICTS)] += 1
    names = [*VERDICTS, "no candidates"]
    order = np.argsort(-counts, kind="stable")
    return ", ".join(f"{names[k]} on {counts[k]}" for k in order if counts[k])
