"""Step 3: a grasp rectangle at each skeleton point (paper Section III-C, eqs. 5-10)."""

from __future__ import annotations

import math

import numpy as np

from skelgrasp.steps import _rectangles

PAIR_TABLE_MAX = 60_000
"""Point-centre pairs up to which :func:`line_angles` sums over all pairs (measured here:
quicker than the disc's rows below about 250 skeleton pixels)."""


def fold_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Fold angles (radians) into ``(-pi/2, pi/2]``: a two-finger grasp is symmetric. A
    float gives a float.

    Returns
    -------
    float or float array, radians
        Of ``angle``'s shape, in ``(-pi/2, pi/2]``.
    """
    if isinstance(angle, float):
        # Python's float remainder is NumPy's, bit for bit, at a tenth of a 0-d array's
        # cost (a detection folds a dozen single angles).
        folded = (angle + math.pi / 2) % math.pi - math.pi / 2
        return folded + math.pi if folded <= -math.pi / 2 + 1e-12 else folded
    folded = np.mod(np.asarray(angle, dtype=float) + math.pi / 2, math.pi) - math.pi / 2
    return np.where(folded <= -math.pi / 2 + 1e-12, folded + math.pi, folded)


def line_angles(points_px: np.ndarray, centres_px: np.ndarray, *, radius_px: float
                ) -> np.ndarray:
    """Direction of the line fitted to the points near each centre (orthogonal regression).

    For each centre q, the points within ``radius_px`` of q (the local skeleton) give the
    scatter s_xx, s_yy, s_xy about their mean (paper eqs. 5-9); the total-least-squares line
    has direction theta = 0.5 atan2(2 s_xy, s_xx - s_yy), measured from +x toward +y.
    This is the stable form of the paper's eq. 10, whose slope b divides by s_xy and fails
    for axis-aligned skeletons. An isotropic neighbourhood (a single point, a blob) gives
    theta = 0. Returns ``(m,)`` angles in ``(-pi/2, pi/2]``.

    Parameters
    ----------
    points_px : (n, 2) float array, pixels
        The skeleton's pixels ``(x, y)``.
    centres_px : (m, 2) float array, pixels
        The centres whose local lines are wanted.
    radius_px : float, pixels
        The neighbourhood's radius (``inf``: all the points, the major axis).
    """
    points = np.asarray(points_px, dtype=float)
    centres = np.asarray(centres_px, dtype=float)
    x, y = points[:, 0], points[:, 1]
    # Per point 1, x, y, x^2, y^2, xy: summed over each centre's neighbours.
    moments = np.stack([np.ones_like(x), x, y, x * x, y * y, x * y], axis=1)
    # On whole pixels (the skeleton's) the moments are whole numbers, summed exactly in
    # any order: the disc's runs give the pairs' bits, and are quicker for large skeletons.
    on_grid = (math.isfinite(radius_px) and len(points) * len(centres) > PAIR_TABLE_MAX
               and np.array_equal(points, np.rint(points))
               and np.array_equal(centres, np.rint(centres)))
    if on_grid:
        sums = _disc_sums(points, moments, centres, radius_px)
    else:
        sums = _rectangles.pair_sums(points, moments, centres, radius_px * radius_px)
    double_sxy, spread, tiny = _rectangles.scatter_terms(sums)
    # (The arctangent stays NumPy's: on some machines it runs its own SIMD version, which
    # a compiled one would not match bit for bit.)
    return _rectangles.directions(np.arctan2(double_sxy, spread), tiny.view(np.uint8))


def _disc_sums(points: np.ndarray, moments: np.ndarray, centres: np.ndarray,
               radius_px: float) -> np.ndarray:
    """The pairs' sums (``_rectangles.pair_sums``), for points and centres on whole
    pixels: the points sorted by row and column, each row of a centre's disc is one run
    of them, summed from prefix sums, so the cost grows with the disc's rows, not with
    the pairs. The moments are whole numbers, so every order of summing gives the same
    bits."""
    reach = int(math.floor(radius_px))
    both = np.concatenate([points, centres]).astype(np.int64)
    low = both.min(axis=0) - reach - 1
    span = int(both[:, 0].max() - low[0]) + reach + 2  # a row's key range, no overlap
    px = points.astype(np.int64) - low
    key = px[:, 1] * span + px[:, 0]
    order = np.argsort(key, kind="stable")
    key = key[order]
    prefix = np.concatenate([np.zeros((1, moments.shape[1])),
                             np.cumsum(moments[order], axis=0)])
    cx, cy = (centres.astype(np.int64) - low).T
    sums = np.zeros((len(centres), moments.shape[1]))
    limit = radius_px * radius_px
    for dy in range(-reach, reach + 1):
        # The widest half-span w with w^2 + dy^2 <= r^2, as the pair test counts it.
        w = int(math.floor(math.sqrt(max(limit - dy * dy, 0.0))))
        while (w + 1) ** 2 + dy * dy <= limit:
            w += 1
        while w >= 0 and w * w + dy * dy > limit:
            w -= 1
        if w < 0:
            continue
        row = (cy + dy) * span + cx
        sums += (prefix[np.searchsorted(key, row + w, side="right")]
                 - prefix[np.searchsorted(key, row - w, side="left")])
    return sums


def rectangle_size_px(depth_m: np.ndarray, *, max_opening_m: float, finger_thickness_m: float,
                      focal_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Length and breadth (pixels) of the gripper's rectangle seen at depth ``depth_m``.

    The paper (Parameters v) projects the 10 cm x 2.5 cm WSG-50 rectangle from 0.8 m to
    about 80 x 20 px; here the projection is exact for each depth: size f / z.

    Parameters
    ----------
    depth_m : float or (n,) float array, metres
        The depth of each rectangle's object.
    max_opening_m : float, metres
        The gripper's widest opening (the rectangle's length).
    finger_thickness_m : float, metres
        The finger's thickness (its breadth).
    focal_px : float, pixels
        The camera's mean focal length.

    Returns
    -------
    length_px, breadth_px : float arrays of ``depth_m``'s shape, pixels
    """
    depth = np.asarray(depth_m, dtype=float)
    return max_opening_m * focal_px / depth, finger_thickness_m * focal_px / depth
