"""The support surface (table, bin floor) of a frame: a robust plane fit to its points.

No light library fits a plane robustly in a millisecond (Open3D's ``segment_plane`` would
add a several-hundred-megabyte dependency to a NumPy/SciPy/OpenCV core; scikit-learn's
RANSAC regresses z on x and y, which fails for planes seen edge-on), so this module holds a
vectorised RANSAC with a least-squares refinement.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from skelgrasp import compiled
from skelgrasp.types import SupportPlane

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
    # One row per coordinate: the compiled count runs along contiguous rows in SIMD lanes.
    planes = np.ascontiguousarray(sample.T, dtype=np.float32)
    triples = _triples(len(sample), iterations)
    # Every hypothesis's plane at once (row by row, the same numbers as batch by batch);
    # only their scoring goes in batches, to stop early.
    normals, offsets, good = (_hypotheses_loop if compiled.enabled() else _hypotheses)(
        sample, triples)
    n32, o32 = normals.astype(np.float32), offsets.astype(np.float32)
    count = _counts_loop if compiled.enabled() else _counts
    best_score, best_plane = 0, None
    # Hypotheses in batches, stopping once the best one's score share w makes a better
    # one unlikely: P(no all-inlier triple in k tries) = (1 - w^3)^k below CONFIDENCE.
    for start in range(0, iterations, BATCH):
        batch = start + np.flatnonzero(good[start:start + BATCH])
        if batch.size:
            inliers, behind = count(planes, n32[batch], o32[batch], np.float32(tolerance_m),
                                    np.float32(behind_m))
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
    within = _within_loop if compiled.enabled() else _within
    for _ in range(2):
        near = within(fit, fit @ normal, offset, tolerance_m)
        if len(near) < 3:
            return None
        normal, offset = _refine(near)
    return normal, offset


def _hypotheses(sample: np.ndarray, triples: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plane through each triple of the ``(n, 3)`` sample points: unit normals toward the
    camera (the origin on their positive side), offsets, and whether the triple spans a
    plane at all (the others' normals are NaN or meaningless, never scored)."""
    a, b, c = (sample[triples[:, k]] for k in range(3))
    u, v = b - a, c - a
    normals = np.stack([u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1],
                        u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
                        u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]], axis=1)
    norms = np.sqrt(normals[:, 0] ** 2 + normals[:, 1] ** 2 + normals[:, 2] ** 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        normals = normals / norms[:, None]
    offsets = -(normals[:, 0] * a[:, 0] + normals[:, 1] * a[:, 1] + normals[:, 2] * a[:, 2])
    flip = np.where(offsets < 0, -1.0, 1.0)
    return normals * flip[:, None], offsets * flip, norms > 1e-9


@compiled.kernel
def _hypotheses_loop(sample: np.ndarray, triples: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_hypotheses` one triple at a time (:mod:`skelgrasp.compiled`)."""
    k = triples.shape[0]
    normals = np.empty((k, 3))
    offsets = np.empty(k)
    good = np.empty(k, dtype=np.bool_)
    for i in range(k):
        a, b, c = sample[triples[i, 0]], sample[triples[i, 1]], sample[triples[i, 2]]
        u0, u1, u2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        v0, v1, v2 = c[0] - a[0], c[1] - a[1], c[2] - a[2]
        n0, n1, n2 = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0
        norm = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        good[i] = norm > 1e-9
        n0, n1, n2 = n0 / norm, n1 / norm, n2 / norm
        offset = -(n0 * a[0] + n1 * a[1] + n2 * a[2])
        if offset < 0:
            n0, n1, n2, offset = -n0, -n1, -n2, -offset
        normals[i, 0], normals[i, 1], normals[i, 2], offsets[i] = n0, n1, n2, offset
    return normals, offsets, good


def _counts(planes: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
            tolerance_m: np.float32, behind_m: np.float32) -> tuple[np.ndarray, np.ndarray]:
    """Per plane (``normals`` and ``offsets``, float32), how many of the points (``planes``:
    ``(3, n)``, a row per coordinate) lie within ``tolerance_m`` of it, and how many lie
    behind that band by up to ``behind_m``."""
    # Three broadcasts in float32 beat a small matrix product through BLAS here.
    heights = (planes[0, :, None] * normals[:, 0] + planes[1, :, None] * normals[:, 1]
               + planes[2, :, None] * normals[:, 2] + offsets)
    behind = (heights < -tolerance_m) & (heights >= -tolerance_m - behind_m)
    return (np.count_nonzero(np.abs(heights) <= tolerance_m, axis=0),
            np.count_nonzero(behind, axis=0))


@compiled.kernel
def _counts_loop(planes: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                 tolerance_m: np.float32, behind_m: np.float32
                 ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_counts` one plane at a time (:mod:`skelgrasp.compiled`), its points' heights
    in the same float32 operations (the counts are the same in any order)."""
    x, y, z = planes[0], planes[1], planes[2]
    deepest = -tolerance_m - behind_m
    inliers = np.zeros(normals.shape[0], dtype=np.int64)
    behind = np.zeros(normals.shape[0], dtype=np.int64)
    for k in range(normals.shape[0]):
        a, b, c, d = normals[k, 0], normals[k, 1], normals[k, 2], offsets[k]
        near = 0
        far = 0
        for i in range(x.shape[0]):
            h = x[i] * a + y[i] * b + z[i] * c + d
            if abs(h) <= tolerance_m:
                near += 1
            elif deepest <= h < -tolerance_m:
                far += 1
        inliers[k] = near
        behind[k] = far
    return inliers, behind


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
    compiled loop cannot match bit for bit, and a plane that moves by a rounding error moves
    every simulated run after it.)"""
    centre = np.full(len(points), 1.0 / len(points)) @ points
    centred = (_centred_loop if compiled.enabled() else np.subtract)(points, centre)
    _, vectors = np.linalg.eigh(centred.T @ centred)
    normal = vectors[:, 0]
    offset = -float(normal @ centre)
    if offset < 0:
        normal, offset = -normal, -offset
    return normal, offset


def _within(points: np.ndarray, products: np.ndarray, offset: float, tolerance_m: float
            ) -> np.ndarray:
    """The ``(n, 3)`` points within ``tolerance_m`` of the plane, given their ``products``
    with its normal (through BLAS, which the compiled twin cannot match) and its offset."""
    return points[np.abs(products + offset) <= tolerance_m]


@compiled.kernel
def _within_loop(points: np.ndarray, products: np.ndarray, offset: float, tolerance_m: float
                 ) -> np.ndarray:
    """:func:`_within` one point at a time (:mod:`skelgrasp.compiled`; NumPy's boolean
    indexing of rows costs a few times more than the plane's products)."""
    keep = np.empty(products.shape[0], dtype=np.bool_)
    count = 0
    for i in range(products.shape[0]):
        keep[i] = abs(products[i] + offset) <= tolerance_m
        count += keep[i]
    out = np.empty((count, 3))
    k = 0
    for i in range(products.shape[0]):
        if keep[i]:
            out[k, 0], out[k, 1], out[k, 2] = points[i, 0], points[i, 1], points[i, 2]
            k += 1
    return out


@compiled.kernel
def _centred_loop(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """``points - centre`` for ``(n, 3)`` points, one point at a time
    (:mod:`skelgrasp.compiled`: NumPy broadcasts a row of three slowly)."""
    out = np.empty((points.shape[0], 3))
    for i in range(points.shape[0]):
        for k in range(3):
            out[i, k] = points[i, k] - centre[k]
    return out
