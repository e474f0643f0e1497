""":mod:`skelgrasp.masks`' kernels in NumPy."""

import cv2
import numpy as np


def part_areas(labels: np.ndarray, count: int) -> np.ndarray:
    return np.bincount(labels.ravel(), minlength=count)


def part_summary(labels: np.ndarray, count: int, covered: np.ndarray, objects: np.ndarray,
                 heights_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    top = np.full(count, -np.inf, dtype=np.float32)
    # Finite heights: maximum.at is fmax.at's equal.
    np.maximum.at(top, labels[objects], heights_m[objects])
    return part_areas(labels, count), np.bincount(labels[covered], minlength=count), top


def part_extents(labels: np.ndarray, count: int, wanted: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    cols, rows = cv2.findNonZero(np.take(wanted, labels).view(np.uint8)).reshape(-1, 2).T
    which = labels[rows, cols]
    extent = []
    for coords in (rows, cols):
        low = np.full(count, np.iinfo(np.int64).max)
        high = np.full(count, -1)
        np.minimum.at(low, which, coords)
        np.maximum.at(high, which, coords)
        extent.append(np.maximum(high - low + 1, 0))
    return extent[0], extent[1]


def part_maxima(labels: np.ndarray, values: np.ndarray, count: int) -> np.ndarray:
    from scipy import ndimage

    return ndimage.maximum(values, labels, index=np.arange(1, count)).astype(values.dtype)
