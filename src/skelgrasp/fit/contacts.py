"""The contacts the pads make: where the surface along the closing axis rises to the
fingertips, and the angle between its normal and the closing force there
(:mod:`skelgrasp.fit.fingers` checks them against the friction cone)."""

from __future__ import annotations

import math

import numpy as np

from skelgrasp import compiled
from skelgrasp.fit.clearance import Footing
from skelgrasp.steps.sampling import evenly


def contact_angles(footing: Footing, centres_px: np.ndarray, angles_rad: np.ndarray,
                   half_open_px: np.ndarray, levels_m: tuple[np.ndarray, np.ndarray], *,
                   px_per_m: float, unseen_rad: float, across_px: float = 0.0) -> np.ndarray:
    """The worse of each candidate's two contacts: the angle between the surface's normal and
    the closing axis (radians; 0 on a vertical wall square to the axis, pi/2 on a flat top).

    Along the closing axis through the centre, one sample per view cell from each pad
    inward: the surface crosses ``tips_m`` at the contact and ``tips_m + rise_m`` a little
    further in; the normal's tilt from the horizontal is atan(run / rise). With
    ``across_px``, two more lines that far to either side find where the surface crosses
    ``tips_m`` there, and the outline's turn from square to the axis is atan(their shift
    / their spacing): a box's corner met by a pad's edge slopes 45 degrees in plan, as its
    faces do (where one line misses the object, its shift from the axis's contact; where
    both do, or the crossing is in a shadow, unknown: 0). The normal's angle to the
    axis is acos(cos(tilt) cos(turn)). Where the profile never reaches the rise (no
    surface there) the angle is pi/2. A contact in a ``shadowed`` cell was not seen: its
    angle is ``unseen_rad`` (the friction cone's edge: allowed, the worst allowed).

    Parameters
    ----------
    footing
        The view's heights (``H x W`` metres above the support, NaN unknown) and shadows.
    centres_px, angles_rad
        ``(n, 2)`` the jaws' centres (view pixels, ``(x, y)``) and ``(n,)`` their closing
        axes (radians).
    half_open_px
        ``(n,)`` half the opening between the pads, view pixels (NaN: no fit, no lines).
    levels_m
        ``(tips_m, rise_m)``, each ``(n,)`` metres: the fingertips' height above the
        support, and the rise above them over which a contact's slope is measured.
    px_per_m
        View pixels per metre.
    unseen_rad
        The angle of a contact in a shadow.
    across_px
        How far beside the closing axis the two more lines run (0: none).

    Returns
    -------
    ``(n,)`` radians, the worse contact's angle.
    """
    return _contact_angles(footing, centres_px, (np.cos(angles_rad), np.sin(angles_rad)),
                           half_open_px, levels_m, px_per_m=px_per_m, unseen_rad=unseen_rad,
                           across_px=across_px)[0]


def _contact_angles(footing: Footing, centres_px: np.ndarray,
                    axes: tuple[np.ndarray, np.ndarray], half_open_px: np.ndarray,
                    levels_m: tuple[np.ndarray, np.ndarray], *, px_per_m: float,
                    unseen_rad: float, across_px: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`contact_angles`, and the worse contact's tilt alone (its angle in the closing
    axis's vertical plane, the outline's turn in plan left out); ``axes``: the closing
    angles' cosines and sines."""
    tips_m, rise_m = levels_m
    n = len(centres_px)
    if n == 0:
        return np.zeros(0), np.zeros(0)
    safe_half = np.where(np.isnan(half_open_px), 0.0, half_open_px)
    count = max(2, int(np.ceil(2 * np.max(safe_half))) + 1)
    offsets = np.array([0.0, across_px, -across_px] if across_px > 0 else [0.0])
    # Both contacts at once: each as its pad comes in, the first n from the start of the
    # lines, the next n from their end.
    tips, rise = np.concatenate([tips_m, tips_m]), np.concatenate([rise_m, rise_m])
    low, high, beside, in_shadow = (_crossings_loop if compiled.enabled() else _crossings)(
        (footing.heights_m, footing.shadowed),
        (np.ascontiguousarray(centres_px[:, 0]), np.ascontiguousarray(centres_px[:, 1]),
         *axes, safe_half), evenly(-1.0, 1.0, count), offsets, (tips, tips + rise))
    if compiled.enabled():
        # The arithmetic around the NumPy trigonometry in compiled passes (the trigonometry
        # stays NumPy's: on some machines it runs its own SIMD versions, which a compiled
        # loop would not match bit for bit).
        run_m, slope_px, turned = _contact_runs_loop(low, high, beside, safe_half, count,
                                                     px_per_m)
        with np.errstate(invalid="ignore", divide="ignore"):
            tilt = np.arctan2(run_m, rise)
            cos_turn = np.cos(np.arctan2(slope_px, across_px))
        with np.errstate(invalid="ignore"):
            angle = np.arccos(_contact_cosines_loop(np.cos(tilt), cos_turn, turned))
        return _contact_worse_loop(angle, tilt, in_shadow, unseen_rad)
    cell = 2 * safe_half / (count - 1)  # pixels between samples
    cell = np.concatenate([cell, cell])
    run_m = (high - low) * cell / px_per_m
    with np.errstate(invalid="ignore", divide="ignore"):
        tilt = np.arctan2(run_m, rise)
    cos_turn = np.ones(2 * n)
    if across_px > 0:
        left, right = beside
        # The outline's slope over both lines; where one misses the object (a pad over its
        # end), over the other and the axis.
        slope = np.where(np.isfinite(left) & np.isfinite(right), np.abs(left - right) / 2,
                         np.abs(np.where(np.isfinite(left), left, right) - low))
        with np.errstate(invalid="ignore"):
            cos_turn = np.where(np.isfinite(slope),
                                np.cos(np.arctan2(slope * cell, across_px)), 1.0)
    with np.errstate(invalid="ignore"):
        angle = np.arccos(np.minimum(np.maximum(np.cos(tilt) * cos_turn, -1.0), 1.0))
    angle = np.where(np.isfinite(angle), angle, 0.5 * math.pi)
    tilt = np.where(np.isfinite(tilt), tilt, 0.5 * math.pi)
    # In a shadow, nothing was seen where the surface reaches the tips.
    angle = np.where(in_shadow, unseen_rad, angle)
    tilt = np.where(in_shadow, unseen_rad, tilt)
    # The worse of the two contacts, and at least 0 (where the tips stay above the object's
    # top, the rise is negative and so is the tilt).
    zero = np.zeros(n)
    return (np.maximum(np.maximum(zero, angle[:n]), angle[n:]),
            np.maximum(np.maximum(zero, tilt[:n]), tilt[n:]))


@compiled.kernel
def _contact_runs_loop(low: np.ndarray, high: np.ndarray, beside: np.ndarray,
                       safe_half: np.ndarray, count: int, px_per_m: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_contact_angles`' arithmetic before its trigonometry, one contact at a time
    (:mod:`skelgrasp.compiled`): the run to the rise (metres), the outline's slope over the
    lines beside the axis (pixels across them, NaN for none) and whether it has one (all
    False without those lines: no turn)."""
    m = low.shape[0]
    n = m // 2
    run_m, slope_px = np.empty(m), np.empty(m)
    turned = np.zeros(m, dtype=np.bool_)
    for row in range(m):
        cell = 2 * safe_half[row % n] / (count - 1)  # pixels between samples
        run_m[row] = (high[row] - low[row]) * cell / px_per_m
        if beside.shape[0] == 0:
            slope_px[row] = np.nan
            continue
        left, right = beside[0, row], beside[1, row]
        # The outline's slope over both lines; where one misses the object (a pad over its
        # end), over the other and the axis.
        if np.isfinite(left) and np.isfinite(right):
            slope = abs(left - right) / 2
        else:
            slope = abs((left if np.isfinite(left) else right) - low[row])
        slope_px[row] = slope * cell
        turned[row] = np.isfinite(slope)
    return run_m, slope_px, turned


@compiled.kernel
def _contact_cosines_loop(cos_tilt: np.ndarray, cos_turn: np.ndarray, turned: np.ndarray
                          ) -> np.ndarray:
    """The cosine of each contact's angle to the closing axis, from its tilt's and its
    turn's (the turn's only where ``turned``), within [-1, 1] as NumPy clips (NaN stays)
    (:mod:`skelgrasp.compiled`)."""
    out = np.empty(cos_tilt.shape[0])
    for row in range(cos_tilt.shape[0]):
        value = cos_tilt[row] * (cos_turn[row] if turned[row] else 1.0)
        if value < -1.0:
            value = -1.0
        if value > 1.0:
            value = 1.0
        out[row] = value
    return out


@compiled.kernel
def _contact_worse_loop(angle: np.ndarray, tilt: np.ndarray, in_shadow: np.ndarray,
                        unseen_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_contact_angles`' worse contact of each candidate (the first ``n`` rows are
    its first pad's, the next ``n`` its second's), its angle and its tilt: pi/2 where not
    finite, ``unseen_rad`` in a shadow, at least 0 (:mod:`skelgrasp.compiled`)."""
    n = angle.shape[0] // 2
    worse_angle, worse_tilt = np.zeros(n), np.zeros(n)
    for row in range(2 * n):
        a, t = angle[row], tilt[row]
        if not np.isfinite(a):
            a = 0.5 * math.pi
        if not np.isfinite(t):
            t = 0.5 * math.pi
        if in_shadow[row]:
            a, t = unseen_rad, unseen_rad
        i = row % n
        worse_angle[i] = max(worse_angle[i], a)
        worse_tilt[i] = max(worse_tilt[i], t)
    return worse_angle, worse_tilt


Grid = tuple[np.ndarray, np.ndarray]
"""``(heights_m, shadowed)``: the view's ``H x W`` heights and shadow flags."""

Lines = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""``(x0, y0, c, s, half_px)``, each ``(n,)`` float64: the lines' centres (view pixels), the
cosines and sines of their directions, and their half lengths (pixels)."""


def _crossings(grid: Grid, lines: Lines, t: np.ndarray, offsets: np.ndarray,
               levels: tuple[np.ndarray, np.ndarray]
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where the contacts are on the lines :func:`_contact_angles` samples: ``2n`` rows (each
    candidate's line as the first pad comes in along it, then as the second does), the
    crossing of ``tips`` on the closing axis and of ``risen`` (the tips plus the rise), the
    crossings of ``tips`` on the lines beside it (``(len(offsets) - 1, 2n)``, NaN where in a
    shadow) and whether the axis's crossing is in a shadow.

    Candidate ``i``'s lines run through ``(x0, y0)`` along ``(c, s)`` at the shares ``t`` of
    ``half_px`` either side, each ``offsets`` across; ``levels`` is ``(tips, risen)``."""
    heights_m, shadowed = grid
    x0, y0, c, s, half_px = lines
    tips, risen = levels
    height, width = heights_m.shape
    # The closing axis and the lines beside it in one lookup, (lines, n, count): the
    # heights (-inf off the view or unknown) and the shadow flags. (Each NumPy call costs
    # about as much as a few hundred candidates' samples: a few calls on stacked arrays
    # beat many on small ones.)
    along = t[None, :] * half_px[:, None]
    x = np.rint((x0[:, None] + along * c[:, None])[None] - offsets[:, None, None]
                * s[None, :, None]).astype(np.intp)
    y = np.rint((y0[:, None] + along * s[:, None])[None] + offsets[:, None, None]
                * c[None, :, None]).astype(np.intp)
    inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
    at = (np.clip(y, 0, height - 1), np.clip(x, 0, width - 1))
    seen = heights_m[at]
    lines = np.where(inside & np.isfinite(seen), seen, -np.inf)
    flags = inside & shadowed[at]
    lines = np.concatenate([lines, lines[:, :, ::-1]], axis=1)
    flags = np.concatenate([flags, flags[:, :, ::-1]], axis=1)
    low = crossing(lines[0], tips)
    beside = _seen_crossing(lines[1:].reshape(-1, len(t)), flags[1:].reshape(-1, len(t)),
                            np.tile(tips, len(offsets) - 1))
    return (low, crossing(lines[0], risen), beside.reshape(len(offsets) - 1, len(tips)),
            np.isfinite(low) & _at_crossing(flags[0], low))


@compiled.kernel
def _crossings_loop(grid: Grid, lines: Lines, t: np.ndarray, offsets: np.ndarray,
                    levels: tuple[np.ndarray, np.ndarray]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_crossings` one line at a time (:mod:`skelgrasp.compiled`)."""
    heights_m, shadowed = grid
    x0, y0, c, s, half_px = lines
    tips, risen = levels
    n, count, n_lines = x0.shape[0], t.shape[0], offsets.shape[0]
    height, width = heights_m.shape
    low, high = np.empty(2 * n), np.empty(2 * n)
    beside = np.empty((n_lines - 1, 2 * n))
    in_shadow = np.empty(2 * n, np.bool_)
    line = np.empty(count, heights_m.dtype)
    hidden = np.empty(count, np.bool_)

    def crossing_at(level: float, reverse: bool) -> float:
        """:func:`crossing` of ``line`` (read from its end where ``reverse``)."""
        for first in range(count):
            at = line[count - 1 - first if reverse else first]
            if at >= level:
                if first == 0:
                    return float(first)
                before = line[count - first if reverse else first - 1]
                fraction = 0.0
                if np.isfinite(before) and at > before:
                    # (The step in the profile's own precision, as the NumPy code's.)
                    fraction = (at - level) / (at - before)
                return first - min(max(fraction, 0.0), 1.0)
        return np.nan

    for i in range(n):
        for m in range(n_lines):
            for k in range(count):
                along = t[k] * half_px[i]
                x = int(np.rint((x0[i] + along * c[i]) - offsets[m] * s[i]))
                y = int(np.rint((y0[i] + along * s[i]) + offsets[m] * c[i]))
                if 0 <= x < width and 0 <= y < height:
                    value = heights_m[y, x]
                    line[k] = value if np.isfinite(value) else -np.inf
                    hidden[k] = shadowed[y, x]
                else:
                    line[k], hidden[k] = -np.inf, False
            for pad in range(2):
                row = i + pad * n
                for level_of in range(1 if m else 2):
                    level = (risen if level_of else tips)[row]
                    at = crossing_at(level, pad == 1)
                    if m == 0 and level_of == 1:
                        high[row] = at
                        continue
                    sample = 0 if np.isnan(at) else int(np.ceil(at))
                    sample = min(max(sample, 0), count - 1)
                    shaded = hidden[count - 1 - sample if pad else sample]
                    if m == 0:
                        low[row] = at
                        in_shadow[row] = np.isfinite(at) and shaded
                    else:
                        beside[m - 1, row] = np.nan if shaded else at
    return low, high, beside, in_shadow


def _at_crossing(flags: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Each row's flag at the sample where its :func:`crossing` ``at`` reaches the level
    (the first sample at or past it; the first sample where there is none)."""
    sample = np.minimum(np.maximum(np.ceil(np.where(np.isnan(at), 0.0, at)).astype(np.intp),
                                   0), flags.shape[1] - 1)
    return flags[np.arange(len(flags)), sample]


def _seen_crossing(profile: np.ndarray, hidden: np.ndarray, level: np.ndarray) -> np.ndarray:
    """:func:`crossing`, NaN where it falls in a shadow (where the outline was not seen)."""
    at = crossing(profile, level)
    return np.where(_at_crossing(hidden, at), np.nan, at)


def crossing(profile: np.ndarray, level: np.ndarray) -> np.ndarray:
    """Where each row first reaches its ``level``, in samples, interpolated linearly from the
    sample before; NaN where it never does."""
    above = profile >= level[:, None]
    first = np.argmax(above, axis=1)
    rows = np.arange(len(profile))
    at = profile[rows, first]
    before = profile[rows, np.maximum(first - 1, 0)]
    with np.errstate(invalid="ignore", divide="ignore"):
        fraction = np.where((first > 0) & np.isfinite(before) & (at > before),
                            (at - level) / (at - before), 0.0)
    return np.where(above.any(axis=1), first - np.minimum(np.maximum(fraction, 0.0), 1.0),
                    np.nan)

