""":mod:`skelgrasp.view.intruders`' kernels in NumPy and OpenCV."""

import cv2
import numpy as np


def parts_touching(mask: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    count, labels = cv2.connectedComponents(mask.view(np.uint8), connectivity=8)
    touching = np.zeros(count, dtype=bool)
    touching[labels[seeds]] = True
    touching[0] = False
    return np.take(touching, labels)


def jumps(z: np.ndarray, share: np.float32) -> np.ndarray:
    jump = np.zeros(z.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        dx = np.abs(np.diff(z, axis=1)) > share * z[:, 1:]
        dy = np.abs(np.diff(z, axis=0)) > share * z[1:, :]
    jump[:, 1:] |= dx
    jump[:, :-1] |= dx
    jump[1:, :] |= dy
    jump[:-1, :] |= dy
    return jump
