"""Sparse surfaces (``sparse_surface_m``, :mod:`skelgrasp.view.sparse`): a dark or shiny
object that returned depth at a few scattered pixels is an object, grasped across its true
width; speckle on a seen support and a hole with nothing in it are not."""

import math

import numpy as np
import pytest

from skelgrasp import DetectorConfig, GraspDetector
from skelgrasp.errors import InputError
from skelgrasp.fit.clearance import Footing
from skelgrasp.fit.contacts import contact_angles
from skelgrasp.steps.rectangles import fold_angle
from skelgrasp.synthetic import Box, render
from skelgrasp.view.sparse import (
    SPARSE_MIN_SAMPLES,
    SPARSE_SPREAD_M,
    sparse_fill,
    sparse_samples,
)

BOX = Box(x=0.01, y=-0.01, yaw=0.0, lx=0.12, ly=0.045, h=0.04)
"""A glasses case's size: its long side along the image's x."""


def _dark(kept: float, seed: int):
    """:data:`BOX` on the table, its pixels returning depth with probability ``kept`` (the
    rest 0, as a structured-light sensor loses black plastic), and its labels."""
    scene = render([BOX])
    rng = np.random.default_rng(seed)
    lost = (scene.labels == 1) & (rng.random(scene.depth.shape) >= kept)
    return np.where(lost, 0.0, scene.depth), scene


def _detect(depth, scene, **config):
    return GraspDetector(scene.intrinsics, config=DetectorConfig(**config)).detect(depth)


@pytest.mark.parametrize("kept, seed", [(0.1, 0), (0.1, 1), (0.1, 4), (0.2, 2)])
def test_a_box_seen_at_one_pixel_in_ten_is_grasped_across_its_width(kept, seed):
    depth, scene = _dark(kept, seed)
    if kept < 0.2:
        # Without the rule the box's samples are specks and the rest of it support.
        without = _detect(depth, scene, sparse_surface_m=0.0)
        assert without.grasp is None, without.reason
    grasp = _detect(depth, scene).grasp
    assert grasp is not None
    x, y = (int(round(v)) for v in grasp.rect.center_px)
    assert scene.labels[y, x] == 1
    # Closed across the 4.5 cm side (the image's y), the jaws open wider than it.
    assert abs(fold_angle(grasp.rect.angle_rad - math.pi / 2)) < math.radians(20)
    assert grasp.pose.opening_m > BOX.ly + 0.005


def test_speckle_on_a_seen_table_and_an_empty_hole_are_not_sparse_surfaces():
    table = render([])
    rng = np.random.default_rng(3)
    depth = table.depth.copy()
    # One pixel in twenty lifted 3 cm, none missing: noise, not a surface.
    depth[rng.random(depth.shape) < 0.05] -= 0.03
    # And a hole with nothing seen in it, the speckle around it.
    holed = depth.copy()
    holed[180:300, 260:380] = 0.0
    for frame in (depth, holed):
        detection = _detect(frame, table)
        assert detection.view.sparse is None
        assert detection.reason == _detect(frame, table, sparse_surface_m=0.0).reason


def _window(count: int, spread_m: float):
    """A 9 x 9 window (radius 4) holding ``count`` raised samples around a missing centre,
    half at 4 cm less ``spread_m`` and half at 4 cm plus it."""
    z = np.full((9, 9), np.nan, dtype=np.float32)
    h = np.zeros((9, 9), dtype=np.float32)
    above = np.zeros((9, 9), dtype=bool)
    cells = [(2, 2), (6, 6), (2, 6), (6, 2), (4, 2), (4, 6), (2, 4), (6, 4)][:count]
    for k, (r, c) in enumerate(cells):
        z[r, c] = 0.76
        h[r, c] = 0.04 + (spread_m if k % 2 else -spread_m)
        above[r, c] = True
    return z, h, above


@pytest.mark.parametrize("count", [SPARSE_MIN_SAMPLES - 1, SPARSE_MIN_SAMPLES])
def test_a_sparse_surface_needs_its_least_count_of_samples(count):
    z, h, above = _window(count, 0.0)
    # At 0.76 m, 4 samples of 0.00395 m/m apart are 12 mm: the window is 9 x 9.
    spacing = 0.012 / (4 * 0.76)
    kept = sparse_samples(z, h, above, above, spacing, radius_m=0.012)
    # Each sample's window holds all of them.
    assert kept[above].any() == (count >= SPARSE_MIN_SAMPLES)
    sources = np.zeros((9, 9), dtype=bool)
    sources[above] = True
    hole = ~above
    rows, cols, values = sparse_fill(h, sources, hole, radius_cells=4)
    filled = np.zeros((9, 9), dtype=bool)
    filled[rows, cols] = True
    assert filled[4, 4] == (count >= SPARSE_MIN_SAMPLES)
    assert not filled[above].any()
    np.testing.assert_allclose(values, 0.04, atol=1e-6)


@pytest.mark.parametrize("spread_m, holds", [(SPARSE_SPREAD_M * 0.99, True),
                                             (SPARSE_SPREAD_M * 1.01, False)])
def test_a_sparse_surface_is_one_height(spread_m, holds):
    z, h, above = _window(6, spread_m)
    sources = above.copy()
    rows, cols, _ = sparse_fill(h, sources, ~above, radius_cells=4)
    assert ((rows == 4) & (cols == 4)).any() == holds
    kept = sparse_samples(z, h, above, above, 0.012 / (4 * 0.76), radius_m=0.012)
    assert kept.any() == holds


def test_off_and_the_missing_share():
    z, h, above = _window(8, 0.0)
    spacing = 0.012 / (4 * 0.76)
    assert not sparse_samples(z, h, above, above, spacing, radius_m=0.0).any()
    assert not sparse_fill(h, above, ~above, radius_cells=0)[0].size
    # The same samples among seen depth are specks, not a sparse surface.
    seen = np.where(np.isnan(z), np.float32(0.8), z)
    assert not sparse_samples(seen, h, above, above, spacing, radius_m=0.012).any()


def test_a_contact_between_sparse_samples_is_unseen():
    # A wall face at x = 20 and x = 40 (vertical: a seen contact's angle is about 0).
    heights = np.zeros((20, 60), dtype=np.float32)
    heights[:, 20:40] = 0.05
    shadowed = np.zeros(heights.shape, dtype=bool)

    def angle(footing):
        return contact_angles(footing, np.array([[30.0, 10.0]]), np.zeros(1),
                              np.array([15.0]), (np.array([0.01]), np.array([0.005])),
                              px_per_m=1000.0, unseen_rad=0.3)[0]

    assert angle(Footing(heights_m=heights, shadowed=shadowed)) < math.radians(2)
    # The left face filled between a sparse surface's samples: taken at the cone's edge.
    sparse = np.zeros(heights.shape, dtype=bool)
    sparse[:, 18:30] = True
    assert angle(Footing(heights_m=heights, shadowed=shadowed, sparse=sparse)) == 0.3
    assert Footing(heights_m=heights, shadowed=shadowed).unseen is shadowed


@pytest.mark.parametrize("value", [-0.001, 0.051])
def test_config_bounds_the_sparse_spacing(value):
    with pytest.raises(InputError, match="sparse_surface_m must lie in"):
        DetectorConfig(sparse_surface_m=value)
