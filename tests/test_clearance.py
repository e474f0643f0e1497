"""The gripper as it is: pads beyond the opening and the palm above the fingers."""

import math

import numpy as np
import pytest

from skelgrasp import GraspDetector
from skelgrasp.fit.clearance import box_max
from skelgrasp.steps.sampling import evenly
from skelgrasp.synthetic import Box, Cylinder, render
from skelgrasp.types import GripperSpec


def test_box_max_sees_exactly_what_lies_in_the_box():
    heights = np.zeros((100, 100), dtype=np.float32)
    heights[50, 70] = 0.3  # 20 px right of the centre
    centre = np.array([[50.0, 50.0]])
    # Along the closing axis (angle 0) from 15 to 25 px: the spike is inside.
    assert box_max(heights, centre, np.array([0.0]), along_px=(15, 25), across_px=2,
                   step_px=1)[0] == pytest.approx(0.3)
    # Turned a quarter: the box now runs down the image, the spike is beside it.
    assert box_max(heights, centre, np.array([math.pi / 2]), along_px=(15, 25),
                   across_px=2, step_px=1)[0] == 0.0
    # Mirrored: the spike at -20 px is found as well.
    heights[50, 70], heights[50, 30] = 0.0, 0.2
    assert box_max(heights, centre, np.array([0.0]), along_px=(15, 25), across_px=2,
                   step_px=1, mirrored=True)[0] == pytest.approx(0.2)
    assert box_max(heights, centre, np.array([0.0]), along_px=(15, 25), across_px=2,
                   step_px=1)[0] == 0.0
    # Hidden, unknown (NaN) and beyond the image count as nothing there.
    assert box_max(heights, centre, np.array([0.0]), along_px=(15, 25), across_px=2,
                   step_px=1, mirrored=True, hidden=heights > 0.1)[0] == 0.0
    assert box_max(heights, centre, np.array([0.0]), along_px=(60, 80), across_px=2,
                   step_px=1)[0] == -np.inf  # every sample beyond the image's right edge
    heights[50, 70] = np.inf  # higher than anything: an obstacle, not unknown
    assert box_max(heights, centre, np.array([0.0]), along_px=(15, 25), across_px=2,
                   step_px=1)[0] == np.inf
    heights[:] = np.nan
    assert box_max(heights, centre, np.array([0.0]), along_px=(15, 25), across_px=2,
                   step_px=1)[0] == -np.inf


def test_gripper_spec_holds_its_open_fingers():
    with pytest.raises(ValueError, match="palm_length_m"):
        GripperSpec(palm_length_m=0.10)
    with pytest.raises(ValueError, match="pad_thickness_m must be positive"):
        GripperSpec(pad_thickness_m=0.0)


def palm_footprint_clear(scene, grasp, gripper, px_per_m):
    """On the noise-free render: nothing under the palm (seen straight down) is higher than
    its underside, a finger's length above the fingertips (3 cm below the top)."""
    heights = scene.table_z - scene.depth
    top = scene.table_z - grasp.pose.position_m[2]
    clear = box_max(heights, np.array([grasp.rect.center_px]),
                    np.array([grasp.rect.angle_rad]),
                    along_px=(-0.5 * gripper.palm_length_m * px_per_m,
                              0.5 * gripper.palm_length_m * px_per_m),
                    across_px=0.5 * gripper.palm_width_m * px_per_m, step_px=1)[0]
    return clear <= top - 0.03 + gripper.finger_length_m


def test_palm_clears_a_tall_wall_beside_the_object():
    # A 4 cm wide bar 5 cm from a 20 cm drum too big to grasp: across the bar, the 15 cm
    # palm would hit the drum; the grasp must turn or move so that it clears.
    bar = Box(x=0.0, y=0.0, yaw=math.pi / 2, lx=0.12, ly=0.04, h=0.05)
    wall = Cylinder(x=0.17, y=0.0, radius=0.10, h=0.20)
    scene = render([bar, wall])
    detection = GraspDetector(scene.intrinsics).detect(scene.depth)
    grasp = detection.grasp
    assert grasp is not None, detection.reason
    x, y = grasp.rect.center_px
    assert scene.labels[int(round(y)), int(round(x))] == 1
    px_per_m = scene.intrinsics.fx / grasp.pose.position_m[2]
    assert palm_footprint_clear(scene, grasp, GripperSpec(), px_per_m)
    verdicts = {c.verdict for c in detection.candidates}
    assert "palm_collision" in verdicts


def test_sample_positions_are_linspace_made_once_and_read_only():
    first = evenly(-0.5, 0.5, 7, np.float32)
    assert first.dtype == np.float32
    assert np.array_equal(first, np.linspace(-0.5, 0.5, 7, dtype=np.float32))
    assert evenly(-0.5, 0.5, 7, np.float32) is first
    with pytest.raises(ValueError):
        first[0] = 1.0
