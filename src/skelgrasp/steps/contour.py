"""Step 1b: a closed contour through the boundary points (the paper's walk with backtracking)."""

from __future__ import annotations

import math

import numpy as np

from skelgrasp.steps import _contour


def link_neighbours(points: np.ndarray, *, link_radius_m: float, k: int = 24) -> np.ndarray:
    """For each of the ``(n, 3)`` points, up to ``k`` others within ``link_radius_m``.

    Returns ``(n, k)`` int indices sorted by distance (ties by index), ``-1`` padded, so
    that the walk can look up its nearest remaining neighbour without a tree per step. A
    point is within the radius when its squared distance is below the radius squared; where
    more than ``k`` are, the ``k`` first in that order (``_contour.pyx``: a sweep along x).

    Parameters
    ----------
    points : (n, 3) float array, metres
        The boundary points, camera frame.
    link_radius_m : float, metres
        The walk's link radius.
    k : int
        The most neighbours kept per point.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    return _contour.neighbour_lists(points, link_radius_m * link_radius_m, k)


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

    Parameters
    ----------
    points : (n, 3) float array, metres
        The boundary points, camera frame.
    neighbours : (n, k) int array
        Their neighbour lists (:func:`link_neighbours`), ``-1`` padded.
    available : (n,) bool array
        The points no earlier walk visited.
    link_radius_m : float, metres
        The walk's step and closing radius.
    min_points : int
        The fewest points a loop holds.
    min_extent_m : float, metres
        How far from the start the path must have been.
    min_width_m : float, metres
        The least mean width (:func:`mean_width`) of a loop.
    min_start_links : int
        The fewest neighbours a walk's start has.

    Returns
    -------
    loop : (m,) int array or None
        The loop's point indices in walk order; None where the walk ran out of points.
    visited : (n,) bool array
        The points this walk visited.
    """
    # At least m neighbours: the m-th column is not padding (it comes last in each row).
    if min_start_links > neighbours.shape[1]:
        return None, available.copy()
    points = np.asarray(points, dtype=np.float64)
    start, marks = _contour.walk_start(points, neighbours, available.view(np.uint8),
                                       min_start_links, min_extent_m, link_radius_m)
    if start < 0:
        return None, available.copy()
    free = available.copy()
    free[start] = False
    # The path (row 0) and the points seen (row 1), in walk order; their lengths and the
    # far points on the path.
    trail = np.empty((2, len(points)), dtype=np.int64)
    trail[:, 0] = start
    state = np.array([1, 1, 0], dtype=np.int64)
    check = True
    # The kernel hands back each head that could close the path; its width is judged
    # here, with NumPy's sums.
    while _contour.walk(neighbours, free.view(np.uint8), trail, state, marks, min_points,
                        check):
        if mean_width(points[trail[0, :state[0]]], points[start]) >= min_width_m:
            break
        check = False  # not closed: step on from this head
    visited = np.zeros(len(points), dtype=bool)
    visited[trail[1, :state[1]]] = True
    return (trail[0, :state[0]].copy() if state[0] else None), visited


def mean_width(path: np.ndarray, origin: np.ndarray) -> float:
    """Area of the closed polygon ``path`` (``(n, 3)``, its x-y plane) over its farthest
    distance from ``origin``: near 0 for a path that went out and came back.

    Returns
    -------
    float, metres
        The area (square metres, the camera's x-y plane) over the extent (metres); 0 for a
        path that never left ``origin``.
    """
    x, y = path[:, 0], path[:, 1]
    # (The shifted copies as np.roll makes them, at a fraction of its cost.)
    area = 0.5 * abs(float(np.dot(x, np.concatenate([y[1:], y[:1]]))
                           - np.dot(y, np.concatenate([x[1:], x[:1]]))))
    # The largest distance is the root of the largest square (the root keeps the order);
    # the squares added in turn, as np.linalg.norm adds them along a row.
    d = path - origin
    extent = math.sqrt(float((d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]).max()))
    return area / extent if extent > 0 else 0.0
