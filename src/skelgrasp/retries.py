"""What the search's later tries take from the earlier ones, where no rectangle of an object
holds: the centres nearest the centroid (:func:`nearest`) turned (:func:`turned`), the
rectangles of one verdict (:func:`with_verdict`: those whose palm or fingers met something,
to slide, :func:`slid`, or to pre-shape narrower), and the last rule, oblique contacts as
valid (:func:`oblique_as_valid`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from skelgrasp.candidates import Tried
from skelgrasp.steps.rectangles import fold_angle
from skelgrasp.types import VERDICTS

MAX_TURNED_CENTRES = 64
"""Centres (nearest the centroid) tried at the other orientations when none fits."""

TURNS = 6
"""The other orientations: this many from the object's major axis, evenly over a half turn
(every 30 degrees; starting from the axis, a box's faces are among them)."""

MAX_SLID_CENTRES = 16
SLIDES_M = (-0.02, -0.01, 0.01, 0.02)
"""Where no rectangle fits and the palm met something, the rectangles nearest the centroid
whose palm did are tried again slid this far across their closing axis (either way)."""

NARROWER_PRESHAPES = (0.5, 0.25)
"""Where no candidate of any try holds and fingers met something, the jaws are fitted to
those candidates again, opened by these shares of ``preshape_clearance_m`` a side, in turn
(a gripper in a full bin pre-shapes to the room its neighbours leave; the widest room
first, since wide jaws hold best where there is room)."""


def turned(centres_px: np.ndarray, centroid_px: tuple[float, float], major_rad: float
           ) -> list[tuple[np.ndarray, np.ndarray]]:
    """The centres nearest the centroid (:data:`MAX_TURNED_CENTRES`; the ranking prefers
    those anyway) at the :data:`TURNS` orientations from the major axis.

    Parameters
    ----------
    centres_px : (n, 2) float array, pixels ``(x, y)``
        A try's rectangle centres.
    centroid_px : (x, y) floats, pixels
        The object's centroid.
    major_rad : float, radians
        The object's major axis.

    Returns
    -------
    list of ((k, 2) float array, (k,) float array)
        One ``(centres, angles)`` pair (pixels, radians) per orientation.
    """
    near = nearest(centres_px, centroid_px, MAX_TURNED_CENTRES)
    return [(centres_px[near], np.full(len(near), fold_angle(major_rad + k * math.pi / TURNS)))
            for k in range(TURNS)]


def slid(centres_px: np.ndarray, angles_rad: np.ndarray, centroid_px: tuple[float, float], *,
         px_per_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The centres nearest the centroid (:data:`MAX_SLID_CENTRES`) slid :data:`SLIDES_M`
    across their closing axes, each centre's slides in turn.

    Parameters
    ----------
    centres_px : (n, 2) float array, pixels ``(x, y)``
        The rectangles' centres.
    angles_rad : (n,) float array, radians
        Their closing axes.
    centroid_px : (x, y) floats, pixels
        The object's centroid.
    px_per_m : float
        Pixels a metre.

    Returns
    -------
    centres_px : (k, 2) float array, pixels
        The slid centres.
    angles_rad : (k,) float array, radians
        Their closing axes (the centres' own).
    """
    near = nearest(centres_px, centroid_px, MAX_SLID_CENTRES)
    slide_px = np.asarray(SLIDES_M) * px_per_m
    across = np.stack([-np.sin(angles_rad[near]), np.cos(angles_rad[near])], axis=1)
    moved = (centres_px[near][:, None, :]
             + slide_px[None, :, None] * across[:, None, :]).reshape(-1, 2)
    return moved, np.repeat(angles_rad[near], len(SLIDES_M))


def oblique_as_valid(tries: list[Tried]) -> list[Tried]:
    """The last rule of the search, where no candidate of any try holds: contacts turned
    from the closing axis in plan (a corner clipped, ``contact_oblique``) count as valid,
    rather than no grasp on the object at all; they rank below square ones by their
    score.

    Parameters
    ----------
    tries : list of Tried
        An object's tries, in order.

    Returns
    -------
    list of Tried
        ``tries`` itself where any candidate is valid; else the same tries, their
        ``contact_oblique`` verdicts made ``valid``.
    """
    valid, oblique = VERDICTS.index("valid"), VERDICTS.index("contact_oblique")
    if any((t.proposed.verdict == valid).any() for t in tries):
        return tries
    return [dataclasses.replace(t, proposed=dataclasses.replace(
        t.proposed, verdict=np.where(t.proposed.verdict == oblique, valid, t.proposed.verdict)))
        for t in tries]


def nearest(centres_px: np.ndarray, centre_px: tuple[float, float], count: int
            ) -> np.ndarray:
    """Indices of the (at most) ``count`` of the ``(n, 2)`` centres nearest ``centre_px``,
    nearest first (ties in their order).

    Parameters
    ----------
    centres_px : (n, 2) float array, pixels ``(x, y)``
        The rectangles' centres.
    centre_px : (x, y) floats, pixels
        The point they are measured from (an object's centroid).
    count : int
        The most indices wanted.

    Returns
    -------
    (min(n, count),) int64 array
        Indices into ``centres_px``, nearest first; a stable sort keeps ties in their order.
    """
    return np.argsort(np.hypot(centres_px[:, 0] - centre_px[0],
                               centres_px[:, 1] - centre_px[1]), kind="stable")[:count]


def with_verdict(parts: list[Tried], name: str) -> tuple[np.ndarray, np.ndarray]:
    """The ``(n, 2)`` centres and ``(n,)`` angles of the rectangles of ``parts`` whose
    verdict is ``name``.

    Returns
    -------
    centres_px : (n, 2) float array, pixels ``(x, y)``
        Their centres, in the order of ``parts`` (empty where none has the verdict).
    angles_rad : (n,) float array, radians
        Their closing axes' angles.
    """
    code = VERDICTS.index(name)
    hit = [p.proposed.verdict == code for p in parts]
    return (np.concatenate([p.proposed.centres[h] for p, h in zip(parts, hit, strict=True)]
                           + [np.zeros((0, 2))]),
            np.concatenate([p.proposed.angles[h] for p, h in zip(parts, hit, strict=True)]
                           + [np.zeros(0)]))
