""":mod:`skelgrasp.view.workspace`'s kernels in NumPy and OpenCV: the hull of every flagged
point, and the raster's lookup by ``remap``."""

import cv2
import numpy as np


def convex_hull(x: np.ndarray, y: np.ndarray, flags: np.ndarray) -> np.ndarray | None:
    xy = np.stack([x[flags], y[flags]], axis=1)
    if len(xy) < 3:
        return None
    return cv2.convexHull(xy).reshape(-1, 2).astype(np.float64)


def in_raster(raster: np.ndarray, x: np.ndarray, y: np.ndarray, low_x: np.float32,
              low_y: np.float32, scale: np.float32) -> np.ndarray:
    i = (x - low_x) * scale + np.float32(1.0)
    j = (y - low_y) * scale + np.float32(1.0)
    return cv2.remap(raster, i, j, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                     borderValue=0).astype(bool)
