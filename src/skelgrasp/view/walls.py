"""A tote's walls: the tall planes standing on the support around the camera's view.

In a full tote the pile leans on the walls, and the walls run to the image's border: seen as
one raised surface, the whole pile would be an arm entering the view. The walls are found as
planes of their own, in the support frame: near vertical, tall and long, and beside the point
where the camera's optical axis meets the support (the support frame's origin), never through
it. The tote's inside is what lies on the origin's side of every wall: near half and far half,
whether the floor shows or not.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from skelgrasp.view import _walls
from skelgrasp.view.support_frame import SupportFrame

SEED = 1
"""The hypotheses' seed: the same frame always gives the same walls."""

MAX_WALLS = 4
"""A tote has four walls (fewer in view)."""

MAX_SAMPLES = 2000
"""The most raised samples a hypothesis is scored on."""

MIN_ORIGIN_DISTANCE_M = 0.05
"""The camera's axis meets the floor at least this far inside every wall: it looks into the
tote, not along a wall (a plane through the origin is a box's side, not the tote's)."""

MAX_GAP_M = 0.04
"""A wall seen through a pile's gaps is broken by what stands against it, but not by more
than this along it."""

MAX_TILT_RAD = np.radians(30.0)
"""A wall stands within this of vertical on the support (totes' walls slant a few degrees)."""

MAX_INWARD_LEAN_RAD = np.radians(10.0)
"""A tote's walls lean outward (stacking totes' draft) or stand upright, never far inward:
a plane leaning over the inside is a package in the pile."""

CORNER_M = 0.05
"""A tote's walls meet in a curve of about this radius."""

LEDGE_M = 0.04
"""A wall's own flat parts (a handle's recess, a rib's top) stand less than this inside its
plane."""

RIM_M = 0.06
"""A tote's wall curves into its rim, and holds its handles' recesses, over its top few
centimetres."""

MAX_FLAT_SLOPE_RAD = np.radians(45.0)
"""A surface sloping less than this is not a wall's, even in a wall's plane."""

FLAT_WINDOW = 5
"""The square of samples a surface's slope is measured over."""

MAX_SQUARE_RAD = np.radians(15.0)
"""A tote is a box: each wall is parallel or square to the first one found, within this."""


MIN_WALL_HEIGHT_M, MIN_WALL_LENGTH_M = 0.06, 0.2
"""The least a tote's wall shows above the pile, and runs along it (the smallest common
totes, such as a 300 x 200 x 147 mm KLT, stand higher and run longer)."""


ABOVE_WALLS_M = 0.05
"""What stands higher than this above a tote's walls is not in the tote (an arm over it)."""


WALL_FOOT_M = 0.03
"""A tote's wall curves into its floor over a few centimetres: the inside starts this far
in from a wall's plane (the foot of the far wall would be an object in an empty tote)."""


WALL_TOLERANCE = 1.5
"""A wall's samples lie within this many support tolerances of its plane (its ribs and its
rounded rim)."""


WALL_ITERATIONS = 200
"""RANSAC hypotheses per wall."""


@dataclass(frozen=True)
class Wall:
    """A wall as the plane ``normal . (x, y, h) + offset_m = 0`` in the support frame, its
    normal pointing into the tote (toward the origin: ``offset_m > 0``)."""

    normal: tuple[float, float, float]
    offset_m: float
    top_m: float
    """How high the wall stands above the support: the 95th percentile of its samples'
    heights along its length (a neighbouring tote's taller wall beyond it is not its)."""

    def inside_m(self, x: np.ndarray, y: np.ndarray, h: np.ndarray) -> np.ndarray:
        """How far inside the wall support-frame points are.

        Parameters
        ----------
        x, y, h
            float32 support-frame coordinates, metres, of any one shape.

        Returns
        -------
        float32 metres, the shape of ``x`` (negative beyond the wall).
        """
        a, b, c = (np.float32(v) for v in self.normal)
        return a * x + b * y + c * h + np.float32(self.offset_m)


@dataclass(frozen=True)
class Walls:
    """The walls found in a frame, and which of the samples are theirs."""

    walls: tuple[Wall, ...]
    samples: np.ndarray
    """Bool, the samples' shape: on a wall (within the tolerance of its plane)."""
    top_m: float
    """How high the highest wall stands above the support."""
    tolerance_m: float
    """Their samples lie within this of their planes."""
    inside_m: tuple[np.ndarray, ...]
    """Each wall's :meth:`Wall.inside_m` at the samples (float32 metres, their shape; NaN
    where there is no depth)."""

    def near(self, h: np.ndarray, *, inner_m: float) -> np.ndarray:
        """Which samples are a wall's: on its samples, or within its tolerance of its plane
        or on its inner side up to ``inner_m`` from it where the wall curves into the floor
        (below ``inner_m``) or into its rim (within :data:`RIM_M` of its top), or within
        :data:`CORNER_M` of two walls (a corner's curve); and not beyond any wall's
        tolerance. Elsewhere what stands against a wall is the pile leaning on it.

        Parameters
        ----------
        h
            The samples' float32 heights above the support, metres, the shape of
            :attr:`samples`.
        inner_m
            How far in from a wall's plane its foot reaches (metres).

        Returns
        -------
        Bool, the samples' shape.
        """
        foot = np.zeros(h.shape, dtype=bool)
        beyond = np.zeros(h.shape, dtype=bool)
        corner = np.zeros(h.shape, dtype=np.uint8)
        with np.errstate(invalid="ignore"):
            low = h < np.float32(inner_m)
            for wall, inside_m in zip(self.walls, self.inside_m, strict=True):
                foot |= ((inside_m >= -np.float32(self.tolerance_m))
                         & (inside_m < np.float32(inner_m))
                         & (low | (h > np.float32(wall.top_m - RIM_M))))
                beyond |= inside_m < -np.float32(self.tolerance_m)
                corner += inside_m < np.float32(CORNER_M)
        return (foot | (corner >= 2)) & ~beyond | self.samples

    def inside(self, x: np.ndarray, y: np.ndarray, h: np.ndarray, *, margin_m: float
               ) -> np.ndarray:
        """Which support-frame points lie at least ``margin_m`` inside every wall.

        Parameters
        ----------
        x, y, h
            float32 support-frame coordinates, metres, of any one shape (NaN: not inside).
        margin_m
            Metres.

        Returns
        -------
        Bool, the shape of ``x``.
        """
        return np.isfinite(x) & _all_inside(
            [wall.inside_m(x, y, h) for wall in self.walls], margin_m=margin_m)

    def samples_inside(self, *, margin_m: float) -> np.ndarray:
        """Which samples lie at least ``margin_m`` (metres) inside every wall: as
        :meth:`inside` takes them, from :attr:`inside_m` (NaN there where there is no
        depth: not inside).

        Returns
        -------
        Bool, the samples' shape.
        """
        return _all_inside(self.inside_m, margin_m=margin_m)


def _all_inside(inside_m: Sequence[np.ndarray], *, margin_m: float) -> np.ndarray:
    """Where each of the walls' distances ``inside_m`` (one shape, float32 metres) is at
    least ``margin_m`` (NaN: not inside)."""
    out = np.ones(inside_m[0].shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        for distance in inside_m:
            out &= distance >= np.float32(margin_m)
    return out


def find_walls(x: np.ndarray, y: np.ndarray, h: np.ndarray, raised: np.ndarray, *,
               tolerance_m: float, min_height_m: float, min_length_m: float,
               iterations: int) -> Walls | None:
    """The tote's walls among the ``raised`` samples, or None when there are none.

    A greedy sequence of RANSAC fits, one wall at a time, on the raised samples not yet
    taken: each hypothesis is the plane through 3 of them, kept if it stands within
    :data:`MAX_TILT_RAD` of vertical; the one with the most samples within ``tolerance_m``
    wins. It is a wall if those samples rise over at least ``min_height_m`` and run along it
    for at least ``min_length_m`` (a box's side in the pile is shorter or lower), and if its
    foot passes beside the origin, not through it (the camera looks into the tote).

    Parameters
    ----------
    x, y, h
        The samples in the support frame (metres, NaN where there is no depth), any shape.
    raised
        Bool, their shape: samples above the support (objects, walls, rims).
    tolerance_m
        A wall's samples lie within this of its plane (the sensor's noise, and a wall's
        ribs and rounded rim).
    min_height_m, min_length_m
        The least a wall rises (the 5th to the 95th percentile of its samples' heights) and
        runs in one piece (gaps up to :data:`MAX_GAP_M`).
    iterations
        Hypotheses per wall.

    Returns
    -------
    The walls and the samples on them, or None when no wall is found.
    """
    flat = np.flatnonzero(raised & np.isfinite(h))
    if flat.size < 3:
        return None
    step = max(1, flat.size // MAX_SAMPLES)
    chosen = flat[::step]
    points = np.stack([x.ravel()[chosen], y.ravel()[chosen], h.ravel()[chosen]]
                      ).astype(np.float32)
    free = np.ones(points.shape[1], dtype=bool)
    walls: list[Wall] = []
    for _ in range(MAX_WALLS):
        wall = _best_wall(points, free, tolerance_m=tolerance_m, min_height_m=min_height_m,
                          min_length_m=min_length_m, iterations=iterations,
                          found=walls)
        if wall is None:
            break
        walls.append(wall)
        free &= np.abs(wall.inside_m(*points)) > np.float32(tolerance_m)
    if not walls:
        return None
    # A wall's samples are the raised samples in its plane, less the flat surfaces that
    # run on into the tote, beyond LEDGE_M from every wall: the top of a package pressed
    # against a wall crosses the plane's band, while a wall's own ledges do not reach that
    # far in.
    on_wall = np.zeros(x.shape, dtype=bool)
    away = np.ones(x.shape, dtype=bool)
    distances = tuple(wall.inside_m(x, y, h) for wall in walls)
    with np.errstate(invalid="ignore"):
        for inside_m in distances:
            on_wall |= raised & (np.abs(inside_m) <= np.float32(tolerance_m))
            away &= inside_m > np.float32(LEDGE_M)
    # (The rims are left out: they run around the tote to what stands at the image's
    # border.)
    with np.errstate(invalid="ignore"):
        below_rim = h <= np.float32(min(wall.top_m for wall in walls) - RIM_M)
    on_wall &= ~_pile_tops(raised & below_rim & _flat(x, y, h), away, x, y)
    return Walls(walls=tuple(walls), samples=on_wall,
                 top_m=max(wall.top_m for wall in walls), tolerance_m=tolerance_m,
                 inside_m=distances)


def _flat(x: np.ndarray, y: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Bool, the samples' shape (a grid): where the surface is known and slopes less than
    :data:`MAX_FLAT_SLOPE_RAD`, from the heights' gradient over the neighbouring samples
    (NaN-aware, over a :data:`FLAT_WINDOW` square): the surface's normal from the grid's
    two tangents, in one compiled pass (:func:`skelgrasp.view._walls.flat`)."""
    seen = np.isfinite(h)
    if x.ndim != 2 or not seen.any():
        return np.zeros(x.shape, dtype=bool)
    weight = cv2.boxFilter(seen.astype(np.float32), -1, (FLAT_WINDOW, FLAT_WINDOW),
                           normalize=False)

    def mean(values: np.ndarray) -> np.ndarray:
        total = cv2.boxFilter(np.where(seen, values, np.float32(0)), -1,
                              (FLAT_WINDOW, FLAT_WINDOW), normalize=False)
        with np.errstate(invalid="ignore", divide="ignore"):
            return total / weight
    return _walls.flat(mean(x), mean(y), mean(h), seen.view(np.uint8),
                       float(np.cos(MAX_FLAT_SLOPE_RAD)))


def _pile_tops(flat: np.ndarray, away: np.ndarray, x: np.ndarray, y: np.ndarray
               ) -> np.ndarray:
    """The cells of ``flat`` (a grid) reached from its cells ``away`` from every wall
    within ``flat``, over at most :data:`LEDGE_M` (a wall's own ledge touches a package's
    top at times, but does not run on to the middle of the tote with it)."""
    seeds = flat & away
    if flat.ndim != 2 or not seeds.any():
        return np.zeros(flat.shape, dtype=bool)
    spacing_m = _walls.row_spacing(x, y)
    steps = int(np.ceil(LEDGE_M / spacing_m)) if spacing_m > 0 else 0
    return _walls.reached(np.ascontiguousarray(seeds).view(np.uint8),
                          np.ascontiguousarray(flat).view(np.uint8), steps)


def _best_wall(points: np.ndarray, free: np.ndarray, *, tolerance_m: float,
               min_height_m: float, min_length_m: float, iterations: int,
               found: list[Wall]) -> Wall | None:
    """The best wall through the ``free`` columns of ``points`` (``(3, n)`` float32), or
    None (see :func:`find_walls`): square to the first wall ``found``, and on a side of the
    tote that none of them holds (a wall's outer face, or the next tote's wall beyond it, is
    not another side)."""
    candidates = np.flatnonzero(free)
    if candidates.size < 3:
        return None
    triples = candidates[_triples(candidates.size, iterations)]
    a, b, c = (points[:, triples[:, k]].T.astype(float) for k in range(3))
    normals = np.cross(b - a, c - a)
    norms = np.linalg.norm(normals, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        normals /= norms[:, None]
    offsets = -np.einsum("ij,ij->i", normals, a)
    upright = (norms > 1e-9) & (np.abs(normals[:, 2]) <= np.sin(MAX_TILT_RAD))
    if not upright.any():
        return None
    normals, offsets = normals[upright], offsets[upright]
    free_points = np.ascontiguousarray(points[:, free])
    tolerance = np.float32(tolerance_m)
    plane_normals, plane_offsets = normals.astype(np.float32), offsets.astype(np.float32)
    counts = _walls.plane_counts(plane_normals, plane_offsets, free_points, tolerance)
    for k in np.argsort(-counts, kind="stable")[:8]:  # the best few, until one is a wall
        a, b, c = plane_normals[k]
        on = np.abs(a * free_points[0] + b * free_points[1] + c * free_points[2]
                    + plane_offsets[k]) <= tolerance
        wall = _as_wall(free_points[:, on], normals[k], float(offsets[k]),
                        min_height_m=min_height_m, min_length_m=min_length_m)
        if wall is not None and (not found or (_square(wall, found[0]) and not any(
                _turn_rad(wall, other) <= MAX_SQUARE_RAD for other in found))):
            return wall
    return None


def _turn_rad(a: Wall, b: Wall) -> float:
    """The angle between the walls' inward directions on the support, in ``[0, pi]``."""
    angle = abs(np.arctan2(a.normal[1], a.normal[0]) - np.arctan2(b.normal[1], b.normal[0]))
    return float(min(angle, 2 * np.pi - angle))


def _square(a: Wall, b: Wall) -> bool:
    """Whether the walls' feet are parallel or square, within :data:`MAX_SQUARE_RAD`."""
    off = _turn_rad(a, b) % (np.pi / 2)
    return bool(min(off, np.pi / 2 - off) <= MAX_SQUARE_RAD)


def _as_wall(on: np.ndarray, normal: np.ndarray, offset: float, *, min_height_m: float,
             min_length_m: float) -> Wall | None:
    """The wall of the plane (``normal``, ``offset``) and its samples ``on`` (``(3, n)``),
    or None where it is too low, too short or passes through the origin."""
    # (The plane's own tests first: they cost nothing beside the samples'.)
    if on.shape[1] < 20 or abs(offset) < MIN_ORIGIN_DISTANCE_M:
        return None
    sign = 1.0 if offset > 0 else -1.0
    if normal[2] * sign < -np.sin(MAX_INWARD_LEAN_RAD):
        return None
    along = np.array([-normal[1], normal[0]]) / max(float(np.hypot(*normal[:2])), 1e-9)
    position = along @ on[:2]
    run = _longest_run(position)
    if run is None or run[1] - run[0] < min_length_m:
        return None
    on = on[:, (position >= run[0]) & (position <= run[1])]
    low_h, high_h = np.percentile(on[2], [5, 95])
    if high_h - low_h < min_height_m:
        return None
    return Wall(normal=tuple(float(v) * sign for v in normal), offset_m=abs(offset),
                top_m=float(high_h))


def _longest_run(position_m: np.ndarray) -> tuple[float, float] | None:
    """The longest stretch of the samples' positions along a plane with no gap wider than
    :data:`MAX_GAP_M` (a wall is one piece; samples of other things that happen to lie in
    its plane, across the tote, are not part of it), as its ends; None for no samples."""
    if position_m.size == 0:
        return None
    ordered = np.sort(position_m)
    breaks = np.flatnonzero(np.diff(ordered) > MAX_GAP_M)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [ordered.size - 1]])
    k = int(np.argmax(ordered[ends] - ordered[starts]))
    return float(ordered[starts[k]]), float(ordered[ends[k]])


@lru_cache(maxsize=8)
def _triples(n: int, iterations: int) -> np.ndarray:
    """The hypotheses' index triples for ``n`` samples, the same for every frame
    (:data:`SEED`)."""
    triples = np.random.default_rng(SEED).integers(0, n, size=(iterations, 3))
    triples.flags.writeable = False
    return triples


def tote_walls(frame: SupportFrame, edge: np.ndarray, *, tolerance_m: float) -> Walls | None:
    """The walls of a tote the camera looks into (:func:`find_walls`), or None.

    Looked for only where something raised reaches the view's ``edge``: a tote's walls
    always do, a table's objects seldom (and the search costs a few milliseconds).

    Parameters
    ----------
    frame
        The camera samples in the support's frame (``h x w`` arrays, metres).
    edge
        ``h x w`` bool, the view's edge and the samples beside it
        (:func:`skelgrasp.view.intruders.view_edge`).
    tolerance_m
        The support fit's inlier distance (metres); a wall's samples lie within
        :data:`WALL_TOLERANCE` times this of its plane.
    """
    if not (frame.raised & edge).any():
        return None
    return find_walls(frame.x, frame.y, frame.h, frame.raised,
                      tolerance_m=WALL_TOLERANCE * tolerance_m,
                      min_height_m=MIN_WALL_HEIGHT_M, min_length_m=MIN_WALL_LENGTH_M,
                      iterations=WALL_ITERATIONS)
