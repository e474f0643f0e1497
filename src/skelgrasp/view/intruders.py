"""Intruders: raised surfaces that run on to the edge of the camera's view.

An arm, a cable or a person entering the view, or an object cut off by its edge, cannot be
judged whole: what is raised and one surface (not across a depth jump) with the view's edge
is not an object. The view's edge is where the camera saw nothing, reached from the image
border (:func:`view_edge`).
"""

from __future__ import annotations

import cv2
import numpy as np

from skelgrasp.masks import as_cells, filled_from, padded
from skelgrasp.view import _intruders

DEPTH_JUMP = 0.05
"""Neighbouring camera samples further apart in depth than this share of their depth are not
one surface: an arm in front of an object does not make the object part of the arm. (A
surface seen at a grazing 4 degrees still steps less between samples.)"""


BORDER_BAND_SAMPLES = 3
"""Missing depth this close to the image border (samples) is the band sensors lose there,
however thin: part of the view's edge."""


def _outside(missing: np.ndarray) -> np.ndarray:
    """The missing samples that are the view's edge: 4-connected to the image border
    through the border's band (:data:`BORDER_BAND_SAMPLES`) and missing regions at least
    3 samples across. Scattered dropouts (a stereo sensor's speckle, a far floor's noise)
    do not carry the edge to an object's shadow: through them, a lone object beside the
    band would be taken for something entering the view."""
    solid = cv2.morphologyEx(missing.view(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    band = BORDER_BAND_SAMPLES
    solid[:band] |= missing[:band]
    solid[-band:] |= missing[-band:]
    solid[:, :band] |= missing[:, :band]
    solid[:, -band:] |= missing[:, -band:]
    return filled_from(padded(solid.view(bool), 1, True), (0, 0))[1:-1, 1:-1]


def view_edge(z: np.ndarray) -> np.ndarray:
    """The view's edge and the samples beside it (:func:`intruders`).

    Parameters
    ----------
    z
        ``h x w`` float32 sample depth, metres (NaN where missing).

    Returns
    -------
    ``h x w`` bool.
    """
    return cv2.dilate(_outside(~np.isfinite(z)).view(np.uint8), np.ones((3, 3), np.uint8),
                      borderType=cv2.BORDER_CONSTANT, borderValue=1).view(bool)


def intruders(mask: np.ndarray, z: np.ndarray, edge: np.ndarray) -> np.ndarray:
    """Samples of ``mask`` whose surface (8-connected, not across a depth jump) touches the edge
    of the view: an arm, a cable or a person entering it, or an object cut off by it, which
    cannot be judged whole.

    (Inside a tote's walls nothing enters but over them, and a pile that runs on past the
    image's border is one surface: there the edge is left out, and the objects it cuts off are
    told in the view, :attr:`skelgrasp.types.TopDownView.cut_off`.)

    Parameters
    ----------
    mask
        ``h x w`` bool, the raised samples.
    z
        ``h x w`` float32 sample depth, metres (NaN where missing).
    edge
        ``h x w`` bool, the view's edge (:func:`view_edge`).

    Returns
    -------
    ``h x w`` bool.
    """
    if not mask.any():
        return mask
    if not (mask & edge).any():
        return np.zeros_like(mask)  # nothing raised reaches the view's edge
    jump = _intruders.jumps(np.ascontiguousarray(z), np.float32(DEPTH_JUMP))
    body = mask & ~jump
    if not (body & edge).any():
        return np.zeros_like(mask)
    out = _intruders.parts_touching(as_cells(body), as_cells(edge))
    if not out.any():
        return out
    # The jump pixels along an intruder's rim belong to it as well.
    grown = cv2.dilate(out.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
    return out | (grown & mask & jump)
