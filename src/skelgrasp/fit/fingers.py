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

from skelgrasp.config import DetectorConfig
from skelgrasp.fit import _fingers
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
        own object height and finger clearance, a narrower pre-shape).

        Returns
        -------
        FitParams
            The jaw fit's parameters, metres and radians as the config's names say.
        """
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
    """How deep the fingers go below the top, as a share of the depth they aim for (0 to 1;
    the larger of ``grip_depth_m`` and th: a low object's whole height is a shallow grip)."""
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
    g, p = gripper, params
    axes = np.cos(angles_rad), np.sin(angles_rad)
    # The pre-shape's sizes: pixels per metre, the stroke, the room it leaves, the widest
    # object that leaves the fingers their clearance, the margin and the pad (pixels).
    sizes = np.array([px_per_m, g.max_opening_m, 2 * p.preshape_clearance_m,
                      g.max_opening_m - 2 * p.finger_clearance_m, p.mask_margin_m * px_per_m,
                      g.pad_thickness_m * px_per_m])
    (x, y, width_m, opening_m, rim_px, inner_px, reach_px, outer_px), too_wide = (
        _fingers.preshape(np.asarray(centres_px, dtype=np.float64),
                          np.stack(axes, dtype=np.float64),
                          np.stack(part_px, dtype=np.float64), sizes))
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
    (tips, depth, share, rise), short, held = _depths(
        np.stack([pads, path, palm]), top_m,
        _Reach(floor_m=p.min_object_height_m, clearance_m=p.finger_clearance_m,
               finger_length_m=g.finger_length_m, aim_m=aim,
               min_grip_depth_m=p.min_grip_depth_m, contact_rise_m=p.contact_rise_m))

    cone_rad = math.atan(p.friction_coefficient)
    angle, tilt = _contact_angles(footing, centres, axes, inner_px, (tips, rise),
                                  px_per_m=px_per_m, unseen_rad=cone_rad,
                                  across_px=0.5 * finger_half_px)

    verdict, contact = _fingers.verdicts(np.stack([angle, tilt], dtype=np.float64),
                                         short.view(np.uint8), held, too_wide.view(np.uint8),
                                         cone_rad, _FIT_VERDICTS)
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


def _depths(under: np.ndarray, top_m: np.ndarray, reach: _Reach
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`fit_fingers`' depths (``_fingers.depths``) from the highest thing ``under``
    the pads, on their path and under the palm (``(3, n)``, the heights' precision) and
    the object's ``top_m``: the tips' height, the depth below the top, its share of the
    depth they aim for and the rise over which the contacts' slopes are measured (rows,
    in the wider precision of the two), whether the depth is short of the least grip, and
    how high the fingers' and the palm's obstacles hold the tips (rows). Each scalar in
    the precision of the array it meets, as NumPy takes a float."""
    top_m = _floats(top_m)
    low, top = under.dtype.type, top_m.dtype.type
    both = np.result_type(under, top_m)
    levels, short, held = _fingers.depths(
        under, top_m,
        np.array([low(reach.floor_m), low(reach.clearance_m), low(reach.finger_length_m)],
                 dtype=np.float64),
        np.array([top(reach.clearance_m), top(reach.aim_m), top(reach.min_grip_depth_m),
                  top(1e-9)], dtype=np.float64),
        float(both.type(reach.contact_rise_m)))
    return levels.astype(both, copy=False), short, held


def _palm_free(heights_m: np.ndarray, centres_px: np.ndarray, reach_px: float,
               below_m: float) -> bool:
    """Whether everything within ``reach_px`` of every centre (their box grown by it) is
    lower than ``below_m`` (or unknown): then no palm over those centres meets anything.
    (A centre that is NaN has no fit to change.)"""
    # (The bound in the heights' precision, as NumPy compares them with a float.)
    heights = _floats(heights_m)
    return _fingers.palm_free(heights, np.asarray(centres_px, dtype=np.float64), reach_px,
                              heights.dtype.type(below_m))


def _floats(values: np.ndarray) -> np.ndarray:
    """``values`` as the kernels take them: float32 stays, anything else is float64."""
    return values if values.dtype in (np.float32, np.float64) else values.astype(np.float64)
