"""Step 4: the final grasp selection (paper Section III-D)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from skelgrasp.config import DetectorConfig
from skelgrasp.masks import dilated
from skelgrasp.morphology import ellipse
from skelgrasp.steps import _selection
from skelgrasp.steps.sampling import evenly
from skelgrasp.types import VERDICTS


@dataclass(frozen=True)
class Judgement:
    """Verdicts of the final selection for ``n`` rectangles (arrays of length ``n``)."""

    verdict: np.ndarray
    """Index into :data:`VERDICTS`."""
    reference_depth_m: np.ndarray
    """Depth of the object's top under each rectangle (NaN where the centre is off)."""
    object_width_px: np.ndarray
    """Width of the object (its mask) within the object part, along the closing axis."""
    part_from_px: np.ndarray
    """Where the object (its mask) begins in the object part, along the closing axis from the
    centre (negative: before it); NaN where the centre is off the object."""
    part_to_px: np.ndarray
    """Where it ends, likewise; the object's middle along the axis is halfway between."""


def object_zone(mask: np.ndarray, *, margin_px: int) -> np.ndarray:
    """The mask grown by ``margin_px``: what counts as object, not finger region, in step 4.

    The contour follows the inner rows of the boundary band, so the filled mask runs a few
    pixels inside the object's true rim; without this margin those rim pixels would be
    judged as finger region at object height and fail every depth test.
    """
    if margin_px <= 0:
        return mask.copy()
    size = 2 * margin_px + 1
    # (On the mask's box: an elliptical dilation costs with the cells it covers.)
    return dilated(mask, ellipse(size))


@dataclass(frozen=True)
class JudgementParams:
    """How step 4 judges: the :class:`~skelgrasp.config.DetectorConfig` fields of these
    names (:meth:`from_config`)."""

    depth_threshold_m: float
    """The paper's th: how much deeper than the object's top the finger parts must be."""
    min_finger_valid: float
    """The least share of a finger part's samples with depth."""
    sample_step_px: float
    """Sample spacing along and across the rectangles."""

    @classmethod
    def from_config(cls, config: DetectorConfig, **fields: float) -> JudgementParams:
        """The config's fields of these names, ``fields`` in place of some (the finger
        depth a search works out for an object).

        Returns
        -------
        JudgementParams
            Step 4's thresholds, metres and pixels as the config's names say.
        """
        values = {f.name: getattr(config, f.name) for f in dataclasses.fields(cls)}
        return cls(**{**values, **fields})


def sample_code(mask: np.ndarray, zone: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """The flags :func:`judge_rectangles` reads at each sample, packed into one ``uint8``
    image so that a sample is one lookup: 1 on the ``H x W`` bool ``mask``, 2 in the
    ``zone``, 4 where ``depth`` (metres) holds a measurement (finite and positive).

    Parameters
    ----------
    mask : (H, W) bool array
        The object's region (window pixels).
    zone : (H, W) bool array
        The object's zone (the region and its margin).
    depth : (H, W) float array, metres
        The window's depth (0 or NaN where unknown).

    Returns
    -------
    (H, W) uint8 array
        The flags, or-ed.
    """
    return _selection.sample_code(mask.view(np.uint8), zone.view(np.uint8), _floats(depth))


def judge_rectangles(centres_px: np.ndarray, angles_rad: np.ndarray, lengths_px: np.ndarray,
                     widths_px: np.ndarray, code: np.ndarray, depth: np.ndarray, *,
                     params: JudgementParams) -> Judgement:
    """Split each rectangle into object part and finger parts and test it (paper, Sec. III-D).

    Each rectangle is sampled every ``sample_step_px`` along its length (the closing axis)
    and across its breadth. The *object part* is the contiguous run of positions
    containing the centre where any sample falls in the zone (the mask with its margin);
    the two *finger parts* are everything beyond it on either side, other objects included.
    A rectangle is valid when (paper's two conditions)

    1. its centre pixel is on the mask and the object part lies between two non-empty finger
       parts (else ``centre_off_object`` / ``object_too_wide``), and
    2. every finger-part sample with depth is deeper than the reference by more than
       ``depth_threshold_m`` (th), z(p) - z_ref > th (else ``finger_collision``).

    The reference z_ref is the median depth of the mask's samples on the object part's
    centre line: the
    object's top where the fingers act. The paper's "z at the centroid" sinks on round
    objects and is undefined when the centroid falls off a non-convex object.
    Missing depth in a finger part is ignored if at least ``min_finger_valid`` of that
    part's samples have depth (else ``finger_depth_missing``): sensors drop exactly the
    pixels beside depth edges, where the fingers go. A rectangle reaching outside the
    image is ``out_of_image``.

    Parameters
    ----------
    centres_px, angles_rad, lengths_px, widths_px
        ``(n, 2)`` the rectangles' centres (x, y), ``(n,)`` their closing axes' angles
        from +x toward +y, their lengths along the axis and breadths across it.
    code
        ``H x W`` uint8: :func:`sample_code` of the object's mask, its zone and ``depth``
        (made once where several batches are judged on one object).
    depth
        ``H x W`` float depth, metres.
    params
        th, the share of depth a finger part needs and the sample step.
    """
    step_px = params.sample_step_px
    n_len = max(3, int(np.ceil(np.max(lengths_px, initial=1.0) / step_px)) + 1) | 1
    n_wid = max(3, int(np.ceil(np.max(widths_px, initial=1.0) / step_px)) + 1) | 1
    depth = _floats(depth)
    rects = np.empty((6, len(angles_rad)), dtype=np.float32)
    rects[0:2] = centres_px.T
    rects[2], rects[3] = np.cos(angles_rad), np.sin(angles_rad)
    rects[4], rects[5] = lengths_px, widths_px
    # The threshold in the depth's own precision, as NumPy compares a float32 array with it.
    ints, flags, outside, reference = _selection.summary(
        rects, evenly(-0.5, 0.5, n_len, np.float32), evenly(-0.5, 0.5, n_wid, np.float32),
        code, depth, depth.dtype.type(params.depth_threshold_m),
        float(params.min_finger_valid))
    # Each sample stands for half a step either side of it.
    step = np.ascontiguousarray(lengths_px / max(n_len - 1, 1), dtype=np.float64)
    verdict, width, part_from, part_to = _selection.verdicts(
        ints, flags.view(np.uint8), outside.view(np.uint8), reference, step, n_len, _FAILURES)
    return Judgement(verdict=verdict, reference_depth_m=reference, object_width_px=width,
                     part_from_px=part_from, part_to_px=part_to)


_FAILURES = np.array([VERDICTS.index(name) for name in (
    "finger_depth_missing", "finger_collision", "object_too_wide", "centre_off_object",
    "out_of_image")], dtype=np.int64)
"""The verdicts of :func:`judge_rectangles`' failures, in the order they are tested: later
ones override earlier ones, so that the most basic failure is the one reported."""
_FAILURES.flags.writeable = False


def _floats(depth: np.ndarray) -> np.ndarray:
    """``depth`` as the kernels take it: float32 stays, anything else is float64."""
    return depth if depth.dtype in (np.float32, np.float64) else depth.astype(np.float64)


def rank_by_distance(centres_px: np.ndarray, angles_rad: np.ndarray,
                     centroid_px: tuple[float, float]) -> np.ndarray:
    """Order of the rectangles by distance of their centre to the centroid (paper, Sec. III-D).

    Ties break by row, then column, then angle, so the same input always gives the same
    order (the paper's stability claim).

    Parameters
    ----------
    centres_px : (n, 2) float array, pixels
        The rectangles' centres ``(x, y)``.
    angles_rad : (n,) float array, radians
        Their closing axes' angles.
    centroid_px : (x, y) floats, pixels
        The object's centroid.

    Returns
    -------
    (n,) int array
        Indices into the rectangles, nearest first.
    """
    d = np.hypot(centres_px[:, 0] - centroid_px[0], centres_px[:, 1] - centroid_px[1])
    return np.lexsort((angles_rad, centres_px[:, 0], centres_px[:, 1], d))
