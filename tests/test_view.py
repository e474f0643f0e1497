"""The virtual top-down view: any camera pose, a workspace, sensor artefacts.

Ground truth comes from the exact renderer: the label under the grasp in the camera that took
the frame, and step 4 judged again on the noise-free top-down render with the true mask.
"""

import json
import math

import cv2
import numpy as np
import pytest

from skelgrasp import DetectorConfig, GraspDetector
from skelgrasp.cli import main
from skelgrasp.errors import InputError
from skelgrasp.io import write_frame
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
    Ring,
    add_noise,
    box_scene,
    cylinder_scene,
    l_shape_scene,
    render,
    render_posed,
    seen_from_above,
    tilted_camera,
    tote,
)
from skelgrasp.types import CameraIntrinsics, SupportPlane
from skelgrasp.view.intruders import _outside, intruders, view_edge
from skelgrasp.view.render import closed
from skelgrasp.view.ring import container_inside
from skelgrasp.view.sampling import sampling
from skelgrasp.view.support import fit_support
from skelgrasp.view.support_frame import object_height
from skelgrasp.view.workspace import Workspace, parse_workspace

SCENES = {"box": box_scene, "cylinder": cylinder_scene, "l_shape": l_shape_scene}


def label_at(labels, rect):
    x, y = rect.center_px
    return int(labels[int(round(y)), int(round(x))])


def assert_valid_on_truth(scene, rect, label, th=0.02):
    """Step 4 on the noise-free top-down render with the object's true mask."""
    mask = scene.labels == label
    judgement = judge_rectangles(
        np.array([rect.center_px]), np.array([rect.angle_rad]), np.array([rect.length_px]),
        np.array([rect.width_px]), sample_code(mask, object_zone(mask, margin_px=1), scene.depth),
        scene.depth, params=JudgementParams.from_config(DetectorConfig(), depth_threshold_m=th))
    assert VERDICTS[judgement.verdict[0]] == "valid"


def detect(scene, **config):
    return GraspDetector(scene.intrinsics, config=DetectorConfig(**config)).detect(scene.depth)


# --------------------------------------------------------------------------- camera pose


@pytest.mark.parametrize("tilt_deg", [15, 30, 45])
@pytest.mark.parametrize("name", sorted(SCENES))
def test_tilted_camera_grasps_as_from_above(name, tilt_deg):
    scene = SCENES[name]()
    rotation, centre = tilted_camera(math.radians(tilt_deg))
    tilted = render_posed(scene.objects, rotation, centre)
    detection = GraspDetector(tilted.intrinsics).detect(tilted.depth)
    assert detection.grasp is not None, detection.reason
    assert label_at(tilted.labels, detection.grasp.rect) == 1
    # The support's normal, the table's up, within a fraction of a degree of the truth.
    assert math.degrees(detection.view.support.tilt_rad) == pytest.approx(tilt_deg, abs=0.2)
    # The approach is straight down onto the table (scene +z), whatever the camera's tilt.
    approach = rotation @ detection.grasp.pose.rotation[:, 2]
    assert np.allclose(approach, [0, 0, 1], atol=0.005)
    assert_valid_on_truth(scene, seen_from_above(detection.grasp, rotation, centre, scene), 1)


@pytest.mark.parametrize("seed", [1, 2])
def test_tilted_noisy_box_grasp_holds_as_from_above(seed):
    # With noise, from 30 degrees. The box's shadow is no place for a finger (something
    # could hide in it), so the grasp may move along the box from where the camera straight
    # above puts it; both must hold on the truth, on the box.
    scene = box_scene()
    above = GraspDetector(scene.intrinsics).detect(add_noise(scene, seed).depth).grasp
    rotation, centre = tilted_camera(math.radians(30))
    tilted = add_noise(render_posed(scene.objects, rotation, centre), seed)
    grasp = GraspDetector(tilted.intrinsics).detect(tilted.depth).grasp
    assert label_at(tilted.labels, grasp.rect) == 1
    assert_valid_on_truth(scene, above.rect, 1)
    assert_valid_on_truth(scene, seen_from_above(grasp, rotation, centre, scene), 1)


def test_shadow_is_filled_with_what_could_hide_in_it():
    # Seen from 45 degrees (the camera on the +y side), a 10 cm box casts its shadow toward
    # -y: it may hide anything up to the line of sight, a ramp from the box's top down.
    rotation, centre = tilted_camera(math.radians(45))
    tall = Box(x=0.0, y=0.02, lx=0.06, ly=0.05, h=0.10)
    for objects in ([tall], [tall, Box(x=0.0, y=-0.10, lx=0.06, ly=0.05, h=0.04)]):
        scene = render_posed(objects, rotation, centre)
        view = GraspDetector(scene.intrinsics).detect(scene.depth).view
        ramp = view.filled & (view.height_m > 0.02) & (view.height_m < 0.09)
        assert ramp.sum() * view.resolution_m ** 2 > 0.001
        assert float(view.height_m[view.filled].max()) <= 0.10 + 0.011
        assert not (view.objects & ramp & ~_near(view.objects & ~view.filled)).any()


def _near(mask, cells=3):
    return cv2.dilate(mask.view(np.uint8), np.ones((2 * cells + 1,) * 2, np.uint8)).astype(bool)


@pytest.mark.parametrize("name", sorted(SCENES))
def test_straight_down_the_view_gives_the_camera_images_grasp(name):
    scene = add_noise(SCENES[name](), 1)
    view = detect(scene).grasp
    camera = detect(scene, view="camera").grasp
    clean = SCENES[name]()
    for grasp in (view, camera):
        assert_valid_on_truth(clean, grasp.rect, 1)
    if name == "l_shape":
        return  # two arms, two equally good grasps: each side may take either
    assert math.dist(view.rect.center_px, camera.rect.center_px) < 12
    if name == "box":
        assert abs(math.degrees(float(fold_angle(view.rect.angle_rad
                                                 - camera.rect.angle_rad)))) < 10


def test_calibrated_support_is_used_as_given():
    scene = box_scene()
    table = SupportPlane.from_coefficients(0.0, 0.0, -1.0, 0.8)
    detection = GraspDetector(scene.intrinsics, support=table).detect(scene.depth)
    assert detection.view.support == table and not detection.view.support_estimated
    assert label_at(scene.labels, detection.grasp.rect) == 1
    assert detect(scene).view.support_estimated


# --------------------------------------------------------------------------- the support


def test_plane_fit_is_robust_and_deterministic():
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.4, 0.4, size=(4000, 2))
    normal = np.array([0.0, -math.sin(0.5), -math.cos(0.5)])
    # Points of the plane n . p + 0.7 = 0 with 3 mm noise, and 40 % of clutter above it.
    base = np.stack([xy[:, 0], xy[:, 1], np.zeros(len(xy))], axis=1)
    u = np.array([1.0, 0.0, 0.0])
    v = np.cross(normal, u)
    points = (-0.7 * normal + base[:, :1] * u + base[:, 1:2] * v
              + rng.normal(0, 0.003, (len(xy), 1)) * normal)
    clutter = rng.random(len(points)) < 0.4
    points[clutter] += rng.uniform(0.02, 0.2, (clutter.sum(), 1)) * normal
    plane, inliers = fit_support(points, tolerance_m=0.01, iterations=200, behind_m=0.35)
    assert math.degrees(math.acos(float(np.dot(plane.normal, normal)))) < 0.3
    assert plane.offset_m == pytest.approx(0.7, abs=0.002)
    assert inliers[~clutter].mean() > 0.99 and inliers[clutter].mean() < 0.05
    again, _ = fit_support(points.copy(), tolerance_m=0.01, iterations=200, behind_m=0.35)
    assert again == plane
    assert fit_support(points[:2], tolerance_m=0.01, iterations=200, behind_m=0.35) is None


def test_support_plane_orientation_frame_and_errors():
    plane = SupportPlane.from_coefficients(0.0, 0.0, 2.0, -1.6)  # z = 0.8, flipped
    assert plane.normal == (0.0, 0.0, -1.0) and plane.offset_m == pytest.approx(0.8)
    pose = plane.frame()
    assert np.allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3))
    assert np.allclose(pose[:3, 2], plane.normal) and np.allclose(pose[:3, 3], [0, 0, 0.8])
    assert np.allclose(pose[:3, 0], [1, 0, 0]) and np.allclose(pose[:3, 1], [0, -1, 0])
    with pytest.raises(ValueError, match="unit length"):
        SupportPlane(normal=(0.0, 0.0, -2.0), offset_m=0.8)
    with pytest.raises(ValueError, match="no normal"):
        SupportPlane.from_coefficients(0, 0, 0, 1)


# --------------------------------------------------------------------------- workspace

TWO_BOXES = [Box(x=-0.12, y=0.0, yaw=0.2, lx=0.10, ly=0.05, h=0.06),
             Box(x=0.12, y=0.02, yaw=-0.4, lx=0.09, ly=0.045, h=0.05)]


def test_workspace_polygon_mask_and_box_choose_the_object():
    scene = render(TWO_BOXES)
    right = Workspace(polygon_px=np.array([[330, 0], [639, 0], [639, 479], [330, 479]]))
    mask = np.zeros(scene.intrinsics.shape, dtype=bool)
    mask[:, :310] = True
    # The support frame of a camera looking straight down: x along the camera's x, y
    # along its -y, origin on the optical axis.
    box = Workspace(box_m=(0.04, -0.2, 0.0, 0.3, 0.2, 0.3))
    for workspace, label in ((right, 2), (Workspace(mask=mask), 1), (box, 2)):
        grasp = GraspDetector(scene.intrinsics, workspace=workspace).detect(scene.depth).grasp
        assert label_at(scene.labels, grasp.rect) == label


def test_empty_workspace_is_a_null_grasp_with_a_reason():
    scene = render(TWO_BOXES)
    corner = Workspace(polygon_px=np.array([[0, 0], [120, 0], [120, 90], [0, 90]]))
    detection = GraspDetector(scene.intrinsics, workspace=corner).detect(scene.depth)
    assert detection.grasp is None and detection.reason == "nothing in the workspace"


def test_workspace_errors_name_the_problem():
    with pytest.raises(InputError, match="3 or more"):
        Workspace(polygon_px=np.array([[0, 0], [1, 1]]))
    with pytest.raises(InputError, match="is empty"):
        Workspace(box_m=(0, 0, 0, -1, 1, 1))
    with pytest.raises(InputError, match="even count"):
        parse_workspace("1,2,3,4,5")
    with pytest.raises(InputError, match="workspace mask not found"):
        parse_workspace("nowhere.png")
    scene = box_scene()
    small = Workspace(mask=np.ones((10, 10), dtype=bool))
    with pytest.raises(InputError, match="the mask is 10 x 10"):
        GraspDetector(scene.intrinsics, workspace=small).detect(scene.depth)


def test_an_arm_from_the_image_border_is_not_an_object():
    # A bar 25 cm above the table, entering from the right border (a robot's arm).
    arm = Box(x=0.40, y=0.05, lx=0.40, ly=0.07, h=0.06, base=0.25)
    target = Box(x=-0.10, y=0.0, yaw=0.3, lx=0.09, ly=0.05, h=0.05)
    scene = render([arm, target])
    assert label_at(scene.labels, detect(scene).grasp.rect) == 2
    alone = detect(render([arm]))
    assert alone.grasp is None


def test_the_view_edge_runs_through_the_border_band_and_solid_holes_only():
    missing = np.zeros((20, 30), dtype=bool)
    missing[:, 28:] = True  # the band a sensor loses along its right border, 2 samples
    missing[5:10, 10:15] = True  # an object's shadow
    missing[7, 15:28] = True  # a line of single dropouts from the shadow to the band
    edge = _outside(missing)
    assert edge[:, 28:].all() and edge[7, 27]
    assert not edge[5:10, 10:15].any() and not edge[7, 15:27].any()
    missing[5:10, 15:28] = True  # the shadow itself reaching the band
    assert _outside(missing)[5:10, 10:28].all()


@pytest.mark.parametrize("tilt_deg", [0, 35])
def test_tote_walls_are_not_objects(tilt_deg):
    rotation, centre = tilted_camera(math.radians(tilt_deg))
    inside = Cylinder(x=0.03, y=0.02, radius=0.025, h=0.05)
    full = render_posed(tote() + [inside], rotation, centre)
    detection = GraspDetector(full.intrinsics).detect(full.depth)
    assert label_at(full.labels, detection.grasp.rect) == 5
    empty = render_posed(tote(), rotation, centre)
    assert GraspDetector(empty.intrinsics).detect(empty.depth).grasp is None


# --------------------------------------------------------------------------- artefacts


def test_contour_closes_across_a_dropout_beside_the_object():
    scene = box_scene()
    depth = scene.depth.copy()
    # Structured-light sensors lose a band of depth beside a depth edge.
    ys, xs = np.nonzero(scene.labels == 1)
    depth[ys.min() - 2:ys.max() + 3, xs.max() + 1:xs.max() + 12] = 0.0
    detection = GraspDetector(scene.intrinsics).detect(depth)
    assert detection.view.filled.any()
    assert label_at(scene.labels, detection.grasp.rect) == 1
    assert_valid_on_truth(scene, detection.grasp.rect, 1)


def test_fragments_and_holes_are_not_objects():
    # A 1 cm die is smaller than anything the gripper can hold; a hole in the depth is not
    # an object either.
    scene = render([Box(x=0.0, y=0.0, lx=0.012, ly=0.012, h=0.02)])
    assert detect(scene).grasp is None
    holed = render([]).depth.copy()
    holed[200:240, 300:340] = np.nan
    detection = GraspDetector(render([]).intrinsics).detect(holed)
    assert detection.grasp is None and detection.reason == "nothing in the workspace"


def test_an_object_lower_than_th_is_graspable():
    # 2 cm high: the paper's 3 cm th fails it on its own table; the view knows its height.
    scene = render([Box(x=0.0, y=0.0, yaw=0.4, lx=0.10, ly=0.04, h=0.02)])
    assert detect(scene, view="camera").grasp is None
    grasp = detect(scene).grasp
    assert label_at(scene.labels, grasp.rect) == 1
    assert_valid_on_truth(scene, grasp.rect, 1, th=0.012)


@pytest.mark.parametrize("spread_m, least_height_m", [(0.0, 0.006), (0.0025, 0.01)])
def test_a_plate_8_mm_thin_is_an_object_only_where_the_sensor_is_quiet(spread_m,
                                                                         least_height_m):
    # 8 mm: above the 6 mm an object must rise on a clean sensor. Where the table's heights
    # spread 2.5 mm, an object must rise 4 spreads, 10 mm at most: the plate is support.
    scene = render([Box(x=0.0, y=0.0, yaw=0.4, lx=0.07, ly=0.05, h=0.008)])
    depth = scene.depth + np.random.default_rng(0).normal(0.0, spread_m, scene.depth.shape)
    detection = GraspDetector(scene.intrinsics).detect(depth)
    assert detection.view.object_height_m == pytest.approx(least_height_m)
    if spread_m:
        assert detection.grasp is None
    else:
        assert label_at(scene.labels, detection.grasp.rect) == 1
        # The fingers reach 3 mm below its top (5 mm above the table): free that deep.
        assert_valid_on_truth(scene, detection.grasp.rect, 1, th=0.003)


def test_the_object_height_follows_the_support_noise_within_its_bounds():
    on_support = np.ones((40, 40), dtype=bool)
    # Heights of +a and -a in alternate 4 x 4 squares: half of any evenly sampled grid is
    # each, so the median absolute deviation is a.
    signs = np.where((np.indices((40, 40)) // 4).sum(axis=0) % 2 == 0, 1.0, -1.0)

    def height(a):
        return object_height((a * signs).astype(np.float32), on_support, least_m=0.006,
                             sigmas=4.0, most_m=0.01)

    assert height(0.0) == 0.006
    assert height(0.008 / (4 * 1.4826)) == pytest.approx(0.008, rel=1e-6)
    assert height(0.004) == 0.01
    assert object_height(np.zeros((40, 40)), ~on_support, least_m=0.006, sigmas=4.0,
                         most_m=0.01) == 0.006


@pytest.mark.parametrize("depth_m, block", [(0.75, 1), (0.9, 2), (1.5, 2), (2.0, 3)])
def test_the_render_block_covers_the_samples_footprint(depth_m, block):
    # Every pixel a sample (10 000 of them); a pixel's footprint is depth / 500 on the
    # support: 1, 1.2, 2 and 2.67 view cells of 1.5 mm. Above one cell, block 1 would leave
    # cells between samples empty: 1.2 renders at 2, not at its rounding, 1.
    camera = CameraIntrinsics(width=100, height=100, fx=500.0, fy=500.0, cx=50.0, cy=50.0)
    assert sampling(np.full((100, 100), depth_m), camera, 0.0015) == (1, block)


def test_config_rejects_bad_view_settings():
    with pytest.raises(InputError, match="view must be"):
        DetectorConfig(view="side")
    with pytest.raises(InputError, match="view_max_size_m"):
        DetectorConfig(view_max_size_m=0.01)
    with pytest.raises(InputError, match="support_tolerance_m must be positive"):
        DetectorConfig(support_tolerance_m=0)
    with pytest.raises(InputError, match="noisy_object_height_m must be at least"):
        DetectorConfig(min_object_height_m=0.02)
    with pytest.raises(InputError, match="support_noise_sigmas must be >= 0"):
        DetectorConfig(support_noise_sigmas=-1)


# --------------------------------------------------------------------------- command line


def test_command_line_workspace_and_calibrated_support(tmp_path, capsys):
    scene = render(TWO_BOXES)
    frame = write_frame(tmp_path / "two", scene.depth, scene.intrinsics)
    cv2.imwrite(str(tmp_path / "left.png"), np.where(np.arange(640) < 310, 255, 0)
                .astype(np.uint8)[None].repeat(480, axis=0))
    config = tmp_path / "cell.toml"
    config.write_text('[workspace]\nmask = "left.png"\n[support]\nplane = [0, 0, -1, 0.8]\n')
    assert main(["detect", str(frame), "--config", str(config)]) == 0
    record = json.loads(capsys.readouterr().out)
    assert label_at(scene.labels, _rect(record)) == 1
    assert record["support"]["estimated"] is False
    assert record["support"]["tilt_deg"] == pytest.approx(0.0)
    # The flag wins over the file.
    assert main(["detect", str(frame), "--config", str(config), "--workspace",
                 "330,0,639,0,639,479,330,479"]) == 0
    assert label_at(scene.labels, _rect(json.loads(capsys.readouterr().out))) == 2


def _rect(record):
    from skelgrasp.types import GraspRect

    g = record["grasp"]
    return GraspRect(tuple(g["center_px"]), g["angle_rad"], g["length_px"], g["width_px"])


@pytest.mark.parametrize("argv, message", [
    (["--workspace", "1,2,3"], "even count"),
    (["--workspace", "box:1,2"], "box"),
    (["--support-plane", "1,2"], "4 numbers"),
    (["--support-plane", "0,0,0,1"], "no normal"),
])
def test_command_line_cell_errors_are_one_line(argv, message, tmp_path, capsys):
    scene = box_scene()
    frame = write_frame(tmp_path / "box", scene.depth, scene.intrinsics)
    assert main(["detect", str(frame), *argv]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and message in err


def test_cell_toml_errors(tmp_path, capsys):
    scene = box_scene()
    frame = write_frame(tmp_path / "box", scene.depth, scene.intrinsics)
    bad = tmp_path / "bad.toml"
    bad.write_text('[workspace]\nplygon_px = [[0, 0]]\n')
    assert main(["detect", str(frame), "--config", str(bad)]) == 2
    assert "unknown [workspace] key(s) plygon_px" in capsys.readouterr().err
    bad.write_text('[support]\nplane = [0, 0, 1]\n')
    assert main(["detect", str(frame), "--config", str(bad)]) == 2
    assert "4 numbers" in capsys.readouterr().err


def test_preset_paper_is_the_camera_image(tmp_path, capsys):
    scene = add_noise(box_scene(), 1)
    frame = write_frame(tmp_path / "box", scene.depth, scene.intrinsics)
    assert main(["detect", str(frame), "--preset", "paper"]) == 0
    paper = json.loads(capsys.readouterr().out)
    assert main(["detect", str(frame), "--set", "view=camera"]) == 0
    camera = json.loads(capsys.readouterr().out)
    assert paper["support"] is None and paper["grasp"] == camera["grasp"]
    assert main(["detect", str(frame)]) == 0
    assert json.loads(capsys.readouterr().out)["support"]["estimated"] is True


def test_a_handle_seen_at_a_tilt_is_grasped_in_its_middle_through_its_own_shadow():
    # A 24 cm handle, 3.4 cm thick, lying across the camera's tilt: the camera cannot see its
    # far flank, and beside it lies the handle's own shadow. The pad on that side sweeps in
    # through the shadow to the flank; only where it comes down must nothing hide. So the
    # grasp is near the middle (a quarter of a stroke), as from above, not at an end where
    # the shadow is short, and the jaws go as deep as from above. (From 45 degrees the
    # shadow reaches past where the pre-shaped pad comes down, and the grasp is at an end.)
    handle = Cylinder(x=0.0, y=0.0, yaw=0.0, radius=0.017, h=0.24, upright=False)
    above = render([handle])
    from_above = GraspDetector(above.intrinsics).detect(above.depth).grasp
    for tilt_deg in (20, 30):
        rotation, centre = tilted_camera(math.radians(tilt_deg))
        tilted = render_posed([handle], rotation, centre)
        detection = GraspDetector(tilted.intrinsics,
                                  config=DetectorConfig(shadows="hidden")).detect(tilted.depth)
        grasp = detection.grasp
        assert grasp is not None, detection.reason
        assert label_at(tilted.labels, grasp.rect) == 1
        x, y, _ = rotation @ np.asarray(grasp.pose.position_m) + centre
        assert abs(x) < 0.025 and abs(y) < 0.01
        assert grasp.pose.finger_depth_m == pytest.approx(from_above.pose.finger_depth_m,
                                                          abs=0.003)
        assert_valid_on_truth(above, seen_from_above(grasp, rotation, centre, above), 1)


@pytest.mark.parametrize("y", [-0.15, -0.10])
def test_a_handle_far_from_a_steep_camera_is_one_object_grasped_in_its_middle(y):
    # From 45 degrees, a 24 cm handle lying along the tilt on the far side of the table: the
    # camera sees the table there at a slant, so its samples lie farther apart than at the
    # median depth. Closed over the median's spacing, the handle's cells fell apart, its
    # region stopped halfway (half its footprint) and the grasp was 4 cm off its middle.
    handle = Cylinder(x=0.0, y=y, yaw=math.pi / 2, radius=0.015, h=0.24, upright=False)
    rotation, centre = tilted_camera(math.radians(45))
    scene = render_posed([handle], rotation, centre)
    detection = GraspDetector(scene.intrinsics).detect(scene.depth)
    assert detection.grasp is not None, detection.reason
    region = detection.objects[detection.grasp.object_index]
    assert region.mask.sum() * detection.view.resolution_m ** 2 > 0.8 * 0.03 * 0.24
    x, along, _ = rotation @ np.asarray(detection.grasp.pose.position_m) + centre
    assert abs(x) < 0.01 and abs(along - y) < 0.015


def test_shadow_settings_hidden_support_and_auto():
    # From 45 degrees a 10 cm box's shadow: a ramp where something could hide ("hidden"),
    # table ("support"); "auto" is "hidden" wherever that leaves a grasp.
    rotation, centre = tilted_camera(math.radians(45))
    scene = render_posed([Box(x=0.0, y=0.02, lx=0.06, ly=0.05, h=0.10)], rotation, centre)

    def run(mode):
        config = DetectorConfig(shadows=mode)
        return GraspDetector(scene.intrinsics, config=config).detect(scene.depth)

    hidden, support, auto = run("hidden"), run("support"), run("auto")
    shadow = hidden.view.filled & (hidden.view.height_m > 0.02) & ~_near(hidden.view.objects)
    assert shadow.sum() * hidden.view.resolution_m ** 2 > 0.001
    assert float(support.view.height_m[shadow].max()) < 0.01
    assert auto.grasp == hidden.grasp and auto.reason == "grasp found"
    with pytest.raises(InputError, match="shadows must be"):
        DetectorConfig(shadows="maybe")


@pytest.mark.parametrize("seed", [0, 1])
def test_a_thin_walled_tube_is_grasped_by_its_wall(seed):
    # A 5 mm wall is under three samples and under the smoothing disc: neither the speck
    # filter nor the region's smoothing may erase it. The grasp clamps the wall, one finger
    # in the tube's hollow.
    tube = Ring(x=0.01, y=-0.02, outer=0.035, inner=0.030, h=0.07)
    scene = add_noise(render([tube]), seed=seed)
    grasp = detect(scene).grasp
    assert grasp is not None
    centre = np.asarray(grasp.pose.position_m)
    axis = np.array([tube.x, tube.y])
    # The camera looks straight down from the origin: its x and y are the table's.
    radius = float(np.hypot(*(centre[:2] - axis)))
    assert 0.026 <= radius <= 0.039
    closing = grasp.pose.rotation[:2, 0]
    radial = (centre[:2] - axis) / radius
    assert abs(float(closing @ radial)) / float(np.linalg.norm(closing)) > math.cos(
        math.radians(25))


@pytest.mark.parametrize("noise_seed", [None, 0])
def test_a_thin_upright_plate_is_an_object_though_small_in_area(noise_seed):
    # 4.5 cm x 5 mm seen from above: 2.3 cm^2, under min_object_area_m2, but long; the
    # grasp clamps it across its thickness.
    plate = Box(x=0.02, y=0.01, yaw=0.5, lx=0.045, ly=0.005, h=0.035)
    scene = render([plate])
    if noise_seed is not None:
        scene = add_noise(scene, seed=noise_seed)
    assert DetectorConfig().min_object_area_m2 > plate.lx * plate.ly
    grasp = detect(scene).grasp
    assert grasp is not None
    position = np.asarray(grasp.pose.position_m)
    assert np.hypot(position[0] - plate.x, position[1] - plate.y) < 0.5 * plate.lx
    closing = grasp.pose.rotation[:2, 0] / np.linalg.norm(grasp.pose.rotation[:2, 0])
    across = np.array([-math.sin(plate.yaw), math.cos(plate.yaw)])
    assert abs(float(closing @ across)) > math.cos(math.radians(20))
    assert detect(scene, min_object_length_m=0.05).grasp is None


def ring_around_a_box(moat: int) -> np.ndarray:
    """A 100 x 100 ring of 4-cell walls on a 120 x 120 grid, and a box filling its inside but
    for a moat of ``moat`` cells."""
    cells = np.zeros((120, 120), dtype=bool)
    cells[10:110, 10:110] = True
    cells[14:106, 14:106] = False
    cells[14 + moat:106 - moat, 14 + moat:106 - moat] = True
    return cells


def test_a_ring_around_an_object_that_nearly_fills_it_is_a_container():
    # 92 x 92 cells inside the walls, of which the moat holds 2624: fewer than the 6400
    # asked for, but the ring encloses the box as well.
    inside = container_inside(ring_around_a_box(8), 6400)
    assert inside is not None
    assert inside[60, 60] and inside[12, 12] and not inside[5, 5]
    # Asked to enclose more than the 8464 cells inside the walls, it is none.
    assert container_inside(ring_around_a_box(8), 8465) is None
    # A moat the closing seals: no empty cell enclosed, no container.
    assert container_inside(ring_around_a_box(2), 6400) is None


def test_gaps_in_a_pile_make_no_container():
    # Boxes touching but for a 12 x 12 gap between them (its corners rounded off by the
    # closing that seals pinholes): the gap is enclosed, but holds fewer cells than asked for.
    cells = np.zeros((120, 120), dtype=bool)
    cells[10:110, 10:110] = True
    cells[54:66, 54:66] = False
    assert container_inside(cells, 145) is None
    assert container_inside(cells, 100) is not None


def test_only_what_reaches_the_view_edge_intrudes():
    z = np.full((40, 40), 1.0, dtype=np.float32)
    raised = np.zeros((40, 40), dtype=bool)
    raised[10:20, 10:20] = True  # an object inside the view
    assert not intruders(raised, z, view_edge(z)).any()
    raised[25:30, 0:15] = True  # an arm from the left border
    out = intruders(raised, z, view_edge(z))
    assert out[25:30, 0:15].all() and not out[10:20, 10:20].any()


@pytest.mark.parametrize("seed", range(8))
def test_the_closing_on_the_masks_box_is_the_closing_of_the_whole_view(seed):
    # Specks and a bar anywhere, at the view's edges too, and kernels wider than the gaps
    # between them: the closing computed on the grown box is the whole image's, cell for cell.
    rng = np.random.default_rng(seed)
    mask = np.zeros((60, 80), dtype=bool)
    rows, cols = rng.integers(0, 60, 12), rng.integers(0, 80, 12)
    if seed % 2:
        rows, cols = rows // 4 + 20, cols // 4 + 30  # a cluster away from the edges
    mask[rows, cols] = True
    # A bar: flat faces are where a box too tight would let the erosion keep cells.
    top, left = int(rng.integers(0, 50)), int(rng.integers(0, 60))
    mask[top:top + 3, left:left + 20] = True
    size = int(rng.choice([3, 5, 9, 15]))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    whole = cv2.morphologyEx(mask.view(np.uint8), cv2.MORPH_CLOSE, kernel).astype(bool)
    np.testing.assert_array_equal(closed(mask, size), whole)
    assert not closed(np.zeros((5, 5), dtype=bool), 3).any()
    # Within render cells of 2 and 3 view cells, the box's start and end on any cell.
    for block in (2, 3):
        shape = (-(-60 // block), -(-80 // block))
        cells = rng.random(shape) < 0.7
        big = np.zeros((shape[0] * block, shape[1] * block), dtype=bool)
        big[:60, :80] = mask
        grown = cv2.morphologyEx(big.view(np.uint8), cv2.MORPH_CLOSE, kernel).astype(bool)
        expected = grown & np.repeat(np.repeat(cells, block, axis=0), block, axis=1)
        np.testing.assert_array_equal(closed(big, size, within=cells, block=block), expected)
