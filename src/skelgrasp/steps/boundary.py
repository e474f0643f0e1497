"""Step 1a: boundary points of the point cloud (paper eqs. 1-4)."""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Literal

import cv2
import numpy as np
from scipy.spatial import cKDTree

from skelgrasp import compiled
from skelgrasp.morphology import ellipse


def window_cells(points: np.ndarray, *, radius_m: float, focal_px: float, stride: int
                 ) -> np.ndarray:
    """Per point, the half-size in grid cells of the image window that holds its neighbours.

    For p at depth z_p, seen at tan(theta_p) = |(x_p, y_p)| / z_p off the optical axis,
    any n with |n - p| <= r projects within f r sqrt(1 + tan^2 theta_p) / (z_p - r) pixels
    of p (|d(xy/z)| = |dxy - (xy_p/z_p) dz| / z_n, Cauchy-Schwarz, z_n >= z_p - r):
    searching that window on the organised grid finds the same neighbourhoods as a k-d
    tree radius search. ``h x w`` int, 0 where the point is missing.
    """
    if compiled.enabled():
        return _window_cells_loop(points, radius_m * focal_px, radius_m, stride)
    z = points[..., 2]
    ok = np.isfinite(z)
    safe_z = np.where(ok, z, 1.0)
    tan2 = (np.where(ok, points[..., 0], 0.0) ** 2 + np.where(ok, points[..., 1], 0.0) ** 2
            ) / safe_z**2
    nearest = np.maximum(safe_z - radius_m, 0.25 * safe_z)
    reach = radius_m * focal_px * np.sqrt(1.0 + tan2) / (nearest * stride)
    return np.where(ok, np.maximum(np.ceil(reach), 1), 0).astype(np.int64)


@compiled.kernel
def _window_cells_loop(points: np.ndarray, reach_px: float, radius_m: float, stride: int
                       ) -> np.ndarray:
    """:func:`window_cells` one point at a time (:mod:`skelgrasp.compiled`; ``reach_px`` is
    the radius times the focal length, as the NumPy code multiplies them first)."""
    rows, cols = points.shape[0], points.shape[1]
    out = np.zeros((rows, cols), dtype=np.int64)
    for r in range(rows):
        for c in range(cols):
            x, y, z = points[r, c, 0], points[r, c, 1], points[r, c, 2]
            if not np.isfinite(z):
                continue
            tan2 = (x * x + y * y) / (z * z)
            nearest = max(z - radius_m, 0.25 * z)
            reach = reach_px * np.sqrt(1.0 + tan2) / (nearest * stride)
            out[r, c] = max(np.ceil(reach), 1.0)
    return out


def judged(points: np.ndarray, pixels: np.ndarray, *, image_shape: tuple[int, int],
           radius_m: float, focal_px: float) -> np.ndarray:
    """``h x w`` bool: points whose neighbourhood sphere lies wholly inside the image.

    A sphere cut by the image border looks one-sided like a real edge; such points cannot
    be judged and are never boundary points (the same rule in every implementation).
    """
    height, width = image_shape
    if compiled.enabled():
        return _judged_loop(points, pixels, radius_m * focal_px, radius_m, height, width)
    z = points[..., 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        reach = radius_m * focal_px / np.maximum(z - radius_m, 1e-6)
    x, y = pixels[..., 0], pixels[..., 1]
    inside = (x - reach >= 0) & (x + reach <= width - 1) & (y - reach >= 0)
    inside &= y + reach <= height - 1
    return inside & np.isfinite(z)


@compiled.kernel
def _judged_loop(points: np.ndarray, pixels: np.ndarray, reach_px: float, radius_m: float,
                 height: int, width: int) -> np.ndarray:
    """:func:`judged` one point at a time (:mod:`skelgrasp.compiled`)."""
    rows, cols = points.shape[0], points.shape[1]
    out = np.zeros((rows, cols), dtype=np.bool_)
    for r in range(rows):
        for c in range(cols):
            z = points[r, c, 2]
            if not np.isfinite(z):
                continue
            reach = reach_px / max(z - radius_m, 1e-6)
            x, y = pixels[r, c, 0], pixels[r, c, 1]
            out[r, c] = (x - reach >= 0 and x + reach <= width - 1 and y - reach >= 0
                         and y + reach <= height - 1)
    return out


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
    """
    h, w, _ = points.shape
    score = np.zeros((h, w))
    rows, cols = np.nonzero(np.isfinite(points[..., 2]) if candidates is None else candidates)
    if rows.size == 0:
        return score
    score[rows, cols] = _scores(_planes(points, cells), rows, cols, cells=cells, pad=cells,
                                radius_m=radius_m, min_neighbors=min_neighbors)
    return score


def _planes(points: np.ndarray, pad: int) -> tuple[list[np.ndarray], int]:
    """The cloud's coordinates as flat float32 planes with a border ``pad`` points wide,
    and their width.

    Missing points sit far away instead of at NaN: never inside a sphere, no NaN checks.
    One flat array per coordinate: gathers and arithmetic on contiguous planes are cheaper
    than on interleaved x, y, z."""
    if compiled.enabled():
        return list(_planes_loop(points, pad)), points.shape[1] + 2 * pad
    h, w, _ = points.shape
    planes = []
    for axis in range(3):
        plane = np.full((h + 2 * pad, w + 2 * pad), 1e3, dtype=np.float32)
        plane[pad:pad + h, pad:pad + w] = np.where(np.isfinite(points[..., axis]),
                                                   points[..., axis], 1e3)
        planes.append(plane.ravel())
    return planes, w + 2 * pad


@compiled.kernel
def _planes_loop(points: np.ndarray, pad: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_planes`' planes in one pass (:mod:`skelgrasp.compiled`)."""
    h, w = points.shape[0], points.shape[1]
    out = np.full((3, h + 2 * pad, w + 2 * pad), np.float32(1e3), dtype=np.float32)
    for r in range(h):
        for c in range(w):
            for axis in range(3):
                value = points[r, c, axis]
                if np.isfinite(value):
                    out[axis, r + pad, c + pad] = value
    return out[0].ravel(), out[1].ravel(), out[2].ravel()


def _scores(planes: tuple[list[np.ndarray], int], rows: np.ndarray, cols: np.ndarray, *,
            cells: int, pad: int, radius_m: float, min_neighbors: int) -> np.ndarray:
    """:func:`boundary_score` of the points at ``rows``, ``cols``, in windows of half-size
    ``cells``, on the cloud's :func:`_planes` (bordered by ``pad``, at least ``cells``)."""
    planes, width = planes
    disc_rows, disc_cols = _window_disc(cells)
    offsets = disc_rows * width + disc_cols
    base = (rows + pad) * width + cols + pad
    r2 = np.float32(radius_m * radius_m)
    if compiled.enabled():
        return _scores_loop(*planes, base, offsets, r2, min_neighbors, width)
    resultant, count = _resultants(*planes, base, offsets, r2)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.linalg.norm(resultant, axis=1) / count
    return np.where(count >= min_neighbors, s, 0.0)


@lru_cache(maxsize=16)
def _window_disc(cells: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows and columns, from its centre, of a window's disc of radius ``cells``
    without the centre, row by row (made once per radius: frames share a few)."""
    dy, dx = np.mgrid[-cells:cells + 1, -cells:cells + 1]
    keep = (dy * dy + dx * dx <= cells * cells) & ((dy != 0) | (dx != 0))
    rows, cols = dy[keep], dx[keep]
    rows.flags.writeable = cols.flags.writeable = False
    return rows, cols


def _resultants(x: np.ndarray, y: np.ndarray, z: np.ndarray, base: np.ndarray,
                offsets: np.ndarray, r2: np.float32) -> tuple[np.ndarray, np.ndarray]:
    """Per point (at ``base`` in the flat coordinate planes ``x``, ``y``, ``z``): the sum R
    of the unit vectors to its neighbours (at the window's ``offsets`` from it, within
    ``sqrt(r2)``; float32, added one by one in window order) and their count."""
    resultant = np.zeros((base.size, 3))
    count = np.zeros(base.size)
    # Blocks of points bound the (window x points) tables to a few MB.
    block = max(1, 2**17 // offsets.size)
    for start in range(0, base.size, block):
        # The window along the first axis: summed over it, NumPy adds each offset's term
        # to the running sums in turn (as a compiled loop does; along the last axis it
        # would pair them up), several times faster than along a short last axis.
        index = offsets[:, None] + base[None, start:start + block]
        d = [np.take(plane, index) - np.take(plane, base[start:start + block])[None, :]
             for plane in (x, y, z)]
        dist2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        inside = (dist2 <= r2) & (dist2 > 0)
        inverse = np.zeros(dist2.shape, dtype=np.float32)
        np.divide(1.0, np.sqrt(dist2), out=inverse, where=inside)
        for axis in range(3):
            resultant[start:start + block, axis] = np.add.reduce(inverse * d[axis], axis=0)
        count[start:start + block] = inside.sum(axis=0)
    return resultant, count


RUN_GAP = 16
"""Points this close along a row (grid cells) are scored as one run, with those between."""


@compiled.kernel
def _scores_loop(x: np.ndarray, y: np.ndarray, z: np.ndarray, base: np.ndarray,
                 offsets: np.ndarray, r2: np.float32, min_neighbors: int, width: int
                 ) -> np.ndarray:
    """:func:`_scores` (:mod:`skelgrasp.compiled`): each point's :func:`_resultants`, then
    its score as NumPy's norm gives it (the squares added in turn, in float64).

    The points go by runs along the planes' rows (``width`` wide): every point of a run,
    and those between them, takes each window offset in turn. The offset's neighbours of
    a run are then contiguous, a loop the compiler vectorises (one point at a time, each
    neighbour is a load from anywhere and a branch), and each point still adds its
    neighbours in window order. The points between cost a little; scoring them is
    several times faster overall (a boundary band is dense along the rows)."""
    n = base.size
    out = np.empty(n)
    one, zero = np.float32(1.0), np.float32(0.0)
    sum_x, sum_y = np.empty(width, np.float32), np.empty(width, np.float32)
    sum_z, inside = np.empty(width, np.float32), np.empty(width, np.int64)
    first = 0
    while first < n:
        row = base[first] // width
        end = first + 1
        while (end < n and base[end] // width == row
               and 0 < base[end] - base[end - 1] <= RUN_GAP):
            end += 1
        start = base[first]
        span = base[end - 1] + 1 - start
        for t in range(span):
            sum_x[t], sum_y[t], sum_z[t], inside[t] = zero, zero, zero, 0
        px, py, pz = x[start:start + span], y[start:start + span], z[start:start + span]
        for j in range(offsets.size):
            at = start + offsets[j]
            nx, ny, nz = x[at:at + span], y[at:at + span], z[at:at + span]
            for t in range(span):
                dx, dy, dz = nx[t] - px[t], ny[t] - py[t], nz[t] - pz[t]
                dist2 = dx * dx + dy * dy + dz * dz
                near = (dist2 <= r2) & (dist2 > 0)
                inverse = one / np.sqrt(dist2) if near else zero
                inside[t] += near
                sum_x[t] = sum_x[t] + inverse * dx
                sum_y[t] = sum_y[t] + inverse * dy
                sum_z[t] = sum_z[t] + inverse * dz
        for i in range(first, end):
            t = base[i] - start
            rx, ry, rz = np.float64(sum_x[t]), np.float64(sum_y[t]), np.float64(sum_z[t])
            count = np.float64(inside[t])
            out[i] = (np.sqrt(rx * rx + ry * ry + rz * rz) / count if count >= min_neighbors
                      else 0.0)
        first = end
    return out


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
    """
    fast = compiled.enabled()
    valid, filled, weight_in = (_depth_planes_loop if fast else _depth_planes)(points)
    kernel = ellipse(2 * cells + 1)
    weight = cv2.blur(weight_in, (3, 3), borderType=cv2.BORDER_REPLICATE)
    sums = cv2.blur(filled, (3, 3), borderType=cv2.BORDER_REPLICATE)
    # Missing cells must not widen the range: they are set to a neighbour's level.
    high_in, low_in = (_levels_loop if fast else _levels)(sums, weight)
    high = cv2.dilate(high_in, kernel, borderType=cv2.BORDER_REPLICATE)
    low = cv2.erode(low_in, kernel, borderType=cv2.BORDER_REPLICATE)
    missing = cv2.dilate((~valid).view(np.uint8), kernel, borderType=cv2.BORDER_REPLICATE)
    # (The step in float32, as NumPy compares a float32 array with a Python float.)
    return (_stepped_loop if fast else _stepped)(valid, high, low, missing,
                                                 np.float32(0.25 * radius_m))


def _depth_planes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`discontinuities`' depth planes (float32) of the ``h x w x 3`` points: where
    depth is, the depth there (0 elsewhere), and 1 there (0 elsewhere)."""
    z = points[..., 2].astype(np.float32)
    valid = np.isfinite(z)
    return valid, np.where(valid, z, np.float32(0.0)), valid.astype(np.float32)


@compiled.kernel
def _depth_planes_loop(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_depth_planes` in one pass (:mod:`skelgrasp.compiled`)."""
    rows, cols = points.shape[0], points.shape[1]
    valid = np.empty((rows, cols), dtype=np.bool_)
    filled = np.empty((rows, cols), dtype=np.float32)
    weight = np.empty((rows, cols), dtype=np.float32)
    for r in range(rows):
        for c in range(cols):
            z = np.float32(points[r, c, 2])
            ok = np.isfinite(z)
            valid[r, c] = ok
            filled[r, c] = z if ok else np.float32(0.0)
            weight[r, c] = np.float32(1.0) if ok else np.float32(0.0)
    return valid, filled, weight


def _levels(sums: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`discontinuities`' smoothed depth (the 3 x 3 ``sums`` over their ``weight``,
    float32) where any was seen, and 0 or inf elsewhere: the inputs of the range's highest
    and lowest."""
    with np.errstate(invalid="ignore", divide="ignore"):
        smooth = sums / weight
    return (np.where(weight > 0, smooth, np.float32(0.0)),
            np.where(weight > 0, smooth, np.float32(np.inf)))


@compiled.kernel
def _levels_loop(sums: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_levels` in one pass (:mod:`skelgrasp.compiled`)."""
    high = np.empty(sums.shape, dtype=np.float32)
    low = np.empty(sums.shape, dtype=np.float32)
    for r in range(sums.shape[0]):
        for c in range(sums.shape[1]):
            seen = weight[r, c] > 0
            smooth = sums[r, c] / weight[r, c] if seen else np.float32(0.0)
            high[r, c] = smooth
            low[r, c] = smooth if seen else np.float32(np.inf)
    return high, low


def _stepped(valid: np.ndarray, high: np.ndarray, low: np.ndarray, missing: np.ndarray,
             step: np.float32) -> np.ndarray:
    """:func:`discontinuities`' verdict: depth here, and a range over ``step`` or missing
    depth (``missing``, uint8) in the window."""
    return valid & ((high - low > step) | missing.astype(bool))


@compiled.kernel
def _stepped_loop(valid: np.ndarray, high: np.ndarray, low: np.ndarray, missing: np.ndarray,
                  step: np.float32) -> np.ndarray:
    """:func:`_stepped` in one pass (:mod:`skelgrasp.compiled`)."""
    out = np.empty(valid.shape, dtype=np.bool_)
    for r in range(valid.shape[0]):
        for c in range(valid.shape[1]):
            out[r, c] = valid[r, c] & ((high[r, c] - low[r, c] > step) | (missing[r, c] != 0))
    return out


EDGE_MARGIN = 0.1
"""How much farther than a straight edge's reach (:func:`edge_window_fraction`, a share of
the sphere's radius) the prefilter looks: a real rim is curved and sampled."""


def straight_edge_score(distance: float) -> float:
    """The score (eq. 4) of a point whose neighbourhood is a uniform disc cut by a straight
    edge at ``distance`` (a share of the radius, in [0, 1]) from the point: 2/pi on the
    edge, 0 a radius away. The resultant is what the missing cap takes off, ``sin(phi) -
    d^2 ln((1 + sin(phi)) / d)`` with ``phi = acos(d)``, over the disc's remaining area."""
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
    0 above 2/pi. Found by bisection once per threshold (every frame asks)."""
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
    (:func:`edge_reach`) plus :data:`EDGE_MARGIN`; 0.42 for the paper's 0.35."""
    return min(1.0, edge_reach(threshold) + EDGE_MARGIN)


def boundary_score_kdtree(points: np.ndarray, *, radius_m: float = 0.02,
                          min_neighbors: int = 5, chunk: int = 4096) -> np.ndarray:
    """The same score as :func:`boundary_score`, with the paper's k-d tree radius search.

    Straightforward and slow (every point, every neighbour); kept as the reference the
    grid search is checked and benchmarked against. Returns ``h x w`` float64.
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
    return [(int(size), *np.nonzero(candidates & (cells == size)))
            for size in np.unique(cells[candidates])]


def _size_groups_compiled(cells: np.ndarray, candidates: np.ndarray
                          ) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """:func:`_size_groups` from :func:`_grouped_loop`'s two passes
    (:mod:`skelgrasp.compiled`; ``np.unique`` alone costs tens of microseconds)."""
    sizes, starts, rows, cols = _grouped_loop(cells, candidates)
    return [(int(sizes[k]), rows[starts[k]:starts[k + 1]], cols[starts[k]:starts[k + 1]])
            for k in range(len(sizes))]


@compiled.kernel
def _grouped_loop(cells: np.ndarray, candidates: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The candidates' window sizes that occur (ascending), where each one's points start
    in the rows and columns that follow (and where the last ends), and those rows and
    columns, grouped by size, in row order within each."""
    largest = 0
    for r in range(cells.shape[0]):
        for c in range(cells.shape[1]):
            if candidates[r, c]:
                largest = max(largest, cells[r, c])
    count = np.zeros(largest + 2, dtype=np.int64)
    for r in range(cells.shape[0]):
        for c in range(cells.shape[1]):
            if candidates[r, c]:
                count[cells[r, c] + 1] += 1
    sizes = np.flatnonzero(count[1:])
    at = np.cumsum(count)  # where each size's points start
    starts = np.empty(sizes.size + 1, dtype=np.int64)
    for k in range(sizes.size):
        starts[k] = at[sizes[k]]
    starts[sizes.size] = at[-1]
    rows = np.empty(at[-1], dtype=np.int64)
    cols = np.empty(at[-1], dtype=np.int64)
    for r in range(cells.shape[0]):
        for c in range(cells.shape[1]):
            if candidates[r, c]:
                k = at[cells[r, c]]
                rows[k], cols[k] = r, c
                at[cells[r, c]] = k + 1
    return sizes.astype(np.int64), starts, rows, cols


def boundary_points(points: np.ndarray, pixels: np.ndarray, *, image_shape: tuple[int, int],
                    focal_px: float, stride: int, radius_m: float = 0.02,
                    threshold: float = 0.35, min_neighbors: int = 5,
                    search: Literal["grid", "kdtree"] = "grid",
                    within: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Boundary points of an organised cloud: s(p) > t_h (paper eq. 4 and Parameters i).

    ``points``/``pixels`` come from :func:`skelgrasp.cloud.organised_cloud` with grid step
    ``stride`` pixels; ``focal_px`` is the camera's focal length. ``search`` picks the
    neighbour search: ``grid`` (each point's image window of :func:`window_cells`, scoring
    only the points near a depth step) or ``kdtree`` (the paper's). ``within`` (``h x w``
    bool) limits the boundary points to those it marks; the others are not scored (their
    neighbours still count). Returns the score (``h x w`` float) and the boundary mask
    (``h x w`` bool).
    """
    z = points[..., 2]
    if not np.isfinite(z).any():
        empty = np.zeros(z.shape)
        return empty, empty.astype(bool)
    inside = judged(points, pixels, image_shape=image_shape, radius_m=radius_m,
                    focal_px=focal_px)
    if within is not None:
        inside &= within
    if search == "kdtree":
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
        groups = (_size_groups_compiled if compiled.enabled() else _size_groups)(cells, candidates)
        if groups:
            pad = groups[-1][0]
            planes = _planes(points, pad)
            for size, rows, cols in groups:
                score[rows, cols] = _scores(planes, rows, cols, cells=size, pad=pad,
                                            radius_m=radius_m, min_neighbors=min_neighbors)
    score = np.where(inside, score, 0.0)
    return score, score > threshold
