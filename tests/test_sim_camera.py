"""The view camera: depth agrees with the scene's geometry, segmentation with the bodies."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

# The simulator is the sim extra: a core install skips these tests.
pytest.importorskip("mujoco")
pytest.importorskip("trimesh")

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from skelgrasp.sim.camera import Camera  # noqa: E402
from skelgrasp.sim.episode import project_px  # noqa: E402
from skelgrasp.sim.objects import MeshPart, make_object  # noqa: E402
from skelgrasp.sim.world import build_world  # noqa: E402
from skelgrasp.transforms import yaw_quaternion  # noqa: E402
from skelgrasp.types import KINECT_V1, CameraIntrinsics  # noqa: E402


def _scene(camera: CameraIntrinsics = KINECT_V1):
    box = trimesh.creation.box((0.06, 0.10, 0.05))
    ball = trimesh.creation.icosphere(subdivisions=4, radius=0.035)
    objects = [make_object(name, [MeshPart(np.asarray(m.vertices), np.asarray(m.faces))], 0.1, k)
               for k, (name, m) in enumerate((("box", box), ("ball", ball)))]
    world = build_world(objects, camera=camera)
    world.set_object_pose(0, np.array([0.10, 0.05, 0.025]), yaw_quaternion(0.3))
    world.set_object_pose(1, np.array([-0.15, -0.10, 0.035]), yaw_quaternion(0.0))
    import mujoco

    mujoco.mj_forward(world.model, world.data)
    return world


def _backproject(depth, camera, layout):
    """World points of every pixel of a depth image (metres)."""
    ys, xs = np.indices(depth.shape)
    cam = np.stack([(xs - camera.cx) * depth / camera.fx, (ys - camera.cy) * depth / camera.fy,
                    depth, np.ones_like(depth)], axis=-1)
    return cam @ layout.T_world_camera.T


def test_depth_matches_geometry_to_a_millimetre_without_noise():
    for camera in (KINECT_V1, CameraIntrinsics(320, 240, 300.0, 280.0, 150.0, 130.0)):
        world = _scene(camera)
        frame = Camera(world, noise=False).capture()
        assert frame.depth_m.shape == camera.shape
        points = _backproject(frame.depth_m.astype(float), camera, world.layout)
        table = frame.segmentation == -1
        # The table top is the plane z = 0 (table pixels only, away from the objects' sides).
        assert np.abs(points[table][:, 2]).max() < 1e-3
        # The box top is the plane z = 0.05: its pixels' depth is 0.75 m.
        x, y = np.round(project_px(np.array([0.10, 0.05, 0.05]), world.layout.T_world_camera,
                                   camera)).astype(int)
        assert abs(frame.depth_m[y, x] - 0.75) < 1e-3
        # Every ball pixel lies on the sphere's surface.
        ball = points[frame.segmentation == 1][:, :3]
        radius = np.linalg.norm(ball - np.array([-0.15, -0.10, 0.035]), axis=1)
        assert np.abs(radius - 0.035).max() < 1.5e-3  # icosphere facets: 0.4 mm off the sphere


def test_segmentation_ids_match_bodies():
    world = _scene()
    frame = Camera(world, noise=False).capture()
    assert set(np.unique(frame.segmentation)) == {-1, 0, 1}
    for index in (0, 1):
        pos, _ = world.object_pose(index)
        x, y = np.round(project_px(pos + [0, 0, 0.03], world.layout.T_world_camera,
                                   KINECT_V1)).astype(int)
        assert frame.segmentation[y, x] == index
        assert world.object_bodies[index] == world.model.body(f"obj{index}").id
    # Object pixels are exactly the pixels nearer than the table.
    assert ((frame.clean_depth_m < 0.799) == (frame.segmentation >= 0)).mean() > 0.999


def test_noise_is_seedable_and_close_to_the_truth():
    world = _scene()
    camera = Camera(world, noise=True)
    a = camera.capture(np.random.default_rng(3))
    b = camera.capture(np.random.default_rng(3))
    np.testing.assert_array_equal(a.depth_m, b.depth_m)
    valid = a.depth_m > 0
    assert valid.mean() > 0.95
    error = np.abs(a.depth_m[valid] - a.clean_depth_m[valid])
    assert 0 < np.median(error) < 0.005
