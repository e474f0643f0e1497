"""Step 2: the object's centroid and skeleton in the image plane."""

from __future__ import annotations

import cv2
import numpy as np

from skelgrasp.masks import as_cells, bounding_rect, padded
from skelgrasp.medians import flagged_median
from skelgrasp.steps import _skeleton


def centroid(mask: np.ndarray) -> tuple[float, float]:
    """Mean ``(x, y)`` pixel of the mask (paper Section III-B-1). The mask must not be empty."""
    # The count and coordinate sums in one pass (_skeleton.pyx), where OpenCV's moments
    # compute all ten up to the third order.
    count, sum_x, sum_y = _skeleton.cell_sums(as_cells(mask))
    return float(sum_x) / float(count), float(sum_y) / float(count)


def skeleton(mask: np.ndarray) -> np.ndarray:
    """Morphological skeleton of the ``H x W`` bool mask (paper Section III-B-2, Params iii).

    Lantuejoul's skeleton with the default 3 x 3 cross: the union over k of erode^k(mask)
    minus its opening. k erosions by the cross keep the pixels whose city-block distance
    to the background exceeds k, so a pixel at distance D is in the union exactly when no
    4-neighbour lies at D + 1: the skeleton is the distance's 4-neighbour maxima, found in
    three OpenCV passes rather than two per erosion (the same pixels; the tests compare
    it with the erosions). Computed on the mask's bounding box, since the cost grows with
    the image only through the box.
    """
    mask = np.asarray(mask, dtype=bool)
    out = np.zeros(mask.shape, dtype=bool)
    x0, y0, w, h = bounding_rect(mask)
    if w == 0:
        return out
    x1, y1 = x0 + w, y0 + h
    # One pixel of background around the box: the distance is to the mask's outside, the
    # crop's edge included (where the erosion met its padding).
    image = padded(mask[y0:y1, x0:x1].view(np.uint8))
    distance = cv2.distanceTransform(image, cv2.DIST_L1, 3)  # exact: integers in float32
    most = cv2.dilate(distance, cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3)))
    out[y0:y1, x0:x1] = ((distance > 0) & (distance >= most))[1:-1, 1:-1]
    return out


def core(skel: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The skeleton ``skel`` of ``mask`` without its branches into corners and noise bumps:
    the pixels at least half as far from the rim as its median pixel. A grasp centred where
    the object is thin beside its rim holds nothing; all of ``skel`` is kept if pruning would
    leave none.

    Returns
    -------
    (H, W) bool array
        The kept skeleton pixels, a subset of ``skel``.
    """
    if not skel.any():
        return skel
    depth = cv2.distanceTransform(as_cells(mask), cv2.DIST_L2, 3)
    keep = skel & (depth >= 0.5 * flagged_median(depth, skel))
    return keep if keep.any() else skel


def pixels_of(image: np.ndarray) -> np.ndarray:
    """``(n, 2)`` int ``(x, y)`` of the nonzero pixels of a sparse image, row by row."""
    found = cv2.findNonZero(as_cells(image))
    if found is None:
        return np.zeros((0, 2), dtype=np.int64)
    return found.reshape(-1, 2).astype(np.int64)
