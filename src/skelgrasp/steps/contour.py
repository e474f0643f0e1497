"""Step 1b: a closed contour through the boundary points (the paper's walk with backtracking)."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from skelgrasp import compiled


def link_neighbours(points: np.ndarray, *, link_radius_m: float, k: int = 24) -> np.ndarray:
    """For each of the ``(n, 3)`` points, up to ``k`` others within ``link_radius_m``.

    Returns ``(n, k)`` int indices sorted by distance (ties by index), ``-1`` padded, so
    that the walk can look up its nearest remaining neighbour without a tree per step. A
    point is within the radius when its squared distance is below the radius squared; where
    more than ``k`` are, the ``k`` first in that order.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    n = len(points)
    radius_sq = link_radius_m * link_radius_m
    if compiled.enabled():
        return _links_loop(points, radius_sq, k)
    if n < 2:
        return np.full((n, k), -1, dtype=np.int64)
    # An unbalanced tree builds faster and answers as well for a few hundred points. It
    # bounds the distance as above and measures it as the compiled loop does.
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


@compiled.kernel
def _links_loop(points: np.ndarray, radius_sq: float, k: int) -> np.ndarray:
    """:func:`link_neighbours` by a sweep along x (:mod:`skelgrasp.compiled`): each row
    keeps its ``k`` first others by (distance, index)."""
    n = points.shape[0]
    out = np.full((n, k), -1, dtype=np.int64)
    kept = np.empty((n, k))
    filled = np.zeros(n, dtype=np.int64)
    order = np.argsort(points[:, 0], kind="mergesort")
    # The coordinates in the sweep's order, one contiguous row each: the inner loop reads
    # them in turn.
    xs, ys, zs = np.empty(n), np.empty(n), np.empty(n)
    for a in range(n):
        xs[a], ys[a], zs[a] = points[order[a], 0], points[order[a], 1], points[order[a], 2]
    for a in range(n):
        i = order[a]
        for b in range(a + 1, n):
            dx = xs[b] - xs[a]
            if dx > 0 and dx * dx >= radius_sq:  # so is every later point's distance
                break
            dy = ys[a] - ys[b]
            dz = zs[a] - zs[b]
            dist_sq = dx * dx + dy * dy + dz * dz
            if not dist_sq < radius_sq:
                continue
            j = order[b]
            dist = np.sqrt(dist_sq)
            for side in range(2):
                row, other = (i, j) if side == 0 else (j, i)
                # Insert (dist, other) into the row's sorted list, dropping its last.
                end = filled[row]
                slot = end
                while slot > 0 and (dist < kept[row, slot - 1] or (
                        dist == kept[row, slot - 1] and other < out[row, slot - 1])):
                    slot -= 1
                if slot == k:
                    continue
                for m in range(min(end, k - 1), slot, -1):
                    kept[row, m] = kept[row, m - 1]
                    out[row, m] = out[row, m - 1]
                kept[row, slot] = dist
                out[row, slot] = other
                filled[row] = min(end + 1, k)
    return out


def closed_contour(points: np.ndarray, neighbours: np.ndarray, available: np.ndarray, *,
                   link_radius_m: float, min_points: int, min_extent_m: float,
                   min_width_m: float = 0.0, min_start_links: int = 1
                   ) -> tuple[np.ndarray | None, np.ndarray]:
    """Walk the boundary points into a closed loop (paper, Section III-A-2, bullet list).

    Start at the available point with the lowest z (nearest the camera) among those with
    at least ``min_start_links`` neighbours in ``neighbours``: sensor noise makes isolated
    boundary points on smooth surfaces, and a walk from one of them closes, if at all,
    around part of an object. Repeatedly step to
    the nearest available neighbour within ``link_radius_m`` (from ``neighbours``, see
    :func:`link_neighbours`), removing each point visited; at a dead end drop the path's
    last point and try again from the one before (backtracking). The loop closes when the
    start is within ``link_radius_m`` of the path's head, the path holds at least
    ``min_points`` points, has been at least ``min_extent_m`` away from the start, and
    encloses a real area: its mean width (polygon area in the camera's x-y plane over the
    path's farthest distance from the start) is at least ``min_width_m``. The boundary
    band is several points thick, so without these a walk would "close" after a few steps
    beside its start, or after running out along one row of the band and back along the
    next.

    Every step removes a point or shortens the path, so the walk ends after at most
    ``2 n`` steps. Returns the loop's point indices in walk order (or ``None`` when the
    walk ran out of points) and the ``(n,)`` bool mask of the points it visited (all the
    available points when none can start a walk).
    """
    # At least m neighbours: the m-th column is not padding (it comes last in each row).
    if min_start_links > neighbours.shape[1]:
        return None, available.copy()
    start, far, near = (_start_loop if compiled.enabled() else _start)(
        points, neighbours, available, min_start_links, min_extent_m, link_radius_m)
    if start < 0:
        return None, available.copy()
    if compiled.enabled():
        return _compiled_walk(points, neighbours, available, start, far, near, min_points,
                              min_width_m)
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


def _start(points: np.ndarray, neighbours: np.ndarray, available: np.ndarray,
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


@compiled.kernel
def _start_loop(points: np.ndarray, neighbours: np.ndarray, available: np.ndarray,
                min_start_links: int, min_extent_m: float, link_radius_m: float
                ) -> tuple[int, np.ndarray, np.ndarray]:
    """:func:`_start` one point at a time (:mod:`skelgrasp.compiled`)."""
    n = points.shape[0]
    start, nearest = -1, np.inf
    for i in range(n):
        if (available[i] and (min_start_links == 0 or neighbours[i, min_start_links - 1] >= 0)
                and points[i, 2] < nearest):
            start, nearest = i, points[i, 2]
    if start < 0:
        return -1, np.zeros(0, dtype=np.bool_), np.zeros(0, dtype=np.bool_)
    far = np.empty(n, dtype=np.bool_)
    near = np.empty(n, dtype=np.bool_)
    for i in range(n):
        dx, dy, dz = (points[i, 0] - points[start, 0], points[i, 1] - points[start, 1],
                      points[i, 2] - points[start, 2])
        reach = np.sqrt(dx * dx + dy * dy + dz * dz)
        far[i], near[i] = reach >= min_extent_m, reach <= link_radius_m
    return start, far, near


def _compiled_walk(points: np.ndarray, neighbours: np.ndarray, available: np.ndarray,
                   start: int, far_enough: np.ndarray, near_start: np.ndarray,
                   min_points: int, min_width_m: float) -> tuple[np.ndarray | None, np.ndarray]:
    """:func:`closed_contour`'s walk from ``start`` with :func:`_walk_loop`: the loop hands
    back each head that could close the path, and the path's width is judged here, with
    the NumPy code's sums."""
    free = available.copy()
    free[start] = False
    path = np.empty(len(points), dtype=np.int64)
    seen = np.empty(len(points), dtype=np.int64)
    path[0] = seen[0] = start
    state = np.array([1, 1, 0], dtype=np.int64)
    check = True
    while _walk_loop(neighbours, free, path, seen, state, far_enough, near_start, min_points,
                     check):
        if mean_width(points[path[:state[0]]], points[start]) >= min_width_m:
            break
        check = False  # not closed: step on from this head
    visited = np.zeros(len(points), dtype=bool)
    visited[seen[:state[1]]] = True
    return (path[:state[0]].copy() if state[0] else None), visited


@compiled.kernel
def _walk_loop(neighbours: np.ndarray, free: np.ndarray, path: np.ndarray, seen: np.ndarray,
               state: np.ndarray, far_enough: np.ndarray, near_start: np.ndarray,
               min_points: int, check: bool) -> bool:
    """The walk's steps (:mod:`skelgrasp.compiled`) on its state: the path's and the seen
    points' lengths in ``path`` and ``seen`` and the far points on the path (``state``),
    the points still ``free``. Stops where the path could close but for its width (True;
    ``check`` False skips that test at the head it starts from) or is empty (False)."""
    n_path, n_seen, far = state[0], state[1], state[2]
    while n_path > 0:
        head = path[n_path - 1]
        if check and n_path >= min_points and far > 0 and near_start[head]:
            state[0], state[1], state[2] = n_path, n_seen, far
            return True
        check = True
        step = -1
        for j in neighbours[head]:
            if j < 0:
                break
            if free[j]:
                step = j
                break
        if step < 0:
            n_path -= 1
            far -= far_enough[path[n_path]]
            continue
        free[step] = False
        seen[n_seen] = step
        path[n_path] = step
        n_seen += 1
        n_path += 1
        far += far_enough[step]
    state[0], state[1], state[2] = n_path, n_seen, far
    return False


def mean_width(path: np.ndarray, origin: np.ndarray) -> float:
    """Area of the closed polygon ``path`` (``(n, 3)``, its x-y plane) over its farthest
    distance from ``origin``: near 0 for a path that went out and came back."""
    x, y = path[:, 0], path[:, 1]
    # (The shifted copies as np.roll makes them, at a fraction of its cost.)
    area = 0.5 * abs(float(np.dot(x, np.concatenate([y[1:], y[:1]]))
                           - np.dot(y, np.concatenate([x[1:], x[:1]]))))
    # The largest distance is the root of the largest square (the root keeps the order);
    # the squares added in turn, as np.linalg.norm adds them along a row.
    d = path - origin
    extent = math.sqrt(float((d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]).max()))
    return area / extent if extent > 0 else 0.0
