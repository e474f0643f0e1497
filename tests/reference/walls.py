""":mod:`skelgrasp.view.walls`' kernel in NumPy."""

import numpy as np


def flat(sx: np.ndarray, sy: np.ndarray, sh: np.ndarray, seen: np.ndarray,
         cos_limit: float) -> np.ndarray:
    # The surface's normal from the grid's two tangents (central differences).
    tr = np.stack([np.gradient(v, axis=0) for v in (sx, sy, sh)], axis=-1)
    tc = np.stack([np.gradient(v, axis=1) for v in (sx, sy, sh)], axis=-1)
    normal = np.cross(tr, tc)
    with np.errstate(invalid="ignore", divide="ignore"):
        up = np.abs(normal[..., 2]) / np.linalg.norm(normal, axis=-1)
    return seen & (up > np.float64(cos_limit))
