"""Step 3: a grasp rectangle at each skeleton point (paper Section III-C, eqs. 5-10)."""

from __future__ import annotations

import math

import numpy as np

from skelgrasp import compiled

PAIR_TABLE_MAX = 60_000
"""Point-centre pairs up to which :func:`line_angles` sums over the table of all pairs
(measured here: quicker than the disc's rows below about 250 skeleton pixels)."""


def fold_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Fold angles (radians) into ``(-pi/2, pi/2]``: a two-finger grasp is symmetric. A
    float gives a float."""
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
    """
    points = np.asarray(points_px, dtype=float)
    centres = np.asarray(centres_px, dtype=float)
    x, y = points[:, 0], points[:, 1]
    # Per point 1, x, y, x^2, y^2, xy: summed over each centre's neighbours.
    moments = np.stack([np.ones_like(x), x, y, x * x, y * y, x * y], axis=1)
    # The table of pairs is quicker for small skeletons; both give the same bits. On whole
    # pixels the moments are whole numbers, summed exactly in any order: the compiled loop
    # gives the table's bits too.
    whole = np.array_equal(points, np.rint(points))
    on_grid = (math.isfinite(radius_px) and len(points) * len(centres) > PAIR_TABLE_MAX
               and whole and np.array_equal(centres, np.rint(centres)))
    if on_grid:
        sums = _disc_sums(points, moments, centres, radius_px)
    elif whole and compiled.enabled():
        sums = _pair_sums_loop(points, moments, centres, radius_px * radius_px)
    else:
        sums = _pair_sums(points, moments, centres, radius_px)
    if compiled.enabled():
        # (The arctangent stays NumPy's: on some machines it runs its own SIMD version,
        # which a compiled loop would not match bit for bit.)
        double_sxy, spread, tiny = _scatter_terms_loop(sums)
        return _direction_loop(np.arctan2(double_sxy, spread), tiny)
    double_sxy, spread, tiny = _scatter_terms(sums)
    return fold_angle(np.where(tiny, 0.0, 0.5 * np.arctan2(double_sxy, spread)))


def _scatter_terms(sums: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """From each row of :func:`line_angles`' moment sums (count, x, y, x^2, y^2, xy), twice
    the scatter's s_xy, s_xx - s_yy, and whether the scatter is below rounding noise
    (isotropic: no direction to fit)."""
    n, sx, sy, sx2, sy2, sxy_raw = sums.T
    mx, my = sx / n, sy / n
    sxx = sx2 - n * mx * mx
    syy = sy2 - n * my * my
    sxy = sxy_raw - n * mx * my
    tiny = np.abs(sxx - syy) + np.abs(sxy) < 1e-9 * np.maximum(sxx + syy, 1.0)
    return 2 * sxy, sxx - syy, tiny


@compiled.kernel
def _scatter_terms_loop(sums: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_scatter_terms` one row at a time (:mod:`skelgrasp.compiled`; NumPy's maximum:
    the first where it is not below the second, or NaN)."""
    m = sums.shape[0]
    double_sxy, spread = np.empty(m), np.empty(m)
    tiny = np.empty(m, dtype=np.bool_)
    for i in range(m):
        n = sums[i, 0]
        mx, my = sums[i, 1] / n, sums[i, 2] / n
        sxx = sums[i, 3] - n * mx * mx
        syy = sums[i, 4] - n * my * my
        sxy = sums[i, 5] - n * mx * my
        total = sxx + syy
        floor = total if total >= 1.0 or np.isnan(total) else 1.0
        tiny[i] = abs(sxx - syy) + abs(sxy) < 1e-9 * floor
        double_sxy[i], spread[i] = 2 * sxy, sxx - syy
    return double_sxy, spread, tiny


@compiled.kernel
def _direction_loop(theta2: np.ndarray, tiny: np.ndarray) -> np.ndarray:
    """Half of each ``theta2`` (0 where ``tiny``), folded as :func:`fold_angle` folds it
    (:mod:`skelgrasp.compiled`; numba's float remainder is Python's, which is NumPy's)."""
    out = np.empty(theta2.shape[0])
    half_pi = math.pi / 2
    for i in range(theta2.shape[0]):
        angle = 0.0 if tiny[i] else 0.5 * theta2[i]
        folded = (angle + half_pi) % math.pi - half_pi
        out[i] = folded + math.pi if folded <= -half_pi + 1e-12 else folded
    return out


def _pair_sums(points: np.ndarray, moments: np.ndarray, centres: np.ndarray,
               radius_px: float) -> np.ndarray:
    """``(m, 6)`` sums of ``moments`` over the points within ``radius_px`` of each centre,
    from the table of all pairs."""
    x, y = points[:, 0], points[:, 1]
    sums = np.zeros((len(centres), moments.shape[1]))
    # Rows in blocks keep the pairwise table small for large skeletons; x and y apart,
    # since NumPy reduces a trailing axis of 2 slowly.
    for start in range(0, len(centres), 512):
        block = centres[start:start + 512]
        dx = block[:, 0, None] - x[None, :]
        dy = block[:, 1, None] - y[None, :]
        near = (dx * dx + dy * dy <= radius_px * radius_px).astype(float)
        sums[start:start + 512] = near @ moments
    return sums


@compiled.kernel
def _pair_sums_loop(points: np.ndarray, moments: np.ndarray, centres: np.ndarray,
                    radius_sq: float) -> np.ndarray:
    """:func:`_pair_sums` one pair at a time (:mod:`skelgrasp.compiled`; the same bits for
    moments that are whole numbers, as the table's product sums them in another order)."""
    sums = np.zeros((centres.shape[0], moments.shape[1]))
    for i in range(centres.shape[0]):
        for j in range(points.shape[0]):
            dx = centres[i, 0] - points[j, 0]
            dy = centres[i, 1] - points[j, 1]
            if dx * dx + dy * dy <= radius_sq:
                for k in range(moments.shape[1]):
                    sums[i, k] += moments[j, k]
    return sums


def _disc_sums(points: np.ndarray, moments: np.ndarray, centres: np.ndarray,
               radius_px: float) -> np.ndarray:
    """What :func:`_pair_sums` gives, for points and centres on whole pixels: the points
    sorted by row and column, each row of a centre's disc is one run of them, summed from
    prefix sums, so the cost grows with the disc's rows, not with the pairs. The moments
    are whole numbers, so every order of summing gives the same bits."""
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
    """
    depth = np.asarray(depth_m, dtype=float)
    return max_opening_m * focal_px / depth, finger_thickness_m * focal_px / depth
