"""Intruders: raised surfaces that run on to the edge of the camera's view.

An arm, a cable or a person entering the view, or an object cut off by its edge, cannot be
judged whole: what is raised and one surface (not across a depth jump) with the view's edge
is not an object. The view's edge is where the camera saw nothing, reached from the image
border (:func:`view_edge`).
"""

from __future__ import annotations

import cv2
import numpy as np

from skelgrasp import compiled
from skelgrasp.masks import filled_from, padded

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
    jump = (_jumps_loop if compiled.enabled() else _jumps)(z, np.float32(DEPTH_JUMP))
    body = mask & ~jump
    if not (body & edge).any():
        return np.zeros_like(mask)
    out = (_parts_touching_loop if compiled.enabled() else _parts_touching)(body, edge)
    if not out.any():
        return out
    # The jump pixels along an intruder's rim belong to it as well.
    grown = cv2.dilate(out.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
    return out | (grown & mask & jump)


def _parts_touching(mask: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """The 8-connected parts of the bool ``mask`` that hold a ``seeds`` cell."""
    count, labels = cv2.connectedComponents(mask.view(np.uint8), connectivity=8)
    touching = np.zeros(count, dtype=bool)
    touching[labels[seeds]] = True
    touching[0] = False
    return np.take(touching, labels)


@compiled.kernel
def _parts_touching_loop(mask: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """:func:`_parts_touching` by a flood from the seeds (:mod:`skelgrasp.compiled`): its
    cost is the parts', not the image's (an intruder is a small part of the view). The
    flood fills a row's run at a time and looks for runs in the rows above and below it
    (a tote's walls are tens of thousands of samples: cell by cell, with a stack entry
    each, it cost three times as much)."""
    rows, cols = mask.shape
    out = np.zeros((rows, cols), dtype=np.bool_)
    # A run is pushed at most once from the row above it and once from the row below.
    stack_rows = np.empty(2 * rows * cols + 1, dtype=np.int32)
    stack_cols = np.empty(2 * rows * cols + 1, dtype=np.int32)
    for r0 in range(rows):
        for c0 in range(cols):
            if not (mask[r0, c0] and seeds[r0, c0]) or out[r0, c0]:
                continue
            stack_rows[0], stack_cols[0] = r0, c0
            top = 1
            while top > 0:
                top -= 1
                r, c = stack_rows[top], stack_cols[top]
                if out[r, c]:
                    continue  # filled since it was pushed
                left, right = c, c
                while left > 0 and mask[r, left - 1] and not out[r, left - 1]:
                    left -= 1
                while right < cols - 1 and mask[r, right + 1] and not out[r, right + 1]:
                    right += 1
                out[r, left:right + 1] = True
                # 8-connected: the runs beside it reach one cell beyond its ends.
                start, end = max(left - 1, 0), min(right + 1, cols - 1)
                for rr in (r - 1, r + 1):
                    if rr < 0 or rr >= rows:
                        continue
                    x = start
                    while x <= end:
                        if mask[rr, x] and not out[rr, x]:
                            stack_rows[top], stack_cols[top] = rr, x
                            top += 1
                            while x <= end and mask[rr, x] and not out[rr, x]:
                                x += 1
                        else:
                            x += 1
    return out


def _jumps(z: np.ndarray, share: np.float32) -> np.ndarray:
    """Bool, the shape of ``z`` (float32 depth): samples that step more than ``share`` of
    the depth to a 4-neighbour (:data:`DEPTH_JUMP`)."""
    jump = np.zeros(z.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        dx = np.abs(np.diff(z, axis=1)) > share * z[:, 1:]
        dy = np.abs(np.diff(z, axis=0)) > share * z[1:, :]
    jump[:, 1:] |= dx
    jump[:, :-1] |= dx
    jump[1:, :] |= dy
    jump[:-1, :] |= dy
    return jump


@compiled.kernel
def _jumps_loop(z: np.ndarray, share: np.float32) -> np.ndarray:
    """:func:`_jumps` a row of neighbours at a time (:mod:`skelgrasp.compiled`): each pair's
    test into a row of flags, then onto both cells, in loops over shifted views of the rows
    that the compiler vectorises (indexing ``z[row, col - 1]`` it does not)."""
    rows, cols = z.shape
    jump = np.zeros(z.shape, dtype=np.bool_)
    step = np.empty(cols, dtype=np.bool_)
    for row in range(rows):
        here, out = z[row], jump[row]
        left, right = here[:cols - 1], here[1:]
        for col in range(cols - 1):
            step[col] = abs(right[col] - left[col]) > share * right[col]
        out_left, out_right = out[:cols - 1], out[1:]
        for col in range(cols - 1):
            out_right[col] |= step[col]
        for col in range(cols - 1):
            out_left[col] |= step[col]
        if row > 0:
            above, out_above = z[row - 1], jump[row - 1]
            for col in range(cols):
                step[col] = abs(here[col] - above[col]) > share * here[col]
            for col in range(cols):
                out[col] |= step[col]
                out_above[col] |= step[col]
    return jump
