"""The support surface (table, bin floor) of a frame: a robust plane fit to its points.

No light library fits a plane robustly in a millisecond (Open3D's ``segment_plane`` would
add a several-hundred-megabyte dependency to a NumPy/SciPy/OpenCV core; scikit-learn's
RANSAC regresses z on x and y, which fails for planes seen edge-on), so this module holds a
vectorised RANSAC with a least-squares refinement.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from skelgrasp.types import SupportPlane
from skelgrasp.view import _support

SEED = 0
"""The hypotheses' seed: the same frame always gives the same plane."""

BATCH = 25
"""Hypotheses scored at once."""

CONFIDENCE = 0.999
"""Stop when a better plane than the best so far is this unlikely to be missed."""

MIN_INLIER_SHARE = 0.05
"""The support holds at least this share of a frame's points. (A full bin shows its floor
only between the items and at the walls' feet: a tenth of the frame in the shared dense
tote.)"""


def fit_support(points: np.ndarray, *, tolerance_m: float, iterations: int,
                behind_m: float, max_points: int = 1000
                ) -> tuple[SupportPlane, np.ndarray] | None:
    """The support plane of ``(n, 3)`` camera-frame points (metres, finite), or None.

    The support is the surface with (almost) nothing behind it, not the largest plane: the
    top of a flat package lying on a pile is a large plane with the bin's floor behind it.
    Each of at most ``iterations`` hypotheses is the plane through 3 random points (oriented
    toward the camera), scored by its inliers (within ``tolerance_m``) less the points
    behind it (farther from the camera than its inlier band, by up to ``behind_m``). The
    best one wins, and the search stops early when its score share makes a better one
    unlikely (:data:`CONFIDENCE`). Points deeper than ``behind_m`` behind a plane do not
    count against it: beyond a table's edge the room's floor is, a surface of its own, while
    a pile or a bin is never that deep. The best hypothesis is refined by a total
    least-squares fit to its inliers, twice. Scored on at most ``max_points`` points taken
    evenly, so the cost does not grow with the image.

    Parameters
    ----------
    points
        ``(n, 3)`` camera-frame points, metres.
    tolerance_m
        The inlier distance: the sensor's noise on the support and a little more.
    iterations
        The most hypotheses tried.
    behind_m
        How far behind a hypothesis points count against it (the deepest pile or bin).
    max_points
        The most points a hypothesis is scored on.

    Returns
    -------
    The plane (``source="fitted"``) and the ``(n,)`` bool inlier mask of all ``points``, or
    None when the points hold no plane (fewer than 3 points, or a best plane with under
    :data:`MIN_INLIER_SHARE` of them).
    """
    points = np.asarray(points, dtype=float)
    if len(points) < 3:
        return None
    best = _best_hypothesis(points[::max(1, len(points) // max_points)], iterations=iterations,
                            tolerance_m=tolerance_m, behind_m=behind_m)
    if best is None:
        return None
    # The refinement needs far fewer points than the frame holds.
    refined = _refined(points[:: max(1, len(points) // (8 * max_points))], *best,
                       tolerance_m=tolerance_m)
    if refined is None:
        return None
    plane = SupportPlane.from_coefficients(*refined[0], refined[1], source="fitted")
    near = np.abs(plane.height_m(points)) <= tolerance_m
    if near.sum() < MIN_INLIER_SHARE * len(points):
        return None
    return plane, near


def _best_hypothesis(sample: np.ndarray, *, iterations: int, tolerance_m: float,
                     behind_m: float) -> tuple[np.ndarray, float] | None:
    """:func:`fit_support`'s best hypothesis for the ``(n, 3)`` ``sample`` points: its unit
    normal and offset, or None when none scores above 0."""
    # One row per coordinate: the count runs along contiguous rows in SIMD lanes.
    planes = np.ascontiguousarray(sample.T, dtype=np.float32)
    triples = _triples(len(sample), iterations)
    # Every hypothesis's plane at once (row by row, the same numbers as batch by batch);
    # only their scoring goes in batches, to stop early.
    normals, offsets, good = _support.hypotheses(sample, triples)
    n32, o32 = normals.astype(np.float32), offsets.astype(np.float32)
    best_score, best_plane = 0, None
    # Hypotheses in batches, stopping once the best one's score share w makes a better
    # one unlikely: P(no all-inlier triple in k tries) = (1 - w^3)^k below CONFIDENCE.
    for start in range(0, iterations, BATCH):
        batch = start + np.flatnonzero(good[start:start + BATCH])
        if batch.size:
            inliers, behind = _support.counts(planes, n32[batch], o32[batch],
                                              np.float32(tolerance_m), np.float32(behind_m))
            scores = inliers - behind
            k = int(np.argmax(scores))
            if scores[k] > best_score:
                best_score = int(scores[k])
                best_plane = (normals[batch[k]], offsets[batch[k]])
        share = best_score / len(sample)
        tried = start + BATCH
        if share > 0 and (1 - share ** 3) ** tried < 1 - CONFIDENCE:
            break
    return best_plane


def _refined(fit: np.ndarray, normal: np.ndarray, offset: float, *, tolerance_m: float
             ) -> tuple[np.ndarray, float] | None:
    """The plane ``normal``, ``offset`` refined twice by a total least-squares fit to its
    inliers among the ``(n, 3)`` points ``fit``; None when fewer than 3 are left."""
    for _ in range(2):
        # (The products through BLAS, which a kernel cannot match bit for bit.)
        near = _support.within(fit, fit @ normal, offset, tolerance_m)
        if len(near) < 3:
            return None
        normal, offset = _refine(near)
    return normal, offset


@lru_cache(maxsize=8)
def _triples(n: int, iterations: int) -> np.ndarray:
    """The hypotheses' point triples for ``n`` points: the same for every frame of that
    size (:data:`SEED`), drawn once (a generator costs a tenth of a millisecond)."""
    triples = np.random.default_rng(SEED).integers(0, n, size=(iterations, 3))
    triples.flags.writeable = False
    return triples


def _refine(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Total least-squares plane of the points: the normal is the eigenvector of the
    smallest eigenvalue of their scatter matrix (the smallest singular vector of the centred
    points, at a fraction of an SVD's cost). (Its products run through BLAS, which a
    kernel cannot match bit for bit, and a plane that moves by a rounding error moves
    every simulated run after it.)"""
    centre = np.full(len(points), 1.0 / len(points)) @ points
    centred = _support.centred(points, centre)
    _, vectors = np.linalg.eigh(centred.T @ centred)
    normal = vectors[:, 0]
    offset = -float(normal @ centre)
    if offset < 0:
        normal, offset = -normal, -offset
    return normal, offset
