""":mod:`skelgrasp.steps.contour`'s kernels in NumPy and Python: the neighbour lists from a
k-d tree, the walk on Python lists."""

import numpy as np
from scipy.spatial import cKDTree

from skelgrasp.steps.contour import mean_width


def link_neighbours(points: np.ndarray, *, link_radius_m: float, k: int = 24) -> np.ndarray:
    """NumPy's version of :func:`skelgrasp.steps.contour.link_neighbours`."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    n = len(points)
    radius_sq = link_radius_m * link_radius_m
    if n < 2:
        return np.full((n, k), -1, dtype=np.int64)
    # An unbalanced tree builds faster and answers as well for a few hundred points. It
    # bounds the distance as above and measures it as the kernel does.
    tree = cKDTree(points, balanced_tree=False, compact_nodes=False)
    kk = min(k + 1, n)
    dist, idx = tree.query(points, k=kk, distance_upper_bound=link_radius_m)
    idx = np.where(np.isfinite(dist) & (idx != np.arange(n)[:, None]), idx, -1)
    # Padding last, then by distance, ties by index: the tree's own order of equal
    # distances depends on how it was built.
    order = np.lexsort((idx, np.where(idx >= 0, dist, np.inf)), axis=1)
    idx = np.take_along_axis(idx, order, axis=1)[:, :k]
    if idx.shape[1] < k:
        idx = np.pad(idx, ((0, 0), (0, k - idx.shape[1])), constant_values=-1)
    # A row the query filled may have been cut among equal distances, which the tree
    # orders as it was built: those rows again, from everything within the radius.
    for row in np.flatnonzero(np.isfinite(dist[:, -1])) if kk == k + 1 else ():
        others = np.array([j for j in tree.query_ball_point(points[row], link_radius_m)
                           if j != row], dtype=np.int64)
        diff = points[others] - points[row]
        dist_sq = diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1] + diff[:, 2] * diff[:, 2]
        others, dist_sq = others[dist_sq < radius_sq], dist_sq[dist_sq < radius_sq]
        chosen = others[np.lexsort((others, np.sqrt(dist_sq)))][:k]
        idx[row] = -1
        idx[row, :len(chosen)] = chosen
    return idx.astype(np.int64)


def closed_contour(points: np.ndarray, neighbours: np.ndarray, available: np.ndarray, *,
                   link_radius_m: float, min_points: int, min_extent_m: float,
                   min_width_m: float = 0.0, min_start_links: int = 1
                   ) -> tuple[np.ndarray | None, np.ndarray]:
    """The walk of :func:`skelgrasp.steps.contour.closed_contour` on Python lists."""
    # At least m neighbours: the m-th column is not padding (it comes last in each row).
    if min_start_links > neighbours.shape[1]:
        return None, available.copy()
    start, far, near = walk_start(
        points, neighbours, available, min_start_links, min_extent_m, link_radius_m)
    if start < 0:
        return None, available.copy()
    origin = points[start]
    # The walk itself steps point by point: on Python lists, which it reads several times
    # faster than NumPy arrays element by element.
    far_enough, near_start = far.tolist(), near.tolist()
    free = available.tolist()
    free[start] = False
    seen = [start]
    path = [start]
    far_on_path = 0
    while path:
        head = path[-1]
        if (len(path) >= min_points and far_on_path > 0 and near_start[head]
                and mean_width(points[path], origin) >= min_width_m):
            break
        step = -1
        for j in neighbours[head].tolist():
            if j < 0:
                break
            if free[j]:
                step = j
                break
        if step < 0:
            far_on_path -= far_enough[path.pop()]
            continue
        free[step] = False
        seen.append(step)
        path.append(step)
        far_on_path += far_enough[step]
    visited = np.zeros(len(points), dtype=bool)
    visited[seen] = True
    return (np.asarray(path, dtype=np.int64) if path else None), visited


def walk_start(points: np.ndarray, neighbours: np.ndarray, available: np.ndarray,
               min_start_links: int, min_extent_m: float, link_radius_m: float
               ) -> tuple[int, np.ndarray, np.ndarray]:
    """:func:`closed_contour`'s start: the available point nearest the camera with at
    least ``min_start_links`` neighbours (-1 for none), and which points lie at least
    ``min_extent_m`` from it and which within ``link_radius_m``."""
    linked = neighbours[:, min_start_links - 1] >= 0 if min_start_links > 0 else True
    candidates = np.flatnonzero(available & linked)
    if candidates.size == 0:
        return -1, np.zeros(0, dtype=bool), np.zeros(0, dtype=bool)
    # The nearest (the first on a tie: the candidates are in index order; the points are
    # finite).
    start = int(candidates[np.argmin(points[candidates, 2])])
    offset = points - points[start]
    reach = np.sqrt(offset[:, 0] ** 2 + offset[:, 1] ** 2 + offset[:, 2] ** 2)
    return start, reach >= min_extent_m, reach <= link_radius_m
