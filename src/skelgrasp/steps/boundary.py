"""Step 1a: boundary points of the point cloud (paper eqs. 1-4)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import cv2
import numpy as np
from scipy.spatial import cKDTree

from skelgrasp.config import DetectorConfig
from skelgrasp.morphology import ellipse
from skelgrasp.steps import _boundary


def window_cells(points: np.ndarray, *, radius_m: float, focal_px: float, stride: int
                 ) -> np.ndarray:
    """Per point, the half-size in grid cells of the image window that holds its neighbours.

    For p at depth z_p, seen at tan(theta_p) = |(x_p, y_p)| / z_p off the optical axis,
    any n with |n - p| <= r projects within f r sqrt(1 + tan^2 theta_p) / (z_p - r) pixels
    of p (|d(xy/z)| = |dxy - (xy_p/z_p) dz| / z_n, Cauchy-Schwarz, z_n >= z_p - r):
    searching that window on the organised grid finds the same neighbourhoods as a k-d
    tree radius search. ``h x w`` int, 0 where the point is missing.

    Parameters
    ----------
    points : (h, w, 3) float array, metres
        The organised cloud, camera frame (NaN where unknown).
    radius_m : float, metres
        The neighbourhood sphere's radius r.
    focal_px : float, pixels
        The camera's mean focal length f.
    stride : int, pixels
        The grid's step in the image (image pixels per grid cell).
    """
    return _boundary.window_cells(points, radius_m * focal_px, radius_m, stride)


def judged(points: np.ndarray, pixels: np.ndarray, *, image_shape: tuple[int, int],
           radius_m: float, focal_px: float) -> np.ndarray:
    """``h x w`` bool: points whose neighbourhood sphere lies wholly inside the image.

    A sphere cut by the image border looks one-sided like a real edge; such points cannot
    be judged and are never boundary points (the same rule in every implementation).

    Parameters
    ----------
    points : (h, w, 3) float array, metres
        The organised cloud, camera frame (NaN where unknown).
    pixels : (h, w, 2) int array, pixels
        Each grid cell's image pixel ``(x, y)``.
    image_shape : (H, W) ints, pixels
        The image's size.
    radius_m : float, metres
        The neighbourhood sphere's radius.
    focal_px : float, pixels
        The camera's mean focal length.
    """
    height, width = image_shape
    return _boundary.judged(points, pixels, radius_m * focal_px, radius_m, height, width)


def boundary_score(points: np.ndarray, *, cells: int, radius_m: float = 0.02,
                   min_neighbors: int = 5, candidates: np.ndarray | None = None) -> np.ndarray:
    """The boundary score s(p) of every point of an organised cloud (paper eqs. 1-4).

    ``points`` is ``h x w x 3`` (metres, NaN = missing). For each point p with the
    neighbours n_j inside the sphere of radius ``radius_m`` (searched in the grid window of
    half-size ``cells``), d_j = (n_j - p)/|n_j - p|, R = sum_j d_j and
    s(p) = mean_j (R/|R| . d_j) = |R|/k. Interior points score near 0, points on an edge
    near 2/pi. Points with fewer than ``min_neighbors`` neighbours score 0. When
    ``candidates`` (``h x w`` bool) is given, only those points are scored, the others 0.
    Returns ``h x w`` float64.

    Parameters
    ----------
    points : (h, w, 3) float array, metres
        The organised cloud, camera frame (NaN where unknown).
    cells : int, grid cells
        The search window's half-size (:func:`window_cells`).
    radius_m : float, metres
        The sphere's radius r_s.
    min_neighbors : int
        The fewest neighbours a scored point needs.
    candidates : (h, w) bool array, optional
        The points to score; None: every point with depth.
    """
    h, w, _ = points.shape
    score = np.zeros((h, w))
    rows, cols = np.nonzero(np.isfinite(points[..., 2]) if candidates is None else candidates)
    if rows.size == 0:
        return score
    score[rows, cols] = _scores(_planes(points, cells), rows, cols, cells=cells, pad=cells,
                                radius_m=radius_m, min_neighbors=min_neighbors)
    return score


def _planes(points: np.ndarray, pad: int) -> tuple[np.ndarray, int]:
    """The cloud's coordinates as flat float32 planes (``3 x n``) with a border ``pad``
    points wide, and their width.

    Missing points sit far away instead of at NaN: never inside a sphere, no NaN checks.
    One flat array per coordinate: gathers and arithmetic on contiguous planes are cheaper
    than on interleaved x, y, z."""
    return _boundary.planes(points, pad), points.shape[1] + 2 * pad


def _scores(planes: tuple[np.ndarray, int], rows: np.ndarray, cols: np.ndarray, *,
            cells: int, pad: int, radius_m: float, min_neighbors: int) -> np.ndarray:
    """:func:`boundary_score` of the points at ``rows``, ``cols``, in windows of half-size
    ``cells``, on the cloud's :func:`_planes` (bordered by ``pad``, at least ``cells``)."""
    planes, width = planes
    disc_rows, disc_cols = _window_disc(cells)
    offsets = disc_rows * width + disc_cols
    base = (rows + pad) * width + cols + pad
    # (The radius squared in float32, as NumPy compares float32 with a float32 scalar.)
    return _boundary.scores(planes, base, offsets, np.float32(radius_m * radius_m),
                            min_neighbors, width)


@lru_cache(maxsize=16)
def _window_disc(cells: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows and columns, from its centre, of a window's disc of radius ``cells``
    without the centre, row by row (made once per radius: frames share a few)."""
    dy, dx = np.mgrid[-cells:cells + 1, -cells:cells + 1]
    keep = (dy * dy + dx * dx <= cells * cells) & ((dy != 0) | (dx != 0))
    rows, cols = dy[keep], dx[keep]
    rows.flags.writeable = cols.flags.writeable = False
    return rows, cols


def discontinuities(points: np.ndarray, *, cells: int, radius_m: float) -> np.ndarray:
    """``h x w`` bool: points near a depth step or a patch of missing depth.

    Elsewhere the neighbourhood is a full patch of one smooth surface, symmetric about the
    point, and the score of eq. 4 stays far below any useful threshold, so the boundary step
    scores only these points. A disc cut by a straight edge at 0.32 of its radius from its
    centre scores 0.35 (:func:`straight_edge_score`), so a window of ``cells`` = 0.42 of
    the sphere's radius (laterally; :func:`edge_window_fraction` for other thresholds)
    finds every point that can pass t_h = 0.35. A step is a depth range
    over the window of more than a quarter of the sphere radius, measured on the 3 x 3 mean
    so that sensor noise alone (a few mm at 1 m) does not count. Missing depth anywhere in
    the window counts: a curved rim's missing side can fill less of the window than a
    straight edge's, and a share threshold misses points that pass t_h beside it.

    Parameters
    ----------
    points : (h, w, 3) float array, metres
        The organised cloud, camera frame (NaN where unknown).
    cells : int, grid cells
        The window's half-size (a share of the sphere's radius in cells).
    radius_m : float, metres
        The sphere's radius r_s (the step is a quarter of it).
    """
    valid, filled, weight_in = _boundary.depth_planes(points)
    kernel = ellipse(2 * cells + 1)
    weight = cv2.blur(weight_in, (3, 3), borderType=cv2.BORDER_REPLICATE)
    sums = cv2.blur(filled, (3, 3), borderType=cv2.BORDER_REPLICATE)
    # Missing cells must not widen the range: they are set to a neighbour's level.
    high_in, low_in = _boundary.levels(sums, weight)
    high = cv2.dilate(high_in, kernel, borderType=cv2.BORDER_REPLICATE)
    low = cv2.erode(low_in, kernel, borderType=cv2.BORDER_REPLICATE)
    missing = cv2.dilate((~valid).view(np.uint8), kernel, borderType=cv2.BORDER_REPLICATE)
    # (The step in float32, as NumPy compares a float32 array with a Python float.)
    return _boundary.stepped(valid.view(np.uint8), high, low, missing,
                             np.float32(0.25 * radius_m))


EDGE_MARGIN = 0.1
"""How much farther than a straight edge's reach (:func:`edge_window_fraction`, a share of
the sphere's radius) the prefilter looks: a real rim is curved and sampled."""


def straight_edge_score(distance: float) -> float:
    """The score (eq. 4) of a point whose neighbourhood is a uniform disc cut by a straight
    edge at ``distance`` (a share of the radius, in [0, 1]) from the point: 2/pi on the
    edge, 0 a radius away. The resultant is what the missing cap takes off, ``sin(phi) -
    d^2 ln((1 + sin(phi)) / d)`` with ``phi = acos(d)``, over the disc's remaining area.

    Returns
    -------
    float
        s in [0, 2/pi], falling monotonically with ``distance``.
    """
    if distance <= 0:
        return 2 / math.pi
    if distance >= 1:
        return 0.0
    phi = math.acos(distance)
    resultant = math.sin(phi) - distance ** 2 * math.log((1 + math.sin(phi)) / distance)
    return resultant / (math.pi - (phi - distance * math.sin(phi)))


@lru_cache(maxsize=16)
def edge_reach(threshold: float) -> float:
    """The distance from a straight edge (a share of the sphere's radius) at which the
    score falls to the threshold t_h (it falls monotonically): 0.32 for the paper's 0.35,
    0 above 2/pi. Found by bisection once per threshold (every frame asks).

    Returns
    -------
    float
        The distance as a share of the radius, in [0, 1] (to 2**-50 of it).
    """
    if threshold >= 2 / math.pi:
        return 0.0
    low, high = 0.0, 1.0
    for _ in range(50):
        middle = 0.5 * (low + high)
        if straight_edge_score(middle) > threshold:
            low = middle
        else:
            high = middle
    return high


def edge_window_fraction(threshold: float) -> float:
    """The prefilter's window (a share of the sphere's radius) for t_h: the edge's reach
    (:func:`edge_reach`) plus :data:`EDGE_MARGIN`; 0.42 for the paper's 0.35.

    Returns
    -------
    float
        The window's half-size as a share of the sphere's radius, at most 1.
    """
    return min(1.0, edge_reach(threshold) + EDGE_MARGIN)


def boundary_score_kdtree(points: np.ndarray, *, radius_m: float = 0.02,
                          min_neighbors: int = 5, chunk: int = 4096) -> np.ndarray:
    """The same score as :func:`boundary_score`, with the paper's k-d tree radius search.

    Straightforward and slow (every point, every neighbour); kept as the reference the
    grid search is checked and benchmarked against. Returns ``h x w`` float64.

    Parameters
    ----------
    points : (h, w, 3) float array, metres
        The organised cloud, camera frame (NaN where unknown).
    radius_m : float, metres
        The sphere's radius r_s.
    min_neighbors : int
        The fewest neighbours a scored point needs.
    chunk : int
        Points queried at once (memory, not results).
    """
    h, w, _ = points.shape
    score = np.zeros(h * w)
    flat = points.reshape(-1, 3)
    index = np.flatnonzero(np.isfinite(flat[:, 2]))
    cloud = flat[index]
    tree = cKDTree(cloud)
    for start in range(0, len(cloud), chunk):
        query = cloud[start:start + chunk]
        lists = tree.query_ball_point(query, radius_m)
        lengths = np.fromiter((len(n) for n in lists), dtype=np.int64, count=len(lists))
        neighbours = np.concatenate([np.asarray(n, dtype=np.int64) for n in lists])
        owner = np.repeat(np.arange(len(query)), lengths)
        d = cloud[neighbours] - query[owner]
        dist = np.sqrt(np.einsum("ij,ij->i", d, d))
        keep = dist > 0
        unit = d[keep] / dist[keep, None]
        owner = owner[keep]
        resultant = np.stack([np.bincount(owner, unit[:, i], len(query)) for i in range(3)],
                             axis=1)
        count = np.bincount(owner, minlength=len(query))
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.linalg.norm(resultant, axis=1) / count
        score[index[start:start + chunk]] = np.where(count >= min_neighbors, s, 0.0)
    return score.reshape(h, w)


def _size_groups(cells: np.ndarray, candidates: np.ndarray
                 ) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """The ``candidates`` grouped by their window size in ``cells``, smallest first: each
    size with its points' rows and columns in row order."""
    sizes, starts, rows, cols = _boundary.size_groups(cells, candidates.view(np.uint8))
    return [(int(sizes[k]), rows[starts[k]:starts[k + 1]], cols[starts[k]:starts[k + 1]])
            for k in range(len(sizes))]


@dataclass(frozen=True)
class BoundaryParams:
    """How the boundary points are found: the :class:`~skelgrasp.config.DetectorConfig`
    fields of these names (:meth:`from_config`)."""

    stride_px: int
    """The organised cloud's grid step, pixels."""
    radius_m: float
    """The neighbourhood sphere's radius r_s."""
    threshold: float
    """t_h: a point scoring above it is a boundary point."""
    min_neighbors: int
    """Below this many neighbours a point scores 0."""
    neighbour_search: Literal["grid", "kdtree"]
    """``grid``: each point's image window of :func:`window_cells`, scoring only the
    points near a depth step; ``kdtree``: the paper's."""

    @classmethod
    def from_config(cls, config: DetectorConfig, **fields: object) -> BoundaryParams:
        """The config's fields of these names, ``fields`` in place of some."""
        values = {f.name: getattr(config, f.name) for f in dataclasses.fields(cls)}
        return cls(**{**values, **fields})


def boundary_points(points: np.ndarray, pixels: np.ndarray, *, image_shape: tuple[int, int],
                    focal_px: float, params: BoundaryParams, within: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Boundary points of an organised cloud: s(p) > t_h (paper eq. 4 and Parameters i).

    Parameters
    ----------
    points, pixels
        ``h x w x 3`` metres (NaN missing) and ``h x w x 2`` pixels ``(x, y)``:
        :func:`skelgrasp.cloud.organised_cloud` with grid step ``params.stride_px``.
    image_shape
        The image's ``(height, width)``, pixels.
    focal_px
        The camera's focal length, pixels.
    params
        The stride, r_s, t_h, the least neighbours and the neighbour search.
    within
        ``h x w`` bool: the boundary points are limited to those it marks; the others are
        not scored (their neighbours still count). None: everywhere.

    Returns
    -------
    The score (``h x w`` float) and the boundary mask (``h x w`` bool).
    """
    radius_m, threshold, stride = params.radius_m, params.threshold, params.stride_px
    min_neighbors = params.min_neighbors
    z = points[..., 2]
    if not np.isfinite(z).any():
        empty = np.zeros(z.shape)
        return empty, empty.astype(bool)
    inside = judged(points, pixels, image_shape=image_shape, radius_m=radius_m,
                    focal_px=focal_px)
    if within is not None:
        inside &= within
    if params.neighbour_search == "kdtree":
        score = boundary_score_kdtree(points, radius_m=radius_m, min_neighbors=min_neighbors)
    else:
        cells = window_cells(points, radius_m=radius_m, focal_px=focal_px, stride=stride)
        # The window beyond which no point scores t_h, at the nearest point's depth.
        reach_m = edge_window_fraction(threshold) * radius_m
        # (fmin skips the NaN of missing points, at a fraction of nanmin's cost.)
        near = max(1, math.ceil(reach_m * focal_px / (float(np.fmin.reduce(z, axis=None))
                                                        * stride)))
        candidates = discontinuities(points, cells=near, radius_m=radius_m) & inside
        score = np.zeros(z.shape)
        # Points in groups of equal window size: nearer points need larger windows. The
        # planes are bordered once, for the largest.
        groups = _size_groups(cells, candidates)
        if groups:
            pad = groups[-1][0]
            planes = _planes(points, pad)
            for size, rows, cols in groups:
                score[rows, cols] = _scores(planes, rows, cols, cells=size, pad=pad,
                                            radius_m=radius_m, min_neighbors=min_neighbors)
    score = np.where(inside, score, 0.0)
    return score, score > threshold
