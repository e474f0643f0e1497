"""Step 2: the object's centroid and skeleton in the image plane."""

from __future__ import annotations

import cv2
import numpy as np


def centroid(mask: np.ndarray) -> tuple[float, float]:
    """Mean ``(x, y)`` pixel of the mask (paper Section III-B-1). The mask must not be empty."""
    ys, xs = np.nonzero(mask)
    return float(xs.mean()), float(ys.mean())


def skeleton(mask: np.ndarray) -> np.ndarray:
    """Morphological skeleton of the ``H x W`` bool mask (paper Section III-B-2, Params iii).

    Lantuejoul's skeleton with OpenCV erosion and dilation and the default 3 x 3 cross:
    the union over k of erode^k(mask) minus its opening. Computed on the mask's bounding
    box, since the cost grows with the image only through the box.
    """
    out = np.zeros(mask.shape, dtype=bool)
    ys, xs = np.nonzero(mask)
    if ys.size == 0:
        return out
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    # One pixel of background around the box keeps the erosion from treating the crop's
    # edge as object.
    image = np.pad(mask[y0:y1, x0:x1].astype(np.uint8), 1)
    kernel = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    skel = np.zeros_like(image)
    while image.any():
        eroded = cv2.erode(image, kernel)
        opened = cv2.dilate(eroded, kernel)
        skel |= image & ~opened
        image = eroded
    out[y0:y1, x0:x1] = skel[1:-1, 1:-1].astype(bool)
    return out
