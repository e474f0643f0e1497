""":mod:`skelgrasp.steps.rectangles`' line fits in NumPy: the sums over the table of all
point-centre pairs (a matrix product), the scatter and the fold in whole arrays."""

import numpy as np

from skelgrasp.steps.rectangles import fold_angle


def line_angles(points_px: np.ndarray, centres_px: np.ndarray, *, radius_px: float
                ) -> np.ndarray:
    points = np.asarray(points_px, dtype=float)
    centres = np.asarray(centres_px, dtype=float)
    x, y = points[:, 0], points[:, 1]
    moments = np.stack([np.ones_like(x), x, y, x * x, y * y, x * y], axis=1)
    double_sxy, spread, tiny = scatter_terms(pair_sums(points, moments, centres, radius_px))
    return directions(np.arctan2(double_sxy, spread), tiny)


def directions(theta2: np.ndarray, tiny: np.ndarray) -> np.ndarray:
    return fold_angle(np.where(tiny, 0.0, 0.5 * theta2))


def scatter_terms(sums: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


def pair_sums(points: np.ndarray, moments: np.ndarray, centres: np.ndarray,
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
