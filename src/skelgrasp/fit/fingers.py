"""Beyond the paper: the jaws as they are, pre-shaped, as deep as they may go, on contacts
that hold.

The paper's rectangle opens to the full stroke and asks for a constant depth th below the
object's top. A parallel gripper pre-shapes to the object, comes down as deep as the object
and its surroundings allow, and holds only where its pads press on surfaces steep enough
for friction. On the support's top-down view every height is known, so for each candidate
that passed step 4's geometry (centre on the object, object part between two finger parts)
this step

1. **pre-shapes**: centres the jaws on the object's extent along the closing axis and opens
   them to that extent plus ``preshape_clearance_m`` a side, never beyond the stroke (an
   object leaving less than ``finger_clearance_m`` a side is too wide);
2. **reaches down**: the fingertips aim ``grip_depth_m`` (or th, if larger) below the
   object's top and go no lower than ``finger_clearance_m`` above the support, above the
   highest thing under each finger's footprint (the pad at the pre-shaped opening and the
   path it sweeps in to the object, beyond the object's own rim, ``mask_margin_m``), nor
   so low that the palm,
   ``finger_length_m`` above the tips, comes within the same margin of anything under it
   (the palm clears the object's top, so the depth is at most the finger's length less the
   margin). The grasp needs ``min_grip_depth_m`` below the top, or the object's height less
   the margin for an object lower than that: thin objects are graspable, a low object
   beside a taller one is held less deep than it aims, and every grasp states its depth;
3. **checks the contacts**: coming in from each pad, the contact is where the surface along
   the closing axis first rises to the fingertips. The surface's slope there, from where it
   crosses the tips' height to where it crosses ``contact_rise_m`` above (interpolated
   between cells), gives the angle between its normal and the closing force. Beyond
   atan(``friction_coefficient``) the object slips out (the top of a ball, a wedge's face):
   ``contact_slope``. Only the slope along the closing axis is seen from above.

Occlusion shadows (``shadowed``: the view filled them with the top of the space the camera
cannot see) count in full under the pads at the pre-shaped opening, where a finger comes
down into them. On the path a pad sweeps in to the object they do not: beside the object a
camera seen at an angle cannot see the object's own far flank, which is where that pad
makes its contact, and the sweep touches nothing else that a sensor could have shown. (In
the simulator, tilted 30 degrees, with shadows counted on the path, grasps on a hammer's
handle or a drill were left only at their ends, where the shadow is short, and slipped.)
A contact in a shadow is not seen, so its slope is not known: it is taken at the friction
cone's edge, allowed but the worst allowed, so that grasps on two seen contacts rank first.
(The shadow's own slope, the line of sight, rejects every such contact from 30 degrees off
vertical; judging the seen contact alone ranked them first and lost two drills and a mug in
transfer on another seed.)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from skelgrasp import compiled
from skelgrasp.config import DetectorConfig
from skelgrasp.fit.clearance import Footing, boxes_max
from skelgrasp.fit.contacts import _contact_angles
from skelgrasp.types import VERDICTS, GripperSpec


@dataclass(frozen=True)
class FitParams:
    """How the jaws are fitted: the :class:`~skelgrasp.config.DetectorConfig` fields of these
    names (:meth:`from_config`), all metres but the friction coefficient and the step."""

    preshape_clearance_m: float
    """Room left a side of the object as the jaws pre-shape."""
    finger_clearance_m: float
    """The least gap between a finger (or the palm) and anything under it."""
    mask_margin_m: float
    """Beyond the object's rim, where a pad's path starts."""
    depth_threshold_m: float
    """The paper's th: the fingertips aim at least this far below the object's top."""
    grip_depth_m: float
    """How far below the top the fingertips aim."""
    min_grip_depth_m: float
    """The least depth below the top that holds."""
    friction_coefficient: float
    """The contacts' friction cone, as its tangent."""
    contact_rise_m: float
    """The rise over which a contact's slope is measured."""
    min_object_height_m: float
    """Below this a cell is support: its noise is no obstacle."""
    sample_step_px: float
    """Sample spacing of the footprints, view pixels."""

    @classmethod
    def from_config(cls, config: DetectorConfig, **fields: float) -> FitParams:
        """The config's fields of these names, ``fields`` in place of some (the view's
        own object height and finger clearance, a narrower pre-shape)."""
        values = {f.name: getattr(config, f.name) for f in dataclasses.fields(cls)}
        return cls(**{**values, **fields})


@dataclass(frozen=True)
class FingerFit:
    """The jaws fitted to ``n`` candidates (arrays of length ``n``; NaN where not fitted)."""

    verdict: np.ndarray
    """Index into :data:`~skelgrasp.steps.selection.VERDICTS`."""
    centre_px: np.ndarray
    """``(n, 2)`` the jaws' centre: the middle of the object's extent along the closing axis."""
    opening_m: np.ndarray
    """The pre-shaped opening between the pads."""
    object_width_m: np.ndarray
    """The object's extent along the closing axis."""
    tips_m: np.ndarray
    """Height of the fingertips above the support."""
    depth_share: np.ndarray
    """How deep the fingers go below the top, as a share of the most the object's height and
    the finger length allow (0 to 1)."""
    contact_angle_rad: np.ndarray
    """The worse contact's angle between its surface normal and the closing axis: in the
    axis's vertical plane where the outline's turn in plan is inside the friction cone (so
    that the turn does not reorder the grasps that hold), else with the turn
    (:func:`~skelgrasp.fit.contacts.contact_angles`; ``contact_oblique`` grasps rank by
    it)."""


def fit_fingers(footing: Footing, centres_px: np.ndarray, angles_rad: np.ndarray,
                part_px: tuple[np.ndarray, np.ndarray], top_m: np.ndarray, *,
                px_per_m: float, gripper: GripperSpec, params: FitParams) -> FingerFit:
    """Pre-shape, finger depth and contacts for each candidate (module docstring).

    Parameters
    ----------
    footing
        The view's heights and shadows (:class:`~skelgrasp.fit.clearance.Footing`).
    centres_px, angles_rad
        ``(n, 2)`` candidate centres (view pixels, ``(x, y)``) and ``(n,)`` closing-axis
        angles (radians) in the view.
    part_px
        ``(from, to)``, each ``(n,)`` view pixels: the object's extent along the closing
        axis from each centre (step 4's object part).
    top_m
        ``(n,)`` height of the object's top under each candidate, metres above the support.
    px_per_m
        View pixels per metre.
    gripper
        The fingers', pads' and palm's sizes.
    params
        The fit's settings (:class:`FitParams`).

    Returns
    -------
    The fit of each candidate (:class:`FingerFit`), its verdict among ``valid``,
    ``contact_oblique``, ``contact_slope``, ``finger_collision``, ``palm_collision`` and
    ``object_too_wide``.
    """
    n = len(centres_px)
    g, p = gripper, params
    axes = np.cos(angles_rad), np.sin(angles_rad)
    # The compiled twins below, except on no candidate: there the NumPy code's empty
    # arrays (float64 where the boxes found nothing) are the result as it always was.
    fast = compiled.enabled() and n > 0
    x, y, width_m, opening_m, too_wide, rim_px, inner_px, reach_px, outer_px = (
        _preshape_loop if fast else _preshape)(
        centres_px, axes, part_px,
        (px_per_m, g.max_opening_m, 2 * p.preshape_clearance_m,
         g.max_opening_m - 2 * p.finger_clearance_m, p.mask_margin_m * px_per_m,
         g.pad_thickness_m * px_per_m))
    centres = np.stack([x, y], axis=1)
    lines = (x, y, *axes)

    # The pads' footprints at the pre-shaped opening, and the path from there to the
    # object's rim, without its shadows.
    finger_half_px = 0.5 * g.finger_thickness_m * px_per_m
    pads = boxes_max(footing.heights_m, lines, (reach_px, outer_px), across_px=finger_half_px,
                     step_px=p.sample_step_px, mirrored=True)
    path = boxes_max(footing.heights_m, lines, (rim_px, reach_px), across_px=finger_half_px,
                     step_px=p.sample_step_px, mirrored=True, hidden=footing.shadowed)
    aim = max(p.grip_depth_m, p.depth_threshold_m)
    palm = _palm(footing.heights_m, centres, lines, top_m, aim_m=aim, px_per_m=px_per_m,
                 gripper=g, params=p)
    tips, depth, short, share, rise, under_fingers, under_palm = (
        _depths_compiled if fast else _depths)(
        (pads, path, palm), top_m,
        _Reach(floor_m=p.min_object_height_m, clearance_m=p.finger_clearance_m,
               finger_length_m=g.finger_length_m, aim_m=aim,
               min_grip_depth_m=p.min_grip_depth_m, contact_rise_m=p.contact_rise_m))

    cone_rad = math.atan(p.friction_coefficient)
    angle, tilt = _contact_angles(footing, centres, axes, inner_px, (tips, rise),
                                  px_per_m=px_per_m, unseen_rad=cone_rad,
                                  across_px=0.5 * finger_half_px)

    verdict, contact = (_verdicts_loop if fast else _verdicts)(
        angle, tilt, short, under_fingers, under_palm, too_wide, cone_rad, _FIT_VERDICTS)
    return FingerFit(verdict=verdict, centre_px=centres, opening_m=opening_m,
                     object_width_m=width_m, tips_m=tips, depth_share=share,
                     contact_angle_rad=contact)


def _palm(heights_m: np.ndarray, centres_px: np.ndarray, lines: tuple[np.ndarray, ...],
          top_m: np.ndarray, *, aim_m: float, px_per_m: float, gripper: GripperSpec,
          params: FitParams) -> np.ndarray:
    """The highest thing under the palm of each candidate (``lines``: the jaws' centres
    and closing axes as :func:`~skelgrasp.fit.clearance.boxes_max` takes them), or -inf
    for all where nothing near reaches the palm at the deepest the fingers go."""
    n = len(centres_px)
    g = gripper
    half_palm = 0.5 * g.palm_length_m * px_per_m
    if _palm_free(heights_m, centres_px, math.hypot(half_palm, 0.5 * g.palm_width_m
                                                    * px_per_m),
                  float(np.min(top_m[np.isfinite(top_m)], initial=np.inf)) - aim_m
                  + g.finger_length_m - params.finger_clearance_m):
        # Nothing near is tall enough to reach the palm at the deepest the fingers go: the
        # tips below do not depend on it, nor does which part collides.
        return np.full(n, -np.inf, dtype=heights_m.dtype)
    return boxes_max(heights_m, lines, (np.full(n, -half_palm), np.full(n, half_palm)),
                     across_px=0.5 * g.palm_width_m * px_per_m,
                     step_px=2 * params.sample_step_px)


_FIT_VERDICTS = np.array([VERDICTS.index(name) for name in (
    "valid", "contact_oblique", "contact_slope", "finger_collision", "palm_collision",
    "object_too_wide")], dtype=np.int64)
""":func:`fit_fingers`' verdicts, in the order they are tested: a later one overrides an
earlier one."""
_FIT_VERDICTS.flags.writeable = False


def _verdicts(angle: np.ndarray, tilt: np.ndarray, short: np.ndarray,
              under_fingers: np.ndarray, under_palm: np.ndarray, too_wide: np.ndarray,
              cone_rad: float, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`fit_fingers`' verdicts (``codes``: :data:`_FIT_VERDICTS`) from the contacts'
    angles and tilts against the friction cone, the depth short of a grip and what holds
    the tips up, and the object's width; and the contact angle the score weighs (the
    tilt where the angle is inside the cone)."""
    verdict = np.full(len(angle), codes[0], dtype=np.int64)
    verdict[~(angle <= cone_rad)] = codes[1]
    verdict[~(tilt <= cone_rad)] = codes[2]
    verdict[short & (under_fingers >= under_palm)] = codes[3]
    verdict[short & (under_fingers < under_palm)] = codes[4]
    verdict[too_wide] = codes[5]
    return verdict, np.where(angle <= cone_rad, tilt, angle)


@compiled.kernel
def _verdicts_loop(angle: np.ndarray, tilt: np.ndarray, short: np.ndarray,
                   under_fingers: np.ndarray, under_palm: np.ndarray, too_wide: np.ndarray,
                   cone_rad: float, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_verdicts` one candidate at a time (:mod:`skelgrasp.compiled`)."""
    n = angle.shape[0]
    verdict = np.empty(n, dtype=np.int64)
    contact = np.empty(n)
    for i in range(n):
        inside = angle[i] <= cone_rad
        code = codes[0]
        if not inside:
            code = codes[1]
        if not tilt[i] <= cone_rad:
            code = codes[2]
        if short[i] and under_fingers[i] >= under_palm[i]:
            code = codes[3]
        if short[i] and under_fingers[i] < under_palm[i]:
            code = codes[4]
        if too_wide[i]:
            code = codes[5]
        verdict[i] = code
        contact[i] = tilt[i] if inside else angle[i]
    return verdict, contact


_Sizes = tuple[float, float, float, float, float, float]
"""The pre-shape's sizes, :func:`_preshape`'s ``sizes``: ``(px_per_m, max_opening_m,
preshape_m, free_m, margin_px, pad_px)``."""


def _preshape(centres_px: np.ndarray, axes: tuple[np.ndarray, np.ndarray],
              part_px: tuple[np.ndarray, np.ndarray], sizes: _Sizes
              ) -> tuple[np.ndarray, ...]:
    """:func:`fit_fingers`' pre-shape of candidates at ``centres_px`` with closing axes
    ``axes`` (``(c, s)``) and the object's part ``part_px`` (from, to) along them: the
    jaws' centre ``x`` and ``y`` (the middle of the object's part), the object's width and
    the opening (``preshape_m`` wider, at most ``max_opening_m``), whether the object is
    wider than ``free_m``, and along the closing axis (pixels) the object's rim with the
    margin ``margin_px``, the pads' inner face, the farther of those two (where the pads'
    footprint starts and their path ends) and the pads' outer face (``pad_px`` beyond the
    inner)."""
    c, s = axes
    part_from_px, part_to_px = part_px
    px_per_m, max_opening_m, preshape_m, free_m, margin_px, pad_px = sizes
    middle = 0.5 * (part_from_px + part_to_px)
    half_px = 0.5 * (part_to_px - part_from_px)
    x, y = centres_px[:, 0] + middle * c, centres_px[:, 1] + middle * s
    width_m = 2 * half_px / px_per_m
    opening_m = np.minimum(max_opening_m, width_m + preshape_m)
    too_wide = ~(width_m <= free_m)
    rim_px = half_px + margin_px
    inner_px = 0.5 * opening_m * px_per_m
    return (x, y, width_m, opening_m, too_wide, rim_px, inner_px, np.maximum(inner_px, rim_px),
            inner_px + pad_px)


@compiled.kernel
def _preshape_loop(centres_px: np.ndarray, axes: tuple[np.ndarray, np.ndarray],
                   part_px: tuple[np.ndarray, np.ndarray], sizes: _Sizes
                   ) -> tuple[np.ndarray, ...]:
    """:func:`_preshape` one candidate at a time (:mod:`skelgrasp.compiled`; NumPy's
    minimum and maximum: the first where it is not above the second, or NaN)."""
    c, s = axes
    part_from_px, part_to_px = part_px
    px_per_m, max_opening_m, preshape_m, free_m, margin_px, pad_px = sizes
    n = centres_px.shape[0]
    x, y, width_m, opening_m = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    too_wide = np.empty(n, dtype=np.bool_)
    rim_px, inner_px, reach_px, outer_px = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        middle = 0.5 * (part_from_px[i] + part_to_px[i])
        half = 0.5 * (part_to_px[i] - part_from_px[i])
        x[i] = centres_px[i, 0] + middle * c[i]
        y[i] = centres_px[i, 1] + middle * s[i]
        width = 2.0 * half / px_per_m
        width_m[i] = width
        wanted = width + preshape_m
        opening = max_opening_m if max_opening_m <= wanted else wanted
        opening_m[i] = opening
        too_wide[i] = not width <= free_m
        rim = half + margin_px
        inner = 0.5 * opening * px_per_m
        rim_px[i], inner_px[i] = rim, inner
        reach_px[i] = inner if inner >= rim or np.isnan(inner) else rim
        outer_px[i] = inner + pad_px
    return x, y, width_m, opening_m, too_wide, rim_px, inner_px, reach_px, outer_px


class _Reach(NamedTuple):
    """How deep the fingers may and must go (:func:`_depths`), metres."""

    floor_m: float
    """Below this an obstacle is support."""
    clearance_m: float
    """The least gap to anything under the fingers or the palm."""
    finger_length_m: float
    aim_m: float
    """How far below the top the fingertips aim."""
    min_grip_depth_m: float
    contact_rise_m: float


def _depths(under: tuple[np.ndarray, np.ndarray, np.ndarray], top_m: np.ndarray,
            reach: _Reach) -> tuple[np.ndarray, ...]:
    """:func:`fit_fingers`' depths: from the highest thing ``under`` the pads, on their
    path and under the palm, and the object's ``top_m``, the tips' height, the depth below
    the top, whether it is short of the least grip, its share of what the fingers aim for,
    the rise over which the contacts' slopes are measured, and how high the fingers' and
    the palm's obstacles hold the tips."""
    pads, path, palm = under
    floor_m, clearance_m, finger_length_m, aim_m, min_grip_depth_m, contact_rise_m = reach
    # What is lower than an object is the support, already kept clear of by the margin.
    fingers = np.maximum(pads, path)
    fingers = np.where(fingers >= floor_m, fingers, 0.0)
    under_fingers = fingers + clearance_m
    under_palm = palm + clearance_m - finger_length_m
    tips = np.maximum(clearance_m, np.maximum(under_fingers, under_palm))
    # No deeper than aimed for: deeper, the pads close on less of a tapered object.
    tips = np.maximum(tips, top_m - aim_m)
    depth = top_m - tips
    # The least grip, or the object's height less the margin for an object lower than that.
    needed = np.maximum(np.minimum(min_grip_depth_m, top_m - clearance_m), 0.0)
    short = ~(depth >= needed - 1e-9)
    most = np.minimum(np.minimum(finger_length_m, top_m) - clearance_m, aim_m)
    # (np.minimum and np.maximum here and below: np.clip costs several times more on
    # arrays this small.)
    share = np.minimum(np.maximum(depth / np.maximum(most, 1e-9), 0.0), 1.0)
    return (tips, depth, short, share, np.minimum(contact_rise_m, 0.5 * depth),
            under_fingers, under_palm)


def _depths_compiled(under: tuple[np.ndarray, np.ndarray, np.ndarray], top_m: np.ndarray,
                     reach: _Reach) -> tuple[np.ndarray, ...]:
    """:func:`_depths` in one compiled pass (:mod:`skelgrasp.compiled`), each operation in
    the precision NumPy gives it: the obstacles' (the pads', their path's and the palm's
    share one), the top's, and their common one from where they meet."""
    pads = under[0]
    floor_m, clearance_m, finger_length_m, aim_m, min_grip_depth_m, contact_rise_m = reach
    low, top, both = pads.dtype.type, top_m.dtype.type, np.result_type(pads, top_m)
    n = len(pads)
    out = (np.empty(n, both), np.empty(n, both), np.empty(n, bool), np.empty(n, both),
           np.empty(n, both), np.empty(n, pads.dtype), np.empty(n, pads.dtype))
    _depths_loop(under, top_m, (low(floor_m), low(clearance_m), low(finger_length_m)),
                 (top(clearance_m), top(aim_m), top(min_grip_depth_m), top(finger_length_m),
                  top(1e-9)), both.type(contact_rise_m), out)
    return out


@compiled.kernel
def _depths_loop(under: tuple[np.ndarray, np.ndarray, np.ndarray], top_m: np.ndarray,
                 low: tuple[np.floating, np.floating, np.floating],
                 top: tuple[np.floating, np.floating, np.floating, np.floating, np.floating],
                 rise_both: np.floating, out: tuple[np.ndarray, ...]) -> None:
    """:func:`_depths` one candidate at a time into the outputs ``out``
    (:mod:`skelgrasp.compiled`: the scalars come in the precision of the arrays they meet,
    ``low`` the obstacles' floor, clearance and finger length, ``top`` the top's
    clearance, aim, least grip, finger length and a tiny tolerance; NumPy's maximum and
    minimum: the first where it is not below or above the second, or NaN)."""
    pads, path, palm = under
    floor_low, clearance_low, length_low = low
    clearance_top, aim_top, grip_top, length_top, tiny_top = top
    tips, depth, short, share, rise, under_fingers, under_palm = out

    def most(a: float, b: float) -> float:
        return a if a >= b or np.isnan(a) else b

    def least(a: float, b: float) -> float:
        return a if a <= b or np.isnan(a) else b

    zero_low = pads.dtype.type(0.0)
    for i in range(pads.shape[0]):
        fingers = most(pads[i], path[i])
        if not fingers >= floor_low:
            fingers = zero_low
        below_fingers = fingers + clearance_low
        below_palm = palm[i] + clearance_low - length_low
        under_fingers[i], under_palm[i] = below_fingers, below_palm
        tip = most(most(clearance_low, most(below_fingers, below_palm)), top_m[i] - aim_top)
        down = top_m[i] - tip
        tips[i], depth[i] = tip, down
        needed = most(least(grip_top, top_m[i] - clearance_top), top_m.dtype.type(0.0))
        short[i] = not down >= needed - tiny_top
        aimed = least(least(length_top, top_m[i]) - clearance_top, aim_top)
        share[i] = least(most(down / most(aimed, tiny_top), 0.0), 1.0)
        rise[i] = least(rise_both, 0.5 * down)


def _palm_free(heights_m: np.ndarray, centres_px: np.ndarray, reach_px: float,
               below_m: float) -> bool:
    """Whether everything within ``reach_px`` of every centre (their box grown by it) is
    lower than ``below_m`` (or unknown): then no palm over those centres meets anything.
    (A centre that is NaN has no fit to change.)"""
    if compiled.enabled():
        # (The bound in the heights' precision, as NumPy compares them with a float.)
        return _palm_free_loop(heights_m, centres_px, reach_px,
                               heights_m.dtype.type(below_m))
    centres_px = centres_px[np.isfinite(centres_px).all(axis=1)]
    if len(centres_px) == 0:
        return True
    low = np.floor(centres_px.min(axis=0) - reach_px - 1).astype(int)
    high = np.ceil(centres_px.max(axis=0) + reach_px + 2).astype(int)
    height, width = heights_m.shape
    near = heights_m[max(low[1], 0):min(high[1], height), max(low[0], 0):min(high[0], width)]
    return not bool((near >= below_m).any())


@compiled.kernel
def _palm_free_loop(heights_m: np.ndarray, centres_px: np.ndarray, reach_px: float,
                    below: np.floating) -> bool:
    """:func:`_palm_free` in a pass over the centres and one over their box, which stops
    at the first cell as high as ``below`` (:mod:`skelgrasp.compiled`)."""
    least_x = least_y = np.inf
    most_x = most_y = -np.inf
    for i in range(centres_px.shape[0]):
        x, y = centres_px[i, 0], centres_px[i, 1]
        if np.isfinite(x) and np.isfinite(y):
            least_x, most_x = min(least_x, x), max(most_x, x)
            least_y, most_y = min(least_y, y), max(most_y, y)
    if least_x > most_x:
        return True
    height, width = heights_m.shape
    top = max(int(np.floor(least_y - reach_px - 1)), 0)
    bottom = min(int(np.ceil(most_y + reach_px + 2)), height)
    left = max(int(np.floor(least_x - reach_px - 1)), 0)
    right = min(int(np.ceil(most_x + reach_px + 2)), width)
    # (A negative end counts from the far edge, as in the NumPy code's slice.)
    if bottom < 0:
        bottom = max(bottom + height, 0)
    if right < 0:
        right = max(right + width, 0)
    for r in range(top, bottom):
        row = heights_m[r]
        for c in range(left, right):
            if row[c] >= below:
                return False
    return True

