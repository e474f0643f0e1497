""":mod:`skelgrasp.fit.clearance`'s kernel in NumPy: every sample of every box at once."""

import numpy as np


def box_max(heights: np.ndarray, hidden: np.ndarray, axes: np.ndarray, span: np.ndarray,
            t: np.ndarray, across: np.ndarray, mirrored: bool) -> np.ndarray:
    """``_clearance.box_max``: the samples' table, -inf where off the view, unknown or
    hidden (``hidden`` empty: none), and its maximum per box."""
    x0, y0, c, s = axes
    lo, hi = span
    along = lo[:, None] + t[None, :] * (hi - lo)[:, None]
    if mirrored:
        along = np.concatenate([along, -along], axis=1)
    a, b = along[:, :, None], across[None, None, :]
    x = np.rint(x0[:, None, None] + a * c[:, None, None] - b * s[:, None, None])
    y = np.rint(y0[:, None, None] + a * s[:, None, None] + b * c[:, None, None])
    height, width = heights.shape
    inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
    at = (np.clip(y, 0, height - 1).astype(np.intp), np.clip(x, 0, width - 1).astype(np.intp))
    seen = heights[at]
    known = inside & ~np.isnan(seen)
    if hidden.size:
        known &= ~hidden.astype(bool)[at]
    values = np.where(known, seen, -np.inf).astype(heights.dtype)
    return values.reshape(len(x0), -1).max(axis=1)
