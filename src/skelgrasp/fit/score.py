"""The grasp score: the contacts, the depth the fingers reach, the distance to the centroid
and the object's height (:data:`SCORE_WEIGHTS`), one score across the frame's objects."""

from __future__ import annotations

import math

import numpy as np

from skelgrasp.fit.fingers import FingerFit

SCORE_WEIGHTS = {"contact": 0.2, "depth": 0.2, "centre": 0.4, "height": 0.2}
"""The grasp score (0 to 1): how far the worse contact's normal is inside the friction cone
(1 on a vertical wall, 0 at the cone's edge), how deep the fingers go as a share of the
depth they aim for (free surroundings, more surface held; a low object's whole height is a
shallow grip), how near the centroid the grasp is (1 on it, 0 a quarter stroke away) and
how high the object's top stands, as a share of the frame's highest object (what lies on
top of a pile is free to lift). Nearness weighs most within an object, to stay near the
paper's order, which the simulator favours (docs/grip_fit.md); the height is the same for
every grasp of an object, so it orders objects, not the grasps on one."""


def grasp_scores(fit: FingerFit, distance_m: np.ndarray, *, height_share: float,
                 friction_coefficient: float, max_opening_m: float) -> np.ndarray:
    """The score of each of ``n`` candidates (:data:`SCORE_WEIGHTS`), 0 to 1.

    Parameters
    ----------
    fit
        The jaws fitted to the candidates.
    distance_m
        ``(n,)`` metres from the jaws' centre to the object's centroid.
    height_share
        The object's top as a share of the frame's highest object's (0 to 1).
    friction_coefficient
        The contacts' friction cone, as its tangent.
    max_opening_m
        The gripper's stroke, metres.
    """
    contact = np.clip(1 - fit.contact_angle_rad / math.atan(friction_coefficient), 0.0, 1.0)
    return (SCORE_WEIGHTS["contact"] * contact + SCORE_WEIGHTS["depth"] * fit.depth_share
            + SCORE_WEIGHTS["centre"] * centre_score(distance_m, max_opening_m=max_opening_m)
            + SCORE_WEIGHTS["height"] * float(np.clip(height_share, 0.0, 1.0)))


def centre_score(distance_m: np.ndarray, *, max_opening_m: float) -> np.ndarray:
    """1 on the centroid, falling linearly to 0 a quarter stroke away (the paper's
    preference: in its order, nearer is always first); ``distance_m`` and
    ``max_opening_m`` in metres, the result the shape of ``distance_m``.

    Returns
    -------
    float array
        In [0, 1].
    """
    return np.clip(1 - np.asarray(distance_m) / (0.25 * max_opening_m), 0.0, 1.0)
