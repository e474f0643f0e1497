"""Beyond the paper's rectangle: the pads outside the opening and the palm above the fingers.

The paper checks the rectangle between the open jaws. A real parallel gripper also has its
pads' thickness beyond the opening, and a palm, wider than the fingers, that comes down to a
finger's length above the fingertips: in a bin, the palm meets the wall long before a
finger does. In the top-down view every height is known, so both are checked for each
candidate that passed step 4.
"""

from __future__ import annotations

import numpy as np


def box_max(heights_m: np.ndarray, centres_px: np.ndarray, angles_rad: np.ndarray, *,
            along_px: tuple[float, float], across_px: float, step_px: float,
            mirrored: bool = False) -> np.ndarray:
    """Highest height (metres) inside an oriented box around each candidate, NaN ignored.

    The box spans ``along_px`` (from, to) along each candidate's closing axis and
    ``+-across_px`` across it, sampled every ``step_px``; ``mirrored`` adds its mirror image
    through the centre (the two pads). Outside the image counts as nothing there (-inf);
    a box with no height seen is -inf.
    """
    n = len(centres_px)
    if n == 0:
        return np.zeros(0)
    lo, hi = along_px
    along = np.arange(lo, hi + 1e-9, step_px)
    if along.size == 0 or along[-1] < hi - 1e-9:
        along = np.append(along, hi)
    if mirrored:
        along = np.concatenate([along, -along])
    across = np.linspace(-across_px, across_px, max(2, int(np.ceil(2 * across_px / step_px)) + 1))
    c, s = np.cos(angles_rad)[:, None, None], np.sin(angles_rad)[:, None, None]
    a, b = along[None, :, None], across[None, None, :]
    x = np.rint(centres_px[:, 0, None, None] + a * c - b * s).astype(np.intp)
    y = np.rint(centres_px[:, 1, None, None] + a * s + b * c).astype(np.intp)
    height, width = heights_m.shape
    inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
    values = heights_m[np.clip(y, 0, height - 1), np.clip(x, 0, width - 1)]
    values = np.where(inside & np.isfinite(values), values, -np.inf)
    return values.reshape(n, -1).max(axis=1)
