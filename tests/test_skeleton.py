"""Step 2: centroid and morphological skeleton."""

import cv2
import numpy as np
import pytest

from skelgrasp.steps.skeleton import centroid, core, skeleton


def test_centroid_of_a_rectangle():
    mask = np.zeros((50, 80), dtype=bool)
    mask[10:21, 30:61] = True
    assert centroid(mask) == (45.0, 15.0)


def test_skeleton_of_a_bar_is_its_centre_line():
    mask = np.zeros((60, 120), dtype=bool)
    mask[20:31, 10:110] = True  # 11 px thick, centre row 25
    skel = skeleton(mask)
    ys, xs = np.nonzero(skel)
    middle = (xs > 20) & (xs < 100)
    assert middle.sum() > 50
    assert np.all(ys[middle] == 25)
    assert not (skel & ~mask).any()


def test_skeleton_stays_inside_and_handles_empty_and_border_masks():
    assert not skeleton(np.zeros((10, 10), dtype=bool)).any()
    full = np.ones((30, 30), dtype=bool)
    skel = skeleton(full)
    assert skel.any() and skel[15, 15]


def lantuejoul(mask):
    """The paper's skeleton as written: the union over k of erode^k(mask) minus its
    opening, by repeated erosions with the 3 x 3 cross (the image padded with background)."""
    image = np.pad(mask.astype(np.uint8), 1)
    kernel = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    skel = np.zeros_like(image)
    while image.any():
        eroded = cv2.erode(image, kernel)
        skel |= image & ~cv2.dilate(eroded, kernel)
        image = eroded
    return skel[1:-1, 1:-1].astype(bool)


@pytest.mark.parametrize("seed", range(4))
def test_skeleton_is_lantuejouls_by_erosions(seed):
    # Discs, boxes and speckle, touching the image's edges and each other: the distance
    # maxima are the erosions' skeleton pixel for pixel (maxima over 8 neighbours, or of
    # the L2 distance, would differ).
    rng = np.random.default_rng(seed)
    for _ in range(150):
        rows, cols = rng.integers(1, 80, 2)
        mask = np.zeros((rows, cols), dtype=bool)
        yy, xx = np.ogrid[:rows, :cols]
        for _ in range(rng.integers(1, 5)):
            cy, cx, r = rng.integers(0, rows), rng.integers(0, cols), rng.integers(1, 25)
            mask |= (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r
            mask[cy:cy + rng.integers(1, 20), cx:cx + rng.integers(1, 30)] = True
        mask ^= rng.random(mask.shape) < 0.05
        assert np.array_equal(skeleton(mask), lantuejoul(mask))


def test_skeleton_of_an_l_shape_follows_both_arms():
    mask = np.zeros((100, 100), dtype=bool)
    mask[10:90, 10:25] = True
    mask[75:90, 10:90] = True
    ys, xs = np.nonzero(skeleton(mask))
    assert ((xs > 15) & (xs < 20) & (ys < 60)).sum() > 20  # along the vertical arm
    assert ((ys > 80) & (ys < 85) & (xs > 40)).sum() > 20  # along the horizontal arm


def test_core_drops_the_branches_into_corners():
    # A 60 x 20 bar: Lantuejoul's skeleton runs along its middle (10 px from the rim) and
    # out into every corner; the core keeps what lies at least 5 px (half the median) inside.
    mask = np.zeros((40, 80), dtype=bool)
    mask[10:30, 10:70] = True
    skel = skeleton(mask)
    kept = core(skel, mask)
    ys, xs = np.nonzero(kept)
    inside = np.minimum.reduce([ys - 10, 29 - ys, xs - 10, 69 - xs])
    assert inside.min() >= 4 and kept.sum() < skel.sum()
    ys, xs = np.nonzero(skel & ~kept)
    assert np.minimum.reduce([ys - 10, 29 - ys, xs - 10, 69 - xs]).max() <= 4
    assert kept[19:21, 30:50].any(axis=0).all()
    assert not core(np.zeros_like(mask), mask).any()
