"""Step 1c: object region by flood fill with the inversion rule, or polygon fill."""

import cv2
import numpy as np
import pytest

from skelgrasp import DetectorConfig
from skelgrasp.masks import bounding_rect, box_of, dilated, largest_part, padded
from skelgrasp.steps.region import (
    RegionParams,
    grow_to_surface,
    object_region,
    smooth,
    split_at_steps,
    step_parts,
)


def region(loop_px, depth, *, loop_depth_m, **fields):
    """:func:`object_region` with the default config's parameters, ``fields`` in place of
    some."""
    return object_region(loop_px, depth, loop_depth_m=loop_depth_m,
                         params=RegionParams.from_config(DetectorConfig(), **fields))


def square_loop(x0, y0, x1, y1, step=4):
    top = [(x, y0) for x in range(x0, x1, step)]
    right = [(x1, y) for y in range(y0, y1, step)]
    bottom = [(x, y1) for x in range(x1, x0, -step)]
    left = [(x0, y) for y in range(y1, y0, -step)]
    return np.array(top + right + bottom + left)


def test_flood_fill_from_an_inside_seed():
    depth = np.full((100, 120), 0.75)
    mask = region(square_loop(20, 30, 60, 70), depth, loop_depth_m=0.75, smooth_px=0,
                  grow_step_m=0)
    assert mask[50, 40] and not mask[10, 10]
    assert abs(int(mask.sum()) - 41 * 41) < 5


def test_smoothing_removes_spurs():
    depth = np.full((100, 120), 0.75)
    loop = square_loop(20, 30, 60, 70)
    # A one-pixel spike out of the square and a separate speck.
    spiky = np.concatenate([loop[:3], [(30, 10)], loop[3:]])
    mask = region(spiky, depth, loop_depth_m=0.75, smooth_px=2, grow_step_m=0)
    assert not mask[15, 30] and mask[50, 40]
    assert not mask[:25].any()


def test_seed_outside_the_object_inverts_the_mask():
    # A C-shaped loop whose mean pixel lies in its opening, outside the object.
    c_shape = np.array([(10, 10), (90, 10), (90, 30), (30, 30), (30, 70), (90, 70), (90, 90),
                        (10, 90)])
    depth = np.full((100, 100), 0.75)
    seed = np.round(c_shape.mean(axis=0)).astype(int)
    mask = region(c_shape, depth, loop_depth_m=0.75, fill="flood", grow_step_m=0)
    assert not mask[seed[1], seed[0]]
    assert mask[50, 20] and mask[20, 60] and mask[80, 60]
    assert not mask[50, 60] and not mask[5, 5]


def test_polygon_fill_agrees_on_a_convex_loop():
    depth = np.full((100, 120), 0.75)
    loop = square_loop(20, 30, 60, 70)
    flood = region(loop, depth, loop_depth_m=0.75, fill="flood", grow_step_m=0)
    polygon = region(loop, depth, loop_depth_m=0.75, fill="polygon", grow_step_m=0)
    assert (flood ^ polygon).sum() <= 2


def test_hole_deeper_than_the_rim_is_removed():
    depth = np.full((100, 100), 0.74)
    ys, xs = np.mgrid[0:100, 0:100]
    hole = np.hypot(xs - 50, ys - 50) < 15
    depth[hole] = 0.80  # the table seen through a ring
    mask = region(square_loop(20, 20, 80, 80), depth, loop_depth_m=0.74, hole_depth_m=0.03)
    assert not mask[hole].any()
    assert mask[25, 50] and mask[50, 25]


def test_missing_depth_inside_is_kept():
    depth = np.full((100, 100), 0.74)
    depth[45:55, 45:55] = 0.0
    mask = region(square_loop(20, 20, 80, 80), depth, loop_depth_m=0.74)
    assert mask[50, 50]


def test_largest_part():
    mask = np.zeros((50, 50), dtype=bool)
    mask[5:10, 5:10] = True
    mask[20:40, 20:40] = True
    kept = largest_part(mask)
    assert kept[30, 30] and not kept[7, 7]


def test_partial_loop_grows_over_its_smooth_surface_only():
    # An L-shaped plateau at 0.75 m, a lower block at 0.77 m touching it, the table at 0.80.
    depth = np.full((120, 160), 0.80)
    depth[20:100, 20:45] = 0.75
    depth[75:100, 20:120] = 0.75
    depth[40:70, 45:90] = 0.77
    loop = square_loop(24, 24, 40, 60)  # a walk that closed around part of one arm
    mask = region(loop, depth, loop_depth_m=0.75)
    plateau = depth == 0.75
    # All but the rim pixels of the step (the surface ends where the depth jumps).
    assert (mask & plateau).sum() > 0.85 * plateau.sum()
    assert mask[78:97, 50:115].all()  # the other arm, far from the loop
    assert not (mask & (depth == 0.77)).any()
    assert not (mask & (depth == 0.80)).any()


@pytest.mark.parametrize("left_cells", [0, 3, 12])
def test_the_surface_a_mask_overlaps_most_is_grown_over(left_cells):
    # Two plateaus at 0.75 m apart from each other by a step down to 0.78 m: a mask over
    # the right one only, or over both with fewer of its cells on the left one, grows over
    # the right one; with more on the left, over the left one.
    depth = np.full((60, 100), 0.78)
    depth[10:50, 10:40] = 0.75
    depth[10:50, 60:90] = 0.75
    mask = np.zeros(depth.shape, dtype=bool)
    mask[28:32, 70:72] = True  # 8 cells on the right
    mask[28:28 + left_cells // 3, 25:28] = True  # 0, 3 or 12 on the left
    grown = grow_to_surface(mask, depth, deepest_m=0.76)
    left, right = grown[12:48, 12:38], grown[12:48, 62:88]
    assert left.all() != right.all() and left.all() == (left_cells > 8)
    assert (grown[mask]).all() and not grown[:, 45:55].any()


def test_smoothing_keeps_a_thin_part_whole_and_still_takes_spurs_off():
    # Bands of 2 and 3 pixels are thinner than the 5-pixel disc all along: the plain
    # opening erases them. With keep_thin, the 3-pixel band gets the 3-pixel disc's
    # opening, and the 2-pixel band, thinner than that too, stays as it is. A square's
    # one-pixel spur goes either way.
    thin, band = np.zeros((40, 60), dtype=bool), np.zeros((40, 60), dtype=bool)
    thin[18:20, 5:55] = True
    band[18:21, 5:55] = True
    for mask in (thin, band):
        assert not smooth(mask, radius_px=2).any()
    assert np.array_equal(smooth(thin, radius_px=2, keep_thin=True), thin)
    assert np.array_equal(smooth(band, radius_px=2, keep_thin=True), smooth(band, radius_px=1))
    assert smooth(band, radius_px=1).sum() >= 0.9 * band.sum()
    square = np.zeros((40, 60), dtype=bool)
    square[10:30, 10:30] = True
    spurred = square.copy()
    spurred[20, 30:40] = True
    for keep_thin in (False, True):
        assert np.array_equal(smooth(spurred, radius_px=2, keep_thin=keep_thin),
                              smooth(square, radius_px=2))


def test_a_labelling_on_an_even_box_numbers_the_parts_as_on_the_whole_image():
    # OpenCV numbers parts in the order its 2 x 2 block scan meets them: on a box starting
    # at an odd row or column, two parts can swap numbers (in most of these masks they do).
    rng = np.random.default_rng(0)
    for _ in range(100):
        mask = rng.random((61, 67)) < 0.2
        mask[:rng.integers(1, 20)] = False
        mask[:, :rng.integers(1, 20)] = False
        _, whole = cv2.connectedComponents(mask.view(np.uint8), connectivity=8)
        box = box_of(mask, 0, even=True)
        assert box[0].start % 2 == 0 and box[1].start % 2 == 0
        assert not mask[:box[0].start].any() and not mask[:, :box[1].start].any()
        _, boxed = cv2.connectedComponents(mask[box].view(np.uint8), connectivity=8)
        assert np.array_equal(whole[box], boxed)


def test_the_box_of_an_empty_mask_is_none_and_a_pad_is_clipped_to_the_image():
    assert box_of(np.zeros((5, 5), dtype=bool), 2) is None
    mask = np.zeros((10, 12), dtype=bool)
    mask[3:5, 9:11] = True
    assert box_of(mask, 2) == (slice(1, 7), slice(7, 12))
    assert box_of(mask, 2, even=True) == (slice(0, 7), slice(6, 12))
    # Looked for only within a box that holds the mask: the same box, the same rectangle.
    within = (slice(2, 8), slice(5, 12))
    assert box_of(mask, 2, even=True, within=within) == (slice(0, 7), slice(6, 12))
    assert bounding_rect(mask, within=within) == bounding_rect(mask) == (9, 3, 2, 2)
    assert bounding_rect(mask, within=(slice(0, 2), slice(0, 12))) == (0, 0, 0, 0)
    assert box_of(mask, 1, within=(slice(6, 10), slice(0, 12))) is None


def test_a_region_is_cut_at_its_steps_into_parts_highest_first():
    # Three plateaus side by side, 5, 7 and 6 cm high, one region: the cells at the foot of
    # each step (just over 5 mm) belong to no part.
    mask = np.zeros((10, 14), dtype=bool)
    mask[2:8, 1:13] = True
    heights = np.zeros(mask.shape, dtype=np.float32)
    heights[:, 1:5], heights[:, 5:9], heights[:, 9:13] = 0.05, 0.07, 0.06
    parts = step_parts(mask, heights, step_m=0.0051)
    assert [sorted(set(np.flatnonzero(p.any(axis=0)))) for p in parts] == [
        [5, 6, 7, 8], [10, 11, 12], [1, 2, 3]]
    assert all((p[2:8].any(axis=1)).all() and not p[:2].any() for p in parts)
    np.testing.assert_array_equal(split_at_steps(mask, heights, step_m=0.0051), parts[0])
    # Steps no higher than step_m do not cut, nor does a step_m of 0.
    assert len(step_parts(mask, heights, step_m=0.02)) == 1
    assert [p.sum() for p in step_parts(mask, heights, step_m=0.0)] == [mask.sum()]
    assert step_parts(np.zeros_like(mask), heights, step_m=0.005) == []


@pytest.mark.parametrize("dtype", [bool, np.uint8, np.int32, np.float32, np.float64])
def test_padded_is_a_constant_border(dtype):
    image = (np.arange(12).reshape(3, 4) % 3).astype(dtype)
    value = True if dtype is bool else 7
    out = padded(image, 2, value)
    assert out.dtype == image.dtype
    np.testing.assert_array_equal(out, np.pad(image, 2, constant_values=value))


@pytest.mark.parametrize(("size", "shape"), [(1, cv2.MORPH_RECT), (3, cv2.MORPH_RECT),
                                             (29, cv2.MORPH_RECT), (9, cv2.MORPH_ELLIPSE)])
def test_dilated_is_the_whole_images_dilation(size, shape):
    # Parts in the middle, at the image's edges and corners, and none: the box gives the
    # whole image's dilation cell for cell.
    rng = np.random.default_rng(size)
    kernel = cv2.getStructuringElement(shape, (size, size))
    for _ in range(40):
        mask = rng.random(tuple(rng.integers(1, 70, 2))) < rng.choice([0.0, 0.001, 0.02])
        whole = cv2.dilate(mask.view(np.uint8), kernel).view(bool)
        assert np.array_equal(dilated(mask, kernel), whole)
    mask = np.zeros((50, 60), dtype=bool)
    mask[0, 59] = True
    # A corner cell: a quarter of the square.
    assert dilated(mask, np.ones((29, 29), np.uint8)).sum() == 15 * 15
