"""What the search's later tries take from the earlier ones, where no rectangle of an object
holds: the centres nearest the centroid (:func:`nearest`), the rectangles of one verdict
(:func:`with_verdict`: those whose palm or fingers met something, to slide or to pre-shape
narrower), and the last rule, oblique contacts as valid (:func:`oblique_as_valid`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from skelgrasp.candidates import Tried
from skelgrasp.types import VERDICTS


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
