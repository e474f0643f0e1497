""":mod:`skelgrasp.view.walls`' kernels in NumPy and OpenCV."""

import cv2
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


def reached(seeds: np.ndarray, allowed: np.ndarray, steps: int) -> np.ndarray:
    out = seeds.view(np.uint8).copy()
    square = np.ones((3, 3), np.uint8)
    for _ in range(steps):
        out = cv2.dilate(out, square) & allowed.view(np.uint8) | out
    return out.view(bool)


def row_spacing(x: np.ndarray, y: np.ndarray) -> float:
    with np.errstate(invalid="ignore"):
        steps = np.hypot(np.diff(x, axis=1), np.diff(y, axis=1))
    return float(np.median(steps[~np.isnan(steps)])) if (~np.isnan(steps)).any() else np.nan


def plane_counts(normals: np.ndarray, offsets: np.ndarray, points: np.ndarray,
                 tolerance: np.float32) -> np.ndarray:
    # Element by element, left to right, as the kernel sums (no BLAS product).
    distances = (normals[:, 0:1] * points[0] + normals[:, 1:2] * points[1]
                 + normals[:, 2:3] * points[2] + offsets[:, None])
    return np.count_nonzero(np.abs(distances) <= tolerance, axis=1)
