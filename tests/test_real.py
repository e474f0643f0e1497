"""Real sensor frames that other labs recorded: a grasp on an object resting in the
workspace wherever there is one, none in an empty tote (ground truth: hand-labelled boxes
around every object, ``tests/data/real/objects.json``)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from skelgrasp import GraspDetector
from skelgrasp.io import Frame, read_frame_files

DATA = Path(__file__).parent / "data" / "real"
OBJECTS = {k: v for k, v in json.loads((DATA / "objects.json").read_text()).items()
           if not k.startswith("_")}


def read(name: str) -> Frame:
    """A test frame by its key in objects.json (a PCD, or a depth PNG and its intrinsics)."""
    folder, stem = name.split("/")
    if (DATA / folder / f"{stem}.pcd").exists():
        pytest.importorskip("pypcd4")
        from skelgrasp.io import frame_from_cloud

        return frame_from_cloud(DATA / folder / f"{stem}.pcd")
    if folder == "arc-bin":
        camera = stem.rsplit("-", 1)[1]
        return read_frame_files(DATA / folder / f"{stem}.depth.png",
                                DATA / folder / f"camera-{camera}.intrinsics.txt",
                                depth_scale=10000)
    return read_frame_files(DATA / folder / f"{stem}.depth.png",
                            DATA / folder / f"{stem}.intrinsics.json")


def detect(frame: Frame):
    return GraspDetector(frame.intrinsics).detect(frame.depth_m)


@pytest.mark.parametrize("name", sorted(OBJECTS))
def test_grasp_lands_on_an_object_or_none_in_an_empty_tote(name):
    detection = detect(read(name))
    boxes = OBJECTS[name]
    if not boxes:
        assert detection.grasp is None, detection.grasp
        return
    assert detection.grasp is not None, detection.reason
    x, y = detection.grasp.rect.center_px
    assert any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in boxes), (x, y)
    # Approach along the support's normal, into it; above the support, not under it.
    normal = np.asarray(detection.view.support.normal)
    assert np.allclose(detection.grasp.pose.rotation[:, 2], -normal, atol=1e-6)
    height = detection.view.support.height_m(np.asarray(detection.grasp.pose.position_m))
    assert 0.005 < height < 0.4


def on_an_object(name: str, detection) -> bool:
    x, y = detection.grasp.rect.center_px
    return any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in OBJECTS[name])


def test_an_arm_reaching_over_the_tote_from_the_image_border_is_not_grasped():
    # A plate facing the camera, 35 cm nearer than most of the frame, from the top border
    # over the tall box: the box's samples just past its end fall under it in the view,
    # in the same cells as the plate's own. Those cells are the plate's, not the box's.
    name = "arc-bin/input-0"
    frame = read(name)
    depth = frame.depth_m.copy()
    depth[:160, 300:340] = np.median(depth[depth > 0]) - 0.35
    detection = GraspDetector(frame.intrinsics).detect(depth)
    x, y = detection.grasp.rect.center_px
    assert not (300 <= x < 340 and y < 160), (x, y)
    assert on_an_object(name, detection), (x, y)


def test_scattered_dropouts_do_not_join_an_object_to_the_view_edge():
    # 8 % of the pixels lost at random: a chain of them links the small box's shadow to
    # the band the sensor loses along the image's right border. Through such a chain the
    # box, beside its shadow, would be taken for something entering the view.
    name = "pcl/floor_frame_20121214T142256.332395"
    frame = read(name)
    depth = frame.depth_m.copy()
    depth[np.random.default_rng(2).random(depth.shape) < 0.08] = 0.0
    detection = GraspDetector(frame.intrinsics).detect(depth)
    assert detection.grasp is not None, detection.reason
    assert on_an_object(name, detection)


def support(name: str):
    return detect(read(name)).view.support


@pytest.mark.parametrize("camera", ["0", "1"])
def test_support_is_the_tote_floor_with_or_without_objects(camera):
    # The empty tote has nothing to grasp, so its view is never built: fit the plane of a
    # frame with objects and check the empty frame against it.
    from skelgrasp.view.support import fit_support

    frame = read(f"arc-bin/background-{camera}")
    ok = frame.depth_m > 0
    v, u = np.nonzero(ok)
    z = frame.depth_m[ok].astype(float)
    c = frame.intrinsics
    points = np.stack([(u - c.cx) * z / c.fx, (v - c.cy) * z / c.fy, z], axis=1)
    empty, _ = fit_support(points[::20], tolerance_m=0.01, iterations=200, behind_m=0.35)
    full = support(f"arc-bin/input-{camera}")
    assert np.degrees(np.arccos(np.clip(np.dot(empty.normal, full.normal), -1, 1))) < 1.5
    assert abs(empty.offset_m - full.offset_m) < 0.005


def test_support_normal_agrees_with_the_recorded_camera_pose():
    # The recorded camera-to-world pose gives "up" (world +z) in the camera frame. (Camera
    # 0's recorded pose is 30.5 degrees off vertical where its tote floor is 34.5: the
    # tote's floor need not be level in that world frame, so only camera 1 is compared.)
    pose = np.loadtxt(DATA / "arc-bin" / "camera-1.pose.txt")
    up = pose[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    normal = np.asarray(support("arc-bin/input-1").normal)
    assert math.degrees(math.acos(float(np.clip(up @ normal, -1, 1)))) < 2.0


def test_real_frame_same_grasp_bit_for_bit():
    frame = read("arc-bin/input-1")
    first, second = detect(frame), detect(read("arc-bin/input-1"))
    assert first.grasp == second.grasp
    # (As text: a float's repr is exact, and NaN, a candidate off the object's depth, is
    # equal to itself there.)
    assert repr(first.candidates) == repr(second.candidates)
