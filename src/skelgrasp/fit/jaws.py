"""The jaw-fit stage on one try's rectangles: the jaws fitted
(:func:`~skelgrasp.fit.fingers.fit_fingers`) to every candidate whose geometry passed step
4, again opened less where none holds and fingers met something, and each candidate's
verdict decided once: step 4's where its geometry failed, the fit's elsewhere."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from skelgrasp import compiled
from skelgrasp.fit.clearance import Footing
from skelgrasp.fit.fingers import FingerFit, FitParams, fit_fingers
from skelgrasp.steps.selection import Judgement
from skelgrasp.types import VERDICTS, VIRTUAL_HEIGHT_M, GripperSpec

GEOMETRY_PASSED = ("valid", "finger_collision", "finger_depth_missing")
"""Step 4's verdicts of a rectangle whose geometry passed (centre on the object, object
part between two finger parts): its finger verdicts were for the paper's full stroke and
constant th, which the fit replaces."""


@dataclass(frozen=True, eq=False)
class JawSite:
    """Where one object's jaws are fitted: the view's footing, and the object's window of
    it (step 2 to 4's coordinates)."""

    footing: Footing
    """The whole view's heights and shadows."""
    mask: np.ndarray
    """The object's cells in its window (``h x w`` bool)."""
    offset_px: np.ndarray
    """``(2,)`` the window's corner in the view, pixels ``(x, y)``."""
    px_per_m: float
    """View pixels per metre at the object."""


def fit_jaws(site: JawSite, centres_px: np.ndarray, angles_rad: np.ndarray,
             judgement: Judgement, *, params: FitParams, gripper: GripperSpec) -> FingerFit:
    """The jaws on one try's ``n`` rectangles, and the verdict of each.

    Parameters
    ----------
    site
        The view and the object's window (:class:`JawSite`).
    centres_px, angles_rad
        ``(n, 2)`` rectangle centres (window pixels, ``(x, y)``) and ``(n,)`` closing
        angles (radians).
    judgement
        Step 4's judgement of the rectangles.
    params
        The fit's settings (its ``preshape_clearance_m``: the room the jaws leave a side).
    gripper
        The fingers', pads' and palm's sizes.

    Returns
    -------
    The fit (NaN where not fitted), its centres in window pixels, and its ``verdict``
    each candidate's: step 4's where the geometry failed; else the fit's, or
    ``centre_off_object`` where the fitted jaws' centre is off the object.
    """
    check = np.flatnonzero(_geometry_passed(judgement.verdict))
    centres = centres_px + site.offset_px
    fit = _scatter(_fit_some(site, centres, angles_rad, judgement, check, gripper=gripper,
                             params=params), check, len(centres))
    verdict = judgement.verdict.copy()
    verdict[check] = fit.verdict[check]
    window_centres = fit.centre_px - site.offset_px
    return dataclasses.replace(fit, centre_px=window_centres,
                               verdict=_jaws_on_object(verdict, window_centres, site.mask))


def _geometry_passed(verdict: np.ndarray) -> np.ndarray:
    """Whether each of step 4's verdicts is one of :data:`GEOMETRY_PASSED`."""
    # (Three comparisons: about 8 us on a few dozen verdicts, np.isin about 45.)
    passed = np.zeros(len(verdict), dtype=bool)
    for name in GEOMETRY_PASSED:
        passed |= verdict == VERDICTS.index(name)
    return passed


def _fit_some(site: JawSite, centres_px: np.ndarray, angles_rad: np.ndarray,
              judgement: Judgement, index: np.ndarray, *, gripper: GripperSpec,
              params: FitParams) -> FingerFit:
    """:func:`~skelgrasp.fit.fingers.fit_fingers` on the candidates ``index`` (``centres_px``
    in view pixels)."""
    return fit_fingers(
        site.footing, centres_px[index], angles_rad[index],
        (judgement.part_from_px[index], judgement.part_to_px[index]),
        VIRTUAL_HEIGHT_M - judgement.reference_depth_m[index],
        px_per_m=site.px_per_m, gripper=gripper, params=params)


def _jaws_on_object(verdict: np.ndarray, centres_px: np.ndarray, mask: np.ndarray
                    ) -> np.ndarray:
    """``verdict`` with ``centre_off_object`` wherever the fitted jaws' centre (``(n, 2)``
    pixels of ``mask``, NaN where not fitted) is off the mask, as step 4 asks of a
    rectangle's centre. The fit moves the centre to the middle of the object's extent along
    the closing axis over the pads' breadth: where the rectangle runs along the object's
    edge, the pads would squeeze a sliver of it and their centre lies beside it."""
    if compiled.enabled():
        return _jaws_on_object_loop(verdict, centres_px, mask, VERDICTS.index("centre_off_object"))
    fitted = np.flatnonzero(np.isfinite(centres_px).all(axis=1))
    at = np.rint(centres_px[fitted]).astype(np.intp)
    height, width = mask.shape
    inside = (at[:, 0] >= 0) & (at[:, 0] < width) & (at[:, 1] >= 0) & (at[:, 1] < height)
    on = np.zeros(len(at), dtype=bool)
    on[inside] = mask[at[inside, 1], at[inside, 0]]
    out = verdict.copy()
    out[fitted[~on]] = VERDICTS.index("centre_off_object")
    return out


@compiled.kernel
def _jaws_on_object_loop(verdict: np.ndarray, centres_px: np.ndarray, mask: np.ndarray,
                         off: int) -> np.ndarray:
    """:func:`_jaws_on_object` one candidate at a time (:mod:`skelgrasp.compiled`), ``off``
    the verdict ``centre_off_object``."""
    out = verdict.copy()
    height, width = mask.shape
    for i in range(centres_px.shape[0]):
        x, y = centres_px[i, 0], centres_px[i, 1]
        if not (np.isfinite(x) and np.isfinite(y)):
            continue
        col, row = int(np.rint(x)), int(np.rint(y))
        if not (0 <= col < width and 0 <= row < height and mask[row, col]):
            out[i] = off
    return out


def _scatter(fit: FingerFit, index: np.ndarray, n: int) -> FingerFit:
    """The fit of candidates ``index`` spread over all ``n``: NaN for the others (0 for the
    integer verdicts, which are not read there)."""
    if compiled.enabled():
        fields = tuple(getattr(fit, f.name) for f in dataclasses.fields(fit))
        return FingerFit(*_scatter_loop(index, n, fields))
    spread = {}
    for f in dataclasses.fields(fit):
        values = getattr(fit, f.name)
        full = np.full((n, *values.shape[1:]), 0 if values.dtype.kind == "i" else np.nan,
                       dtype=values.dtype)
        full[index] = values
        spread[f.name] = full
    return FingerFit(**spread)


@compiled.kernel
def _scatter_loop(index: np.ndarray, n: int, fields: tuple[np.ndarray, ...]
                  ) -> tuple[np.ndarray, ...]:
    """:func:`_scatter` of the :class:`FingerFit` ``fields`` in their order, one candidate
    at a time (:mod:`skelgrasp.compiled`)."""
    (verdict, centre_px, opening_m, object_width_m, tips_m, depth_share,
     contact_angle_rad) = fields
    def spread(values: np.ndarray) -> np.ndarray:
        out = np.full(n, np.nan, dtype=values.dtype)
        for k in range(index.shape[0]):
            out[index[k]] = values[k]
        return out

    out_verdict = np.zeros(n, dtype=verdict.dtype)
    out_centre = np.full((n, 2), np.nan, dtype=centre_px.dtype)
    for k in range(index.shape[0]):
        i = index[k]
        out_verdict[i] = verdict[k]
        out_centre[i, 0], out_centre[i, 1] = centre_px[k, 0], centre_px[k, 1]
    return (out_verdict, out_centre, spread(opening_m), spread(object_width_m), spread(tips_m),
            spread(depth_share), spread(contact_angle_rad))
