"""A heap's region cut into its objects' surfaces: at steps, folds and necks."""

import math

import numpy as np
import pytest
from scipy import ndimage

from skelgrasp.steps.surfaces import _nearest_cells, surface_parts

RES_M = 0.0015
PARTS = {"resolution_m": RES_M, "step_m": 0.005, "fold_rad": math.radians(30),
         "neck_m": 0.02}


def _grid(shape=(120, 160)):
    rows, cols = np.mgrid[:shape[0], :shape[1]]
    return rows * RES_M, cols * RES_M


def test_packages_meeting_at_a_fold_part_there():
    # A package lying flat beside one leaning on it at 40 degrees: the surface is one
    # piece (no step anywhere), but it folds where they meet.
    y, x = _grid()
    heights = np.where(x < 0.12, 0.04, 0.04 + (x - 0.12) * math.tan(math.radians(40)))
    mask = np.ones(heights.shape, dtype=bool)
    parts = surface_parts(mask, heights, **PARTS)
    assert len(parts) == 2
    high, low = parts
    assert heights[high].max() > heights[low].max()
    # Each part is its package, up to the cells about the fold.
    assert low[:, :70].mean() > 0.95 and not low[:, 90:].any()
    assert not surface_parts(mask, heights, **{**PARTS, "fold_rad": 0.0})[1:]


def test_items_touching_at_a_neck_part_there_and_a_limb_does_not():
    y, x = _grid()
    heights = np.full(x.shape, 0.03)
    # Two discs 6 cm across touching at a corner-like neck 1 cm wide.
    a = np.hypot(x - 0.05, y - 0.09) < 0.03
    b = np.hypot(x - 0.13, y - 0.09) < 0.03
    neck = (np.abs(y - 0.09) < 0.005) & (x > 0.07) & (x < 0.11)
    parts = surface_parts(a | b | neck, heights, **PARTS)
    assert len(parts) == 2
    assert {bool(part[a].all()) for part in parts} == {True, False}
    assert all(part[a].all() or part[b].all() for part in parts)
    assert len(surface_parts(a | b | neck, heights, **{**PARTS, "neck_m": 0.0})) == 1
    # An L of bars 3 cm wide: its limbs leave no core, it stays whole.
    bar = (x > 0.02) & (x < 0.05) & (y > 0.01) & (y < 0.15)
    foot = (x > 0.02) & (x < 0.2) & (y > 0.12) & (y < 0.15)
    assert len(surface_parts(bar | foot, heights, **PARTS)) == 1


def test_a_box_on_a_box_parts_at_the_step_highest_first_and_flanks_go_to_the_top():
    y, x = _grid()
    heights = np.full(x.shape, 0.03)
    top = (x > 0.06) & (x < 0.12) & (y > 0.04) & (y < 0.12)
    heights[top] = 0.06
    mask = np.ones(x.shape, dtype=bool)
    parts = surface_parts(mask, heights, **PARTS)
    assert len(parts) == 2
    assert parts[0][top].all()  # the top box first, with its rim
    assert parts[1][~top].mean() > 0.95


@pytest.mark.parametrize("mask_kind", ["empty", "flat"])
def test_nothing_to_cut(mask_kind):
    _, x = _grid()
    heights = np.full(x.shape, 0.03)
    mask = np.zeros(x.shape, dtype=bool)
    if mask_kind == "empty":
        assert surface_parts(mask, heights, **PARTS) == []
    else:
        mask[20:80, 30:100] = True
        (whole,) = surface_parts(mask, heights, **PARTS)
        assert np.array_equal(whole, mask)


@pytest.mark.parametrize("seed", range(40))
def test_nearest_cells_on_a_grown_box_are_the_whole_transforms(seed):
    # Sparse features on an integer grid tie often; the cells asked about lie in a box
    # that holds at least one feature, with nearer ones outside it.
    rng = np.random.default_rng(seed)
    height, width = (int(v) for v in rng.integers(30, 120, 2))
    features = rng.random((height, width)) < rng.uniform(0.002, 0.03)
    top, left = int(rng.integers(0, height // 2)), int(rng.integers(0, width // 2))
    asked = np.zeros((height, width), dtype=bool)
    rows_in, cols_in = int(rng.integers(3, height // 2)), int(rng.integers(3, width // 2))
    asked[top:top + rows_in, left:left + cols_in] = True
    features[top + 1, left + 1] = True
    rows, cols = np.nonzero(asked)
    whole = ndimage.distance_transform_edt(~features, return_distances=False,
                                           return_indices=True)
    near_rows, near_cols = _nearest_cells(features, rows, cols)
    np.testing.assert_array_equal(near_rows, whole[0][rows, cols])
    np.testing.assert_array_equal(near_cols, whole[1][rows, cols])
