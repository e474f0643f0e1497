"""Dropouts as obstacles to the fingers (``dropout_obstacle_m``): an object that returned no
depth is not free space, a depth edge's narrow band is."""

import dataclasses
import math

import numpy as np

from skelgrasp import DetectorConfig, GraspDetector
from skelgrasp.fit.clearance import dropouts_guarded
from skelgrasp.steps.rectangles import fold_angle
from skelgrasp.synthetic import Box, render


def test_a_wide_dropout_rises_to_its_rims_highest_seen_cell():
    heights = np.zeros((12, 12), dtype=np.float32)
    heights[2:5, 2:9] = 0.05   # an object above the hole
    heights[9, 9] = 0.08       # beside the hole's corner only, diagonally
    heights[9, 3] = np.nan     # an unknown cell is no rim
    heights[11, 1:10] = 0.03   # the narrow strip's rim
    dropouts = np.zeros((12, 12), dtype=bool)
    dropouts[5:9, 3:9] = True  # 4 x 6 cells: reaches 2 cells from its rim
    dropouts[10, 2:9] = True   # a strip one cell wide: reaches 1
    guarded = dropouts_guarded(heights, dropouts, wide_cells=1.5)
    np.testing.assert_array_equal(guarded[5:9, 3:9], np.float32(0.08))
    np.testing.assert_array_equal(guarded[10, 2:9], 0.0)
    np.testing.assert_array_equal(guarded[~dropouts], heights[~dropouts])
    # At exactly its reach, a dropout stays open.
    assert dropouts_guarded(heights, dropouts, wide_cells=2.0) is heights


def test_a_cell_beside_two_dropouts_is_the_rim_of_both():
    heights = np.zeros((9, 9), dtype=np.float32)
    heights[4, :] = 0.04
    dropouts = np.zeros((9, 9), dtype=bool)
    dropouts[0:4, :] = True
    dropouts[5:9, :] = True
    guarded = dropouts_guarded(heights, dropouts, wide_cells=1.0)
    np.testing.assert_array_equal(guarded[dropouts], np.float32(0.04))


def _box_with_dropout(y_from_m: float, y_to_m: float):
    """A 7 x 4 cm box on the table, 5 cm high, under the camera, with no depth in a 5 cm
    stretch beside its +y side from ``y_from_m`` to ``y_to_m``."""
    scene = render([Box(x=0.0, y=0.0, yaw=0.0, lx=0.07, ly=0.04, h=0.05)])
    k = scene.intrinsics
    rows, cols = np.mgrid[0:k.height, 0:k.width]
    x_m = (cols - k.cx) / k.fx * scene.depth
    y_m = (rows - k.cy) / k.fy * scene.depth
    hole = (y_m > y_from_m) & (y_m < y_to_m) & (np.abs(x_m) < 0.025)
    return dataclasses.replace(scene, depth=np.where(hole, 0.0, scene.depth))


def _closing_angle(scene, obstacle_m: float) -> float:
    detector = GraspDetector(scene.intrinsics,
                             config=DetectorConfig(dropout_obstacle_m=obstacle_m))
    detection = detector.detect(scene.depth, scene.rgb)
    assert detection.grasp is not None, detection.reason
    return fold_angle(detection.grasp.rect.angle_rad)


def test_the_jaws_keep_out_of_an_object_that_returned_no_depth():
    # The dropout touches the box's long side where a pad closing across the box (along
    # y, 4 cm) lands. Left open (the default), the jaws close across, a pad in it; as an
    # obstacle as high as the box, they close along the box (along x), both pads on the
    # seen table.
    scene = _box_with_dropout(0.0195, 0.06)
    assert abs(abs(_closing_angle(scene, 0.0)) - math.pi / 2) < 0.1
    assert abs(_closing_angle(scene, 0.008)) < 0.1


def test_a_depth_edges_narrow_band_stays_open():
    # 1 cm of no depth along the same side (reaching 5 mm from its rim, the box's side
    # among it): a band, not an object; the pad's path crosses it as before.
    scene = _box_with_dropout(0.0195, 0.0295)
    assert _closing_angle(scene, 0.008) == _closing_angle(scene, 0.0)
    assert abs(abs(_closing_angle(scene, 0.008)) - math.pi / 2) < 0.1
