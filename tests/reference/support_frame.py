""":mod:`skelgrasp.view.support_frame`'s kernel in NumPy and OpenCV."""

import cv2
import numpy as np


def raised(above: np.ndarray, rim: np.ndarray, opened: np.ndarray, least: int) -> np.ndarray:
    count, labels = cv2.connectedComponents((above & ~rim).view(np.uint8), connectivity=8)
    thin = np.bincount(labels.ravel(), minlength=count) >= least
    thin[0] = False
    return opened.astype(bool) | np.take(thin, labels)
