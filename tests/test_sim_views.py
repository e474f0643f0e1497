"""A tilted view camera and the ``bin`` scenario: what the camera sees and what the arm does."""

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

# The simulator is the sim extra: a core install skips these tests.
pytest.importorskip("mujoco")
pytest.importorskip("trimesh")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from skelgrasp.sim.benchmark import (  # noqa: E402
    BenchmarkConfig,
    RoundJob,
    check_view,
    layout_of,
    run_round,
)
from skelgrasp.sim.camera import Camera  # noqa: E402
from skelgrasp.sim.episode import (  # noqa: E402
    Episode,
    approach_tilt_deg,
    pose_to_world,
    project_px,
    world_grasp_pose,
)
from skelgrasp.sim.gripper import GripperDriver  # noqa: E402
from skelgrasp.sim.objects import MeshPart, make_object  # noqa: E402
from skelgrasp.sim.scenes import place  # noqa: E402
from skelgrasp.sim.world import CellLayout, build_world  # noqa: E402
from skelgrasp.transforms import rotation_matrix, yaw_quaternion  # noqa: E402
from skelgrasp.types import CameraIntrinsics, GraspPose  # noqa: E402

# A principal point on a pixel centre, so that one pixel looks exactly along the optical axis.
CENTRED = CameraIntrinsics(640, 480, 525.0, 525.0, 320.0, 240.0)
CUBE_M = 0.05


def _box(name, size, index=0, mass_kg=0.1):
    mesh = trimesh.creation.box(size)
    return make_object(name, [MeshPart(np.asarray(mesh.vertices), np.asarray(mesh.faces))],
                       mass_kg, index)


def _camera_points(depth, camera):
    """Camera-frame points of every pixel (metres)."""
    ys, xs = np.indices(depth.shape)
    return np.stack([(xs - camera.cx) * depth / camera.fx, (ys - camera.cy) * depth / camera.fy,
                     depth], axis=-1)


# ----------------------------------------------------------------------------- camera pose

def test_tilt_zero_is_todays_camera():
    today = np.array([[1.0, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 0.8], [0, 0, 0, 1]])
    layout = CellLayout()
    np.testing.assert_array_equal(layout.T_world_camera, today)
    np.testing.assert_array_equal(CellLayout(camera_tilt_deg=0.0).T_world_camera, today)
    assert layout.home_m == (0.0, 0.0, 0.9)
    world = build_world([])
    np.testing.assert_array_equal(world.model.cam_pos[0], [0.0, 0.0, 0.8])
    np.testing.assert_array_equal(world.model.cam_quat[0], [1.0, 0.0, 0.0, 0.0])
    # The historical top-down pose formula is kept exactly for a straight-down camera.
    pose = world_grasp_pose(np.array([0.1, 0.05, 0.06]), 0.3, 0.1, today)
    assert pose.orientation_xyzw == (0.0, 0.0, math.sin(-0.15), math.cos(-0.15))


@pytest.mark.parametrize(("tilt", "height"), [(30.0, 0.8), (-20.0, 0.6), (45.0, 1.0)])
def test_tilted_camera_keeps_the_table_centre_at_the_image_centre(tilt, height):
    marker = _box("marker", (0.04, 0.04, 0.002))
    layout = CellLayout(camera_tilt_deg=tilt, camera_height_m=height)
    world = build_world([marker], camera=CENTRED, layout=layout)
    world.set_object_pose(0, np.array([0.0, 0.0, 0.001]), yaw_quaternion(0.0))
    mujoco.mj_forward(world.model, world.data)
    frame = Camera(world, noise=False).capture()
    # The pose's arithmetic: the origin projects onto the principal point, at h / cos(tilt).
    np.testing.assert_allclose(project_px(np.zeros(3), layout.T_world_camera, CENTRED),
                               (CENTRED.cx, CENTRED.cy), atol=1e-9)
    # The rendering: the centre pixel sees the marker at the table centre ...
    centre = (int(CENTRED.cy), int(CENTRED.cx))
    assert frame.segmentation[centre] == 0
    ys, xs = np.nonzero(frame.segmentation == 0)
    assert abs(xs.mean() - CENTRED.cx) < 1.0 and abs(ys.mean() - CENTRED.cy) < 1.0
    expected = (height - 0.002) / math.cos(math.radians(tilt))
    assert frame.depth_m[centre] == pytest.approx(expected, abs=1e-3)
    # ... and maps back to the optical axis's point on the marker's top, 2 mm above the origin.
    points = _camera_points(frame.depth_m.astype(float), CENTRED)
    world_points = points @ layout.T_world_camera[:3, :3].T + layout.T_world_camera[:3, 3]
    on_axis = (0.0, 0.002 * math.tan(math.radians(tilt)), 0.002)
    np.testing.assert_allclose(world_points[centre], on_axis, atol=2e-4)


@pytest.mark.parametrize("tilt", [0.0, 15.0, 30.0, -40.0])
def test_table_normal_is_tilt_degrees_from_the_optical_axis(tilt):
    world = build_world([], camera=CENTRED, layout=CellLayout(camera_tilt_deg=tilt))
    frame = Camera(world, noise=False).capture()
    points = _camera_points(frame.depth_m.astype(float), CENTRED)[140:340, 220:420].reshape(-1, 3)
    assert (points[:, 2] > 0).all()  # the middle of the image is all table
    centred = points - points.mean(axis=0)
    normal = np.linalg.svd(centred, full_matrices=False)[2][-1]
    angle = math.degrees(math.acos(abs(normal[2])))
    assert angle == pytest.approx(abs(tilt), abs=0.05)
    # The plane is the table: 0 m in the world, at h / cos(tilt) along the optical axis.
    assert abs(points @ normal).std() < 1e-3


@pytest.mark.parametrize(("tilt", "height"), [(0.0, 0.8), (30.0, 0.8), (45.0, 1.2),
                                            (60.0, 0.8), (-30.0, 0.8)])
def test_the_place_tote_stays_out_of_a_tilted_view(tilt, height):
    # The tote moves to the camera's side of the table, behind the camera: it stays unseen.
    config = BenchmarkConfig(camera_tilt_deg=tilt, camera_height_m=height)
    check_view(config)
    layout = layout_of(config)
    assert math.copysign(1.0, layout.tote_m[1]) == (1.0 if tilt >= 0 else -1.0)
    world = build_world([], camera=CENTRED, layout=layout)
    assert world.model.body("tote").pos[1] == layout.tote_m[1]
    frame = Camera(world, noise=False).capture()
    # Nothing in view stands higher than the table (the floor beyond it is lower).
    points = _camera_points(frame.depth_m.astype(float), CENTRED)
    world_z = points @ layout.T_world_camera[2, :3] + layout.T_world_camera[2, 3]
    assert world_z[frame.depth_m > 0].max() < 1e-3


def test_a_camera_that_would_see_the_tote_is_refused():
    with pytest.raises(ValueError, match="tote"):
        check_view(BenchmarkConfig(camera_height_m=3.0))


def test_poses_map_to_the_world_through_the_tilted_camera():
    layout = CellLayout(camera_tilt_deg=30.0, camera_height_m=0.7)
    T = layout.T_world_camera
    point = np.array([0.08, -0.05, 0.04])
    for yaw in (0.0, 0.7, -1.2):
        pose = world_grasp_pose(point, yaw, 0.1, T)
        back, back_yaw = pose_to_world(pose, T)
        np.testing.assert_allclose(back, point, atol=1e-12)
        assert back_yaw == pytest.approx(yaw, abs=1e-9)
        # A top-down pose from a tilted camera: its approach, mapped to the world, is -z.
        np.testing.assert_allclose(T[:3, :3] @ pose.rotation[:, 2], (0, 0, -1), atol=1e-9)
        assert approach_tilt_deg(pose, T) == pytest.approx(0.0, abs=1e-6)
    # The detector's convention (approach = the optical axis) is 30 degrees off vertical.
    along_axis = GraspPose(pose.position_m, (0.0, 0.0, 0.0, 1.0), 0.1, 0.05)
    assert approach_tilt_deg(along_axis, T) == pytest.approx(30.0, abs=1e-9)


def _highest_cube_planner(world, layout):
    """Ground truth: a top-down grasp over the highest cube on the table, across two faces."""

    def planner(depth, rgb, camera):
        left = [i for i in range(len(world.objects)) if world.on_table(i)]
        if not left:
            return None
        i = max(left, key=lambda k: world.object_pose(k)[0][2])
        pos, quat = world.object_pose(i)
        axes = rotation_matrix(quat).T  # the cube's axes in the world
        flat = min(axes, key=lambda a: abs(a[2]))  # the most horizontal one
        yaw = math.atan2(flat[1], flat[0])
        top = pos + np.array([0.0, 0.0, CUBE_M / 2])
        return world_grasp_pose(top, yaw, 0.09, layout.T_world_camera)

    return planner


# ---------------------------------------------------------------------------------- bin

def _bin_world(count, layout=None):
    cubes = [_box(f"cube{k}", (CUBE_M,) * 3, k) for k in range(count)]
    return build_world(cubes, layout=layout, pick_bin=True)


# Three cubes on the bin's floor, 14 cm apart and 7 cm clear of the walls: the open fingers
# (9 cm, across two faces) miss the neighbours and the walls by centimetres, whatever the yaw.
BIN_SPOTS = (((-0.07, -0.05), 0.0), ((0.07, -0.05), 0.5), ((0.0, 0.07), -0.9))


@pytest.mark.parametrize("tilt", [0.0, 30.0])
def test_a_bin_round_with_a_known_pose_lifts_every_cube(tilt):
    layout = CellLayout(camera_tilt_deg=tilt)
    world = _bin_world(len(BIN_SPOTS), layout)
    for i, ((x, y), yaw) in enumerate(BIN_SPOTS):
        world.set_object_pose(i, np.array([x, y, CUBE_M / 2 + 0.001]), yaw_quaternion(yaw))
    episode = Episode(world, _highest_cube_planner(world, layout), Camera(world, noise=False))
    episode.driver.step(0.3)  # resting on the floor
    assert all(world.in_pick_bin(i) for i in range(len(BIN_SPOTS)))
    attempts, end = episode.run(np.random.default_rng(5), max_attempts=9)
    assert end == "cleared", [(a.outcome, a.detail) for a in attempts]
    assert [a.outcome for a in attempts] == ["success"] * 3
    assert all(a.approach_tilt_deg == pytest.approx(0.0, abs=1e-6) for a in attempts)
    assert sorted(episode.cleared) == [0, 1, 2]


def test_cubes_dropped_into_the_bin_land_in_it():
    # Dropped from above the 15 cm walls over the floor: a cube lands in the bin (each of
    # these 18 did when written); the few that might bounce out are left out of the round.
    placed = 0
    for seed in range(6):
        world = _bin_world(3)
        kept = place(GripperDriver(world), "bin", np.random.default_rng(seed))
        assert all(world.in_pick_bin(i) for i in kept)
        assert not any(world.on_table(i) for i in set(range(3)) - set(kept))
        placed += len(kept)
    assert placed >= 15


def test_bin_walls_are_in_the_depth_image_above_the_objects():
    world = _bin_world(4)
    place(GripperDriver(world), "bin", np.random.default_rng(2))
    frame = Camera(world, noise=False).capture()
    layout = world.layout
    objects = frame.depth_m[frame.segmentation >= 0]
    assert objects.size > 0
    centre = layout.pick_bin_inner_half_m + layout.pick_bin_wall_m / 2
    height = layout.pick_bin_wall_height_m
    for x, y in ((centre, 0.0), (-centre, 0.0), (0.0, centre), (0.0, -centre)):
        u, v = np.round(project_px(np.array([x, y, height]), layout.T_world_camera,
                                   world.camera)).astype(int)
        assert frame.segmentation[v, u] == -1
        assert frame.depth_m[v, u] == pytest.approx(layout.camera_height_m - height, abs=1e-3)
        assert frame.depth_m[v, u] < objects.min()
    assert np.count_nonzero(frame.depth_m < layout.camera_height_m - height + 0.002) > 1000


@pytest.mark.parametrize(("offset", "outcomes"), [
    (0.0, {"collision"}),                     # a finger comes down on the wall's top
    (0.05, {"collision", "empty_close"}),     # the fingers straddle the wall and close on it
])
def test_a_grasp_on_the_bin_wall_fails(offset, outcomes):
    world = _bin_world(1)
    world.set_object_pose(0, np.array([0.0, 0.0, CUBE_M / 2]), yaw_quaternion(0.0))
    layout = world.layout
    wall_x = layout.pick_bin_inner_half_m + layout.pick_bin_wall_m / 2
    # The left finger pad lands on the wall (offset 0) or the wall lies between the fingers.
    point = np.array([wall_x + 0.045 - offset, 0.0, layout.pick_bin_wall_height_m])

    def planner(depth, rgb, camera):
        return world_grasp_pose(point, 0.0, 0.09, layout.T_world_camera)

    attempt = Episode(world, planner, Camera(world, noise=False)).attempt(
        0, np.random.default_rng(0))
    assert attempt.outcome in outcomes, attempt
    assert world.in_pick_bin(0)


def test_same_seed_same_bin_round_with_a_tilted_camera():
    job = RoundJob("bin", "centroid", 0, 11, ("061_foam_brick", "077_rubiks_cube", "013_apple"))
    config = BenchmarkConfig(camera_tilt_deg=25.0, camera_height_m=0.75)
    first, second = run_round(job, config), run_round(job, config)

    def outcomes(result):
        return [(a.outcome, a.object, a.grasp_xyz_m, a.closed_opening_m, a.approach_tilt_deg)
                for a in result.attempts]

    assert outcomes(first) == outcomes(second)
    assert first.objects == second.objects and len(first.objects) == 3
    assert first.cleared == second.cleared


@pytest.mark.parametrize(("scenario", "tilt", "height"),
                         [("isolated", 0.0, 0.4), ("isolated", 40.0, 0.5), ("clutter", 0.0, 0.3)])
def test_objects_are_left_in_the_scene_only_when_seen_whole(scenario, tilt, height):
    # Bars 8 cm long under a low or tilted camera: placed by their centres alone, or left
    # where they settled, some stuck out of the image (the detector leaves those out).
    layout = CellLayout(camera_tilt_deg=tilt, camera_height_m=height)
    world = build_world([_box(f"bar{k}", (0.08, 0.03, 0.03), k) for k in range(6)],
                        layout=layout)
    placed = place(GripperDriver(world), scenario, np.random.default_rng(0))
    assert len(placed) >= 2
    mujoco.mj_forward(world.model, world.data)  # the parked ones rendered where they went
    camera = Camera(world, noise=False)
    try:
        seg = camera.capture().segmentation
    finally:
        camera.close()
    border = np.concatenate([seg[0], seg[-1], seg[:, 0], seg[:, -1]])
    assert set(np.unique(seg[seg >= 0])) == set(placed)
    assert not np.isin(border, placed).any()
