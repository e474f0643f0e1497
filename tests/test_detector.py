"""End to end on rendered scenes: known geometry in, known grasp out, for every strategy."""

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from skelgrasp import DetectorConfig, GraspDetector
from skelgrasp.errors import InputError
from skelgrasp.io import read_frame
from skelgrasp.steps.rectangles import fold_angle
from skelgrasp.steps.selection import (
    VERDICTS,
    JudgementParams,
    judge_rectangles,
    object_zone,
    sample_code,
)
from skelgrasp.synthetic import (
    Box,
    Cylinder,
    add_noise,
    ball_scene,
    box_scene,
    clutter_scene,
    cylinder_scene,
    l_shape_scene,
    render,
    ring_scene,
)

SCENES = {
    "box": box_scene,
    "cylinder": cylinder_scene,
    "ball": ball_scene,
    "l_shape": l_shape_scene,
    "ring": ring_scene,
}
NOISE_SEEDS = (None, 1, 2, 3)


def scene_for(name, seed):
    scene = SCENES[name]() if name != "clutter" else clutter_scene(0)
    return scene if seed is None else add_noise(scene, seed)


def detect(scene, strategy="skeleton", **config):
    detector = GraspDetector(scene.intrinsics, config=DetectorConfig(**config),
                             strategy=strategy)
    return detector.detect(scene.depth, scene.rgb)


def label_at(scene, grasp):
    x, y = grasp.rect.center_px
    return int(scene.labels[int(round(y)), int(round(x))])


def assert_physically_valid(scene, grasp, label, th=0.025):
    """The chosen rectangle passes step 4 on the noise-free truth: the object's true mask,
    the exact depth, a threshold a little below th for the sensor's noise."""
    clean = render(scene.objects, scene.intrinsics, scene.table_z)
    mask = clean.labels == label
    rect = grasp.rect
    judgement = judge_rectangles(
        np.array([rect.center_px]), np.array([rect.angle_rad]), np.array([rect.length_px]),
        np.array([rect.width_px]), sample_code(mask, object_zone(mask, margin_px=1), clean.depth),
        clean.depth, params=JudgementParams.from_config(DetectorConfig(), depth_threshold_m=th))
    assert VERDICTS[judgement.verdict[0]] == "valid"


@pytest.mark.parametrize("seed", NOISE_SEEDS)
@pytest.mark.parametrize("name", sorted(SCENES))
def test_skeleton_grasps_every_isolated_object(name, seed):
    scene = scene_for(name, seed)
    detection = detect(scene)
    assert detection.grasp is not None, detection.reason
    assert label_at(scene, detection.grasp) == 1
    assert_physically_valid(scene, detection.grasp, 1)
    # The pose's z is the object's top surface under the centre, within the noise.
    assert abs(detection.grasp.pose.position_m[2] - scene.top_depth(1)) < 0.03


@pytest.mark.parametrize("seed", NOISE_SEEDS)
def test_box_is_grasped_across_its_short_side_near_its_centre(seed):
    scene = scene_for("box", seed)
    grasp = detect(scene).grasp
    box = scene.objects[0]
    assert abs(fold_angle(grasp.rect.angle_rad - box.short_axis_rad)) < math.radians(10)
    cx, cy = scene.centre_px(1)
    assert math.hypot(grasp.rect.center_px[0] - cx, grasp.rect.center_px[1] - cy) < 12
    assert 0.05 < grasp.pose.object_width_m < 0.08  # the box is 6 cm across


@pytest.mark.parametrize("seed", NOISE_SEEDS)
@pytest.mark.parametrize("name", ["ball", "cylinder"])
def test_round_objects_are_grasped_at_their_centre(name, seed):
    scene = scene_for(name, seed)
    grasp = detect(scene).grasp
    cx, cy = scene.centre_px(1)
    assert math.hypot(grasp.rect.center_px[0] - cx, grasp.rect.center_px[1] - cy) < 8


@pytest.mark.parametrize("seed", NOISE_SEEDS)
@pytest.mark.parametrize("name", ["l_shape", "ring"])
def test_centroid_fails_where_the_centroid_is_off_the_object(name, seed):
    scene = scene_for(name, seed)
    assert detect(scene, "centroid").grasp is None
    skeleton = detect(scene, "skeleton").grasp
    assert skeleton is not None and label_at(scene, skeleton) == 1


@pytest.mark.parametrize("strategy", ["centroid", "major_axis"])
def test_baselines_grasp_a_simple_box(strategy):
    scene = scene_for("box", 1)
    grasp = detect(scene, strategy).grasp
    assert grasp is not None and label_at(scene, grasp) == 1
    assert_physically_valid(scene, grasp, 1)


@pytest.mark.parametrize("seed", [None, 1, 2])
@pytest.mark.parametrize("pile", [0, 1, 2, 3])
def test_clutter_grasp_is_on_an_object_and_clear_of_its_neighbours(pile, seed):
    scene = clutter_scene(pile)
    if seed is not None:
        scene = add_noise(scene, seed)
    detection = detect(scene)
    assert detection.grasp is not None, detection.reason
    label = label_at(scene, detection.grasp)
    assert label > 0
    assert_physically_valid(scene, detection.grasp, label)


def test_jaws_centred_beside_the_object_are_off_it():
    # A box half under a tall ball: every grasp near its middle meets the ball, and one
    # rectangle left runs along the box's edge. Fitted, its jaws would squeeze a sliver of
    # the box and their centre lies beside it (ground truth: the table), so it is not valid.
    scene = add_noise(clutter_scene(11), 3)
    detection = detect(scene)
    assert detection.grasp is not None, detection.reason
    label = label_at(scene, detection.grasp)
    assert label > 0
    assert_physically_valid(scene, detection.grasp, label)


def test_next_object_when_the_highest_has_no_valid_grasp():
    # The highest object, a 16 cm drum, is too wide for the 10 cm opening; the box is not.
    scene = render([Cylinder(x=-0.09, y=0.0, radius=0.08, h=0.12),
                    Box(x=0.12, y=0.02, yaw=0.3, lx=0.12, ly=0.05, h=0.06)])
    detection = detect(scene)
    assert detection.grasp is not None
    assert len(detection.objects) >= 2
    assert detection.objects[0].best is None
    assert detection.grasp.object_index == len(detection.objects) - 1
    assert label_at(scene, detection.grasp) == 2
    only_one = detect(scene, max_objects=1)
    assert only_one.grasp is None
    # The reason counts the objects and names what failed on each (the cylinder: too wide
    # for the gripper, wherever a rectangle goes).
    assert only_one.reason == "no valid grasp on 1 object(s): object_too_wide on 1"


def test_the_search_stops_once_it_has_judged_max_judged_rectangles():
    # The drum is too wide wherever a rectangle goes: all its tries are judged (the
    # skeleton's core, then turned, then its branches) before the box is tried.
    scene = render([Cylinder(x=-0.09, y=0.0, radius=0.08, h=0.12),
                    Box(x=0.12, y=0.02, yaw=0.3, lx=0.12, ly=0.05, h=0.06)])
    free = detect(scene, max_judged=0)
    assert label_at(scene, free.grasp) == 2
    drum = len(free.objects[0].candidates)
    first_try = len(detect(scene, max_judged=1).candidates)
    assert 0 < first_try < drum
    # Spent by the drum's last try, exactly: no try on the box begins, nor a shadow pass.
    stopped = detect(scene, max_judged=drum)
    assert stopped.grasp is None
    assert len(stopped.objects) == 1 and len(stopped.candidates) == drum
    assert stopped.reason == ("no valid grasp on 1 object(s): object_too_wide on 1; the "
                              f"search stopped after {drum} rectangles (max_judged)")
    # One rectangle more: the box is tried, and its grasp is the unbounded search's.
    more = detect(scene, max_judged=drum + 1)
    assert more.reason == "grasp found"
    assert more.grasp.rect == free.grasp.rect
    assert len(more.candidates) == len(free.candidates)


def test_empty_table_is_a_normal_result():
    scene = render([])
    detection = detect(scene)
    assert detection.grasp is None
    assert detection.reason in ("no boundary points", "no closed contour",
                                "nothing in the workspace")
    assert detection.timings_ms["total"] > 0


def test_same_frame_same_grasp_bit_for_bit():
    scene = scene_for("l_shape", 2)
    first = detect(scene)
    second = GraspDetector(scene.intrinsics).detect(scene.depth.copy())
    assert first.grasp == second.grasp
    assert first.candidates == second.candidates
    assert np.array_equal(first.objects[0].mask, second.objects[0].mask)


def test_grid_and_kdtree_search_give_the_same_grasp():
    scene = scene_for("ring", 1)
    assert detect(scene).grasp == detect(scene, neighbour_search="kdtree").grasp


def test_options_fixed_rectangle_and_polygon_fill():
    scene = scene_for("l_shape", 1)
    # In the view the paper's pixels are the view's (the jaws then pre-shape within them);
    # the camera view keeps them in the image.
    fixed = detect(scene, rect_size="fixed").grasp
    assert fixed.view_rect.width_px == 20.0
    assert fixed.view_rect.length_px * 0.0015 == pytest.approx(fixed.pose.opening_m, rel=1e-3)
    fixed = detect(scene, rect_size="fixed", view="camera").grasp
    assert (fixed.rect.length_px, fixed.rect.width_px) == (80.0, 20.0)
    polygon = detect(scene, fill="polygon").grasp
    assert polygon is not None and label_at(scene, polygon) == 1


def test_pose_frame():
    grasp = detect(scene_for("box", None)).grasp
    rotation = grasp.pose.rotation
    # Gripper z is the optical axis; gripper x, the closing axis, lies in the image plane
    # along the rectangle's angle.
    assert np.allclose(rotation[:, 2], [0, 0, 1])
    a = grasp.rect.angle_rad
    assert np.allclose(rotation[:, 0], [math.cos(a), math.sin(a), 0])
    assert grasp.pose.orientation_xyzw[3] > 0
    # Pre-shaped: the object's width plus 3 cm a side, within the stroke.
    assert grasp.pose.opening_m == pytest.approx(min(0.1, grasp.pose.object_width_m + 0.06))


@pytest.mark.parametrize("depth, message", [
    (np.zeros((480, 640, 3)), "2-D"),
    (np.full((240, 320), 0.8), "intrinsics are 640 x 480"),
    (np.full((480, 640), 800.0), "millimetres"),
    (np.zeros((480, 640)), "no valid depth"),
    (np.full((480, 640), np.nan), "no valid depth"),
])
def test_unusable_depth_is_a_clear_error(depth, message):
    detector = GraspDetector(box_scene().intrinsics)
    with pytest.raises(InputError, match=message):
        detector.detect(depth)


def test_no_intrinsics_and_bad_rgb():
    with pytest.raises(InputError, match="no intrinsics"):
        GraspDetector(None)
    scene = box_scene()
    with pytest.raises(InputError, match="rgb"):
        GraspDetector(scene.intrinsics).detect(scene.depth, np.zeros((10, 10, 3), np.uint8))


def test_candidates_read_as_the_records_they_hold():
    region = detect(scene_for("l_shape", 1)).objects[0]
    candidates, records = region.candidates, list(region.candidates)
    assert len(candidates) == len(records) > 3
    assert candidates[0] == records[0] and candidates[-1] == records[-1]
    assert candidates[1:3] == tuple(records[1:3])
    with pytest.raises(IndexError):
        candidates[len(records)]
    assert candidates == tuple(records) and candidates != tuple(records[:-1])
    assert candidates.valid_count == sum(c.valid for c in records) > 0
    # The valid ones rank first; the chosen one is the first of them.
    assert all(c.valid for c in records[:candidates.valid_count])
    assert not any(c.valid for c in records[candidates.valid_count:])
    assert region.best == 0


def test_an_object_touching_found_ones_is_tried_too():
    # data/sim/bin-touching: the balls' regions cover most of the part of object cells that
    # the cube touches; the rest of that part, the cube, is an object of its own.
    folder = Path(__file__).parent / "data" / "sim" / "bin-touching"
    frame = read_frame(folder)
    cube = cv2.imread(str(folder / "cube.png"), cv2.IMREAD_UNCHANGED) > 0
    detection = GraspDetector(frame.intrinsics).detect(frame.depth_m)
    assert detection.grasp is not None, detection.reason
    x, y = (int(round(v)) for v in detection.grasp.rect.center_px)
    assert cube[y, x]


def test_jaws_open_less_where_neighbours_leave_less_room():
    # A box 4 cm wide between two as tall, 2.5 cm away on each side (a full bin): opened
    # 3 cm a side, the pads would land on the neighbours; opened less, they fit between.
    box = Box(x=0.0, y=0.0, lx=0.04, ly=0.14, h=0.06)
    neighbours = [Box(x=s * 0.065, y=0.0, lx=0.04, ly=0.14, h=0.06) for s in (-1, 1)]
    scene = render([box, *neighbours])
    detection = detect(scene, top_k=3)
    assert detection.grasps, detection.reason
    for grasp in detection.grasps:
        assert label_at(scene, grasp) in (1, 2, 3)
        # Across the box's 4 cm, the pads inside the 2.5 cm gaps.
        assert abs(fold_angle(grasp.rect.angle_rad)) < math.radians(10)
        assert grasp.pose.opening_m < 0.04 + 2 * 0.025
