"""Step 4: the final grasp selection (paper Section III-D)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skelgrasp import compiled
from skelgrasp.cloud import valid_depth
from skelgrasp.masks import dilated
from skelgrasp.morphology import ellipse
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


def sample_code(mask: np.ndarray, zone: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """The flags :func:`judge_rectangles` reads at each sample, packed into one ``uint8``
    image so that a sample is one lookup: 1 on the mask, 2 in the zone, 4 with depth."""
    if compiled.enabled():
        return _sample_code_loop(mask, zone, depth)
    return (mask.astype(np.uint8) | (zone.astype(np.uint8) << 1)
            | (valid_depth(depth).astype(np.uint8) << 2))


@compiled.kernel
def _sample_code_loop(mask: np.ndarray, zone: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """:func:`sample_code` in one pass (:mod:`skelgrasp.compiled`)."""
    code = np.empty(mask.shape, dtype=np.uint8)
    for r in range(mask.shape[0]):
        on, near, z, out = mask[r], zone[r], depth[r], code[r]
        for c in range(mask.shape[1]):
            seen = (z[c] > 0) & (z[c] < np.inf)  # neither NaN nor infinite, as valid_depth
            out[c] = np.uint8(on[c]) | (np.uint8(near[c]) << 1) | (np.uint8(seen) << 2)
    return code


def judge_rectangles(centres_px: np.ndarray, angles_rad: np.ndarray, lengths_px: np.ndarray,
                     widths_px: np.ndarray, mask: np.ndarray, zone: np.ndarray,
                     depth: np.ndarray, *, depth_threshold_m: float = 0.03,
                     min_finger_valid: float = 0.5, sample_step_px: float = 2.0,
                     code: np.ndarray | None = None) -> Judgement:
    """Split each rectangle into object part and finger parts and test it (paper, Sec. III-D).

    Each rectangle is sampled every ``sample_step_px`` along its length (the closing axis)
    and across its breadth. The *object part* is the contiguous run of positions
    containing the centre where any sample falls in ``zone`` (the mask with its margin);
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
    image is ``out_of_image``. Inputs in pixels, radians and metres; ``H x W`` arrays.
    ``code``: :func:`sample_code` of ``mask``, ``zone`` and ``depth``, where the caller
    judges several batches on one object.
    """
    n_len = max(3, int(np.ceil(np.max(lengths_px, initial=1.0) / sample_step_px)) + 1) | 1
    n_wid = max(3, int(np.ceil(np.max(widths_px, initial=1.0) / sample_step_px)) + 1) | 1
    t_len = evenly(-0.5, 0.5, n_len, np.float32)
    t_wid = evenly(-0.5, 0.5, n_wid, np.float32)
    if code is None:
        code = sample_code(mask, zone, depth)
    centres = centres_px.astype(np.float32)
    c = np.cos(angles_rad).astype(np.float32)
    s = np.sin(angles_rad).astype(np.float32)
    # The threshold in the depth's own precision, as NumPy compares a float32 array with it.
    th = depth.dtype.type(depth_threshold_m)
    summary = (_summary_loop if compiled.enabled() else _summary)(
        np.ascontiguousarray(centres[:, 0]), np.ascontiguousarray(centres[:, 1]), c, s,
        lengths_px.astype(np.float32), widths_px.astype(np.float32), t_len, t_wid, code,
        depth, th, float(min_finger_valid))
    # Each sample stands for half a step either side of it.
    step = lengths_px / max(n_len - 1, 1)
    verdict, width, part_from, part_to = (_judgement_loop if compiled.enabled() else _judgement)(
        *summary, step, 0.5 * step, n_len, _FAILURES)
    return Judgement(verdict=verdict, reference_depth_m=summary[3], object_width_px=width,
                     part_from_px=part_from, part_to_px=part_to)


_FAILURES = np.array([VERDICTS.index(name) for name in (
    "finger_depth_missing", "finger_collision", "object_too_wide", "centre_off_object",
    "out_of_image")], dtype=np.int64)
"""The verdicts of :func:`judge_rectangles`' failures, in the order they are tested: later
ones override earlier ones, so that the most basic failure is the one reported."""
_FAILURES.flags.writeable = False


def _judgement(left_gap: np.ndarray, right_gap: np.ndarray, centre_in: np.ndarray,
               reference: np.ndarray, blocked: np.ndarray, missing: np.ndarray,
               outside: np.ndarray, first: np.ndarray, last: np.ndarray, count: np.ndarray,
               step: np.ndarray, half_step: np.ndarray, n_len: int, failures: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`judge_rectangles`' verdicts from the :data:`_Summary` of ``n_len`` positions
    ``step`` apart (and half that), and the object's width (its mask's positions in the
    part, without the zone's margin) and extent along the axis (NaN where the centre is
    off it)."""
    too_wide = (left_gap < 0) | (right_gap >= n_len)
    centre_on = centre_in & np.isfinite(reference)
    verdict = np.zeros(len(left_gap), dtype=np.int64)
    for failure, condition in zip(failures, (missing, blocked, too_wide, ~centre_on, outside),
                                  strict=True):
        verdict = np.where(condition, failure, verdict)
    mid = n_len // 2
    return (verdict, np.where(centre_on, count * step, 0.0),
            np.where(centre_on, (first - mid) * step - half_step, np.nan),
            np.where(centre_on, (last - mid) * step + half_step, np.nan))


@compiled.kernel
def _judgement_loop(left_gap: np.ndarray, right_gap: np.ndarray, centre_in: np.ndarray,
                    reference: np.ndarray, blocked: np.ndarray, missing: np.ndarray,
                    outside: np.ndarray, first: np.ndarray, last: np.ndarray,
                    count: np.ndarray, step: np.ndarray, half_step: np.ndarray, n_len: int,
                    failures: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_judgement` one rectangle at a time (:mod:`skelgrasp.compiled`)."""
    n = left_gap.shape[0]
    mid = n_len // 2
    verdict = np.zeros(n, dtype=np.int64)
    width, part_from, part_to = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        centre_on = centre_in[i] and np.isfinite(reference[i])
        for failure, condition in ((failures[0], missing[i]), (failures[1], blocked[i]),
                                   (failures[2], left_gap[i] < 0 or right_gap[i] >= n_len),
                                   (failures[3], not centre_on), (failures[4], outside[i])):
            if condition:
                verdict[i] = failure
        if centre_on:
            width[i] = count[i] * step[i]
            part_from[i] = (first[i] - mid) * step[i] - half_step[i]
            part_to[i] = (last[i] - mid) * step[i] + half_step[i]
        else:
            width[i], part_from[i], part_to[i] = 0.0, np.nan, np.nan
    return verdict, width, part_from, part_to


_Summary = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                 np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""Per rectangle: the last position before the centre off the zone (-1 for none), the
first after it (the count of positions for none), whether the centre sample is on the
mask, the reference depth, whether a finger part is blocked, whether one lacks depth,
whether the rectangle leaves the image, and the first and last position of the object's
mask in the part (-1 for none) and how many positions have it."""


def _summary(x0: np.ndarray, y0: np.ndarray, c: np.ndarray, s: np.ndarray,
             lengths: np.ndarray, widths: np.ndarray, t_len: np.ndarray, t_wid: np.ndarray,
             code: np.ndarray, depth: np.ndarray, th: np.floating, min_valid: float
             ) -> _Summary:
    """What :func:`judge_rectangles` needs of each rectangle's samples (:data:`_Summary`):
    rectangle ``i`` centred on ``(x0, y0)`` (float32), its axis ``(c, s)``, sampled at the
    shares ``t_len`` of its length and ``t_wid`` of its breadth."""
    height, width = depth.shape
    n_len, n_wid = len(t_len), len(t_wid)
    # Samples as (across, rectangle, along): the reductions across the breadth are then
    # element-wise over whole slabs, several times faster than along a short last axis.
    c, s = c[None, :, None], s[None, :, None]
    along = t_len[None, None, :] * lengths[None, :, None]
    across = t_wid[:, None, None] * widths[None, :, None]
    xi = np.rint(x0[None, :, None] + along * c - across * s).astype(np.int32)
    yi = np.rint(y0[None, :, None] + along * s + across * c).astype(np.int32)
    inside = (xi >= 0) & (xi < width) & (yi >= 0) & (yi < height)
    flat = np.clip(yi, 0, height - 1) * width + np.clip(xi, 0, width - 1)
    sample = np.take(code.ravel(), flat) * inside
    z = np.take(depth.ravel(), flat)
    in_mask = (sample & 1).astype(bool)
    has_z = (sample & 4).astype(bool)

    # The object part: the run of positions around the centre that touch the zone.
    on = (sample & 2).any(axis=0)
    mid = n_len // 2
    index = np.arange(n_len)
    left_gap = np.where(~on[:, :mid], index[:mid], -1).max(axis=1)
    right_gap = np.where(~on[:, mid + 1:], index[mid + 1:], n_len).min(axis=1)
    line = n_wid // 2  # n_wid is odd: the centre line across the breadth
    part = (index[None, :] > left_gap[:, None]) & (index[None, :] < right_gap[:, None])

    # The centre line suffices for the reference and costs 1/n_wid of the samples.
    top = np.where(part & in_mask[line] & has_z[line], z[line], np.nan)
    reference = row_nanmedian(top)

    with np.errstate(invalid="ignore"):
        close = has_z & ~(z - reference[None, :, None] > th)
    blocked = (~part & close.any(axis=0)).any(axis=1)
    seen = has_z.sum(axis=0)

    def share_seen(side: np.ndarray) -> np.ndarray:
        return (seen * side).sum(axis=1) >= min_valid * n_wid * np.maximum(side.sum(axis=1), 1)

    left = index[None, :] <= left_gap[:, None]
    right = index[None, :] >= right_gap[:, None]
    missing = ~(share_seen(left) & share_seen(right))
    outside = ~inside.all(axis=(0, 2))
    on_object = part & in_mask.any(axis=0)
    first = np.where(on_object, index, n_len).min(axis=1)
    last = np.where(on_object, index, -1).max(axis=1)
    return (left_gap, right_gap, in_mask[line, :, mid], reference, blocked, missing, outside,
            np.where(first < n_len, first, -1), last, on_object.sum(axis=1))


@compiled.kernel
def _summary_loop(x0: np.ndarray, y0: np.ndarray, c: np.ndarray, s: np.ndarray,
                  lengths: np.ndarray, widths: np.ndarray, t_len: np.ndarray,
                  t_wid: np.ndarray, code: np.ndarray, depth: np.ndarray, th: np.floating,
                  min_valid: float) -> _Summary:
    """:func:`_summary` one rectangle at a time (:mod:`skelgrasp.compiled`)."""
    n, n_len, n_wid = x0.shape[0], t_len.shape[0], t_wid.shape[0]
    height, width = depth.shape
    mid, line = n_len // 2, n_wid // 2
    left_gap, right_gap = np.empty(n, np.int64), np.empty(n, np.int64)
    centre_in, reference = np.empty(n, np.bool_), np.empty(n, depth.dtype)
    blocked, missing = np.empty(n, np.bool_), np.empty(n, np.bool_)
    outside = np.empty(n, np.bool_)
    first, last, count = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.int64)
    flags = np.empty((n_len, n_wid), np.uint8)
    z = np.empty((n_len, n_wid), depth.dtype)
    top = np.empty(n_len, depth.dtype)
    across_s, across_c = np.empty(n_wid, np.float32), np.empty(n_wid, np.float32)
    zone_any, mask_any = np.empty(n_len, np.bool_), np.empty(n_len, np.bool_)
    seen = np.empty(n_len, np.int64)
    for i in range(n):
        for j in range(n_wid):
            across = t_wid[j] * widths[i]
            across_s[j], across_c[j] = across * s[i], across * c[i]
        out = False
        for k in range(n_len):
            along = t_len[k] * lengths[i]
            x_along, y_along = x0[i] + along * c[i], y0[i] + along * s[i]
            # The flags of a position's samples together, and their depth read whether or
            # not they have it (it is read below only where they do): no branch per sample.
            bits, seen_k = 0, 0
            for j in range(n_wid):
                x = int(np.rint(x_along - across_s[j]))
                y = int(np.rint(y_along + across_c[j]))
                if x < 0 or x >= width or y < 0 or y >= height:
                    out = True
                    flags[k, j] = 0
                    continue
                flag = code[y, x]
                flags[k, j] = flag
                z[k, j] = depth[y, x]
                seen_k += (flag >> 2) & 1
                bits |= flag
            zone_any[k], mask_any[k], seen[k] = (bits & 2) != 0, (bits & 1) != 0, seen_k
        outside[i] = out
        left = -1
        for k in range(mid):
            if not zone_any[k]:
                left = k
        right = n_len
        for k in range(n_len - 1, mid, -1):
            if not zone_any[k]:
                right = k
        left_gap[i], right_gap[i] = left, right
        centre_in[i] = (flags[mid, line] & 1) != 0
        m = 0
        for k in range(left + 1, right):
            if (flags[k, line] & 5) == 5:
                top[m] = z[k, line]
                m += 1
        if m == 0:
            reference[i] = np.nan
        else:
            ordered = np.sort(top[:m])
            # (A float32 sum halved in float32, as the NumPy code's.)
            reference[i] = (ordered[(m - 1) // 2] + ordered[m // 2]) * depth.dtype.type(0.5)
        seen_left, seen_right = 0, 0
        for k in range(left + 1):
            seen_left += seen[k]
        for k in range(right, n_len):
            seen_right += seen[k]
        missing[i] = not (seen_left >= min_valid * n_wid * max(left + 1, 1)
                          and seen_right >= min_valid * n_wid * max(n_len - right, 1))
        hit = False
        for k in range(n_len):
            if left < k < right:
                continue
            for j in range(n_wid):
                if flags[k, j] & 4 and not (z[k, j] - reference[i] > th):
                    hit = True
                    break
            if hit:
                break
        blocked[i] = hit
        first[i], last[i], count[i] = -1, -1, 0
        for k in range(left + 1, right):
            if mask_any[k]:
                if first[i] < 0:
                    first[i] = k
                last[i] = k
                count[i] += 1
    return (left_gap, right_gap, centre_in, reference, blocked, missing, outside, first, last,
            count)


def row_nanmedian(values: np.ndarray) -> np.ndarray:
    """Median of each row ignoring NaN (NaN for an all-NaN row); ``np.nanmedian`` loops in
    Python over rows and costs milliseconds here."""
    ordered = np.sort(values, axis=1)  # NaN sorts last
    count = np.isfinite(values).sum(axis=1)
    low = np.take_along_axis(ordered, np.maximum((count - 1) // 2, 0)[:, None], axis=1)[:, 0]
    high = np.take_along_axis(ordered, np.maximum(count // 2, 0)[:, None], axis=1)[:, 0]
    return np.where(count > 0, 0.5 * (low + high), np.nan)


def rank_by_distance(centres_px: np.ndarray, angles_rad: np.ndarray,
                     centroid_px: tuple[float, float]) -> np.ndarray:
    """Order of the rectangles by distance of their centre to the centroid (paper, Sec. III-D).

    Ties break by row, then column, then angle, so the same input always gives the same
    order (the paper's stability claim).
    """
    d = np.hypot(centres_px[:, 0] - centroid_px[0], centres_px[:, 1] - centroid_px[1])
    return np.lexsort((angles_rad, centres_px[:, 0], centres_px[:, 1], d))
