"""The contacts the pads make: where the surface along the closing axis rises to the
fingertips, and the angle between its normal and the closing force there
(:mod:`skelgrasp.fit.fingers` checks them against the friction cone)."""

from __future__ import annotations

import numpy as np

from skelgrasp.fit import _contacts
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
    surface there) the angle is pi/2. A contact in a shadow, or between a sparse surface's
    samples (the footing's ``unseen`` cells), was not seen: its angle is ``unseen_rad``
    (the friction cone's edge: allowed, the worst allowed).

    Parameters
    ----------
    footing
        The view's heights (``H x W`` metres above the support, NaN unknown) and the cells
        where a contact is unseen.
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
        The angle of a contact that was not seen.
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
    safe_half = np.where(np.isnan(half_open_px), 0.0, half_open_px).astype(np.float64)
    count = max(2, int(np.ceil(2 * np.max(safe_half))) + 1)
    offsets = np.array([0.0, across_px, -across_px] if across_px > 0 else [0.0])
    # Both contacts at once: each as its pad comes in, the first n from the start of the
    # lines, the next n from their end.
    tips, rise = np.concatenate([tips_m, tips_m]), np.concatenate([rise_m, rise_m])
    low, high, beside, in_shadow = _contacts.crossings(
        _floats(footing.heights_m), footing.unseen.view(np.uint8),
        np.stack([centres_px[:, 0], centres_px[:, 1], *axes, safe_half], dtype=np.float64),
        evenly(-1.0, 1.0, count), offsets, _floats(np.stack([tips, tips + rise])))
    run_m, slope_px, turned = _contacts.runs(low, high, beside, safe_half, count, px_per_m)
    # (The trigonometry stays NumPy's: on some machines it runs its own SIMD versions,
    # which a compiled loop would not match bit for bit.)
    with np.errstate(invalid="ignore", divide="ignore"):
        tilt = np.arctan2(run_m, rise)
        cos_turn = np.cos(np.arctan2(slope_px, across_px))
    with np.errstate(invalid="ignore"):
        angle = np.arccos(_contacts.cosines(np.cos(tilt), cos_turn, turned.view(np.uint8)))
    # The worse of the two contacts, and at least 0 (where the tips stay above the object's
    # top, the rise is negative and so is the tilt); in a shadow, nothing was seen where
    # the surface reaches the tips.
    return _contacts.worse(angle, tilt, in_shadow.view(np.uint8), unseen_rad)


def _floats(values: np.ndarray) -> np.ndarray:
    """``values`` as the kernels take them: float32 stays, anything else is float64."""
    return values if values.dtype in (np.float32, np.float64) else values.astype(np.float64)
