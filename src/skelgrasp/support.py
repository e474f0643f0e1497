"""The support surface (table, bin floor) of a frame: a robust plane fit to its points.

No light library fits a plane robustly in a millisecond (Open3D's ``segment_plane`` would
add a several-hundred-megabyte dependency to a NumPy/SciPy/OpenCV core; scikit-learn's
RANSAC regresses z on x and y, which fails for planes seen edge-on), so this module holds a
vectorised RANSAC with a least-squares refinement.
"""

from __future__ import annotations

import numpy as np

from skelgrasp.types import SupportPlane

SEED = 0
"""The hypotheses' seed: the same frame always gives the same plane."""

BELOW_WEIGHT = 2.0
"""Score penalty per point below a hypothesis, relative to one inlier (see :func:`fit_support`)."""


def fit_support(points: np.ndarray, *, tolerance_m: float, iterations: int,
                max_points: int = 3000) -> tuple[SupportPlane, np.ndarray] | None:
    """The support plane of ``(n, 3)`` camera-frame points (metres, finite), or None.

    Each of ``iterations`` hypotheses is the plane through 3 random points (oriented toward
    the camera). A plane's score is its inliers (within ``tolerance_m``) less
    :data:`BELOW_WEIGHT` times the points more than three tolerances below it: objects rest
    *on* the support, so almost nothing is seen behind it, while a wall, the side of a box
    or a tote's near rim has the floor behind it. The best hypothesis is refined by a total
    least-squares fit to its inliers, twice. Scored on at most ``max_points`` points taken
    evenly, so the cost does not grow with the image.

    Returns the plane and the ``(n,)`` bool inlier mask of all ``points``, or None when the
    points hold no plane (fewer than 3 points, or a best plane with under 10 % of them).
    """
    points = np.asarray(points, dtype=float)
    if len(points) < 3:
        return None
    step = max(1, len(points) // max_points)
    sample = points[::step]
    rng = np.random.default_rng(SEED)
    triples = rng.integers(0, len(sample), size=(iterations, 3))
    a, b, c = sample[triples[:, 0]], sample[triples[:, 1]], sample[triples[:, 2]]
    normals = np.cross(b - a, c - a)
    norms = np.linalg.norm(normals, axis=1)
    good = norms > 1e-9
    if not good.any():
        return None
    normals = normals[good] / norms[good, None]
    offsets = -np.einsum("ij,ij->i", normals, a[good])
    # Toward the camera: the camera (the origin) lies on the positive side.
    flip = np.where(offsets < 0, -1.0, 1.0)
    normals, offsets = normals * flip[:, None], offsets * flip
    heights = sample @ normals.T + offsets
    inliers = (np.abs(heights) <= tolerance_m).sum(axis=0)
    below = (heights < -3 * tolerance_m).sum(axis=0)
    best = int(np.argmax(inliers - BELOW_WEIGHT * below))
    normal, offset = normals[best], offsets[best]
    for _ in range(2):
        near = np.abs(points @ normal + offset) <= tolerance_m
        if near.sum() < 3:
            return None
        normal, offset = _refine(points[near])
    plane = SupportPlane.from_coefficients(*normal, offset)
    near = np.abs(plane.height_m(points)) <= tolerance_m
    if near.sum() < 0.1 * len(points):
        return None
    return plane, near


def _refine(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Total least-squares plane of the points: the normal is the smallest singular vector."""
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    normal = vt[-1]
    offset = -float(normal @ centre)
    if offset < 0:
        normal, offset = -normal, -offset
    return normal, offset
