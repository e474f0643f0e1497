"""The highest thing under an oriented box of the top-down view: what a pad, a finger's
path or the palm would meet (:mod:`skelgrasp.steps.fingers` checks the gripper with it).
"""

from __future__ import annotations

import numpy as np


def box_max(heights_m: np.ndarray, centres_px: np.ndarray, angles_rad: np.ndarray, *,
            along_px: tuple[float | np.ndarray, float | np.ndarray], across_px: float,
            step_px: float, mirrored: bool = False) -> np.ndarray:
    """Highest height (metres) inside an oriented box around each candidate, NaN ignored.

    The box spans ``along_px`` (from, to; one value for all candidates or one each) along
    each candidate's closing axis and ``+-across_px`` across it, sampled at most ``step_px``
    apart, both ends included; ``mirrored`` adds its mirror image through the centre (the
    two pads). Outside the image counts as nothing there (-inf); a box with no height seen
    is -inf.
    """
    n = len(centres_px)
    if n == 0:
        return np.zeros(0)
    lo = np.broadcast_to(np.asarray(along_px[0], dtype=float), (n,))
    hi = np.broadcast_to(np.asarray(along_px[1], dtype=float), (n,))
    count = max(2, int(np.ceil(np.max(hi - lo) / step_px)) + 1)
    along = lo[:, None] + np.linspace(0.0, 1.0, count)[None, :] * (hi - lo)[:, None]
    if mirrored:
        along = np.concatenate([along, -along], axis=1)
    across = np.linspace(-across_px, across_px, max(2, int(np.ceil(2 * across_px / step_px)) + 1))
    c, s = np.cos(angles_rad)[:, None, None], np.sin(angles_rad)[:, None, None]
    a, b = along[:, :, None], across[None, None, :]
    x = np.rint(centres_px[:, 0, None, None] + a * c - b * s)
    y = np.rint(centres_px[:, 1, None, None] + a * s + b * c)
    # A border of -inf around the heights (and -inf for NaN): a sample outside the image
    # lands on the border, so one lookup answers for both.
    height, width = heights_m.shape
    padded = np.full((height + 2, width + 2), -np.inf, dtype=heights_m.dtype)
    padded[1:-1, 1:-1] = np.where(np.isfinite(heights_m), heights_m, -np.inf)
    flat = ((np.clip(y, -1, height) + 1) * (width + 2) + np.clip(x, -1, width) + 1)
    values = np.take(padded.ravel(), flat.astype(np.intp))
    return values.reshape(n, -1).max(axis=1)
