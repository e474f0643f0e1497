"""The simulated cell's physics and judge: scripted grasps on a box with known pose."""

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

# The simulator is the sim extra: a core install skips these tests.
pytest.importorskip("mujoco")
pytest.importorskip("trimesh")

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from skelgrasp.sim.camera import Camera  # noqa: E402
from skelgrasp.sim.episode import Episode, MotionParams, world_grasp_pose  # noqa: E402
from skelgrasp.sim.objects import MeshPart, make_object  # noqa: E402
from skelgrasp.sim.world import build_world  # noqa: E402
from skelgrasp.transforms import yaw_quaternion  # noqa: E402

BOX_SIZE = (0.05, 0.12, 0.06)  # short side along world x
BOX_XY = np.array([0.1, 0.05])


def _box_world(mass_kg: float = 0.2):
    box = trimesh.creation.box(BOX_SIZE)
    obj = make_object("box", [MeshPart(np.asarray(box.vertices), np.asarray(box.faces))], mass_kg)
    world = build_world([obj])
    world.set_object_pose(0, np.array([*BOX_XY, BOX_SIZE[2] / 2]), yaw_quaternion(0.0))
    return world


def _attempt(world, offset_xyz=(0.0, 0.0, 0.0), yaw=0.0, opening=0.09):
    """One attempt with a planner that always grasps the box's top centre plus an offset."""
    top = np.array([*BOX_XY, BOX_SIZE[2]]) + np.asarray(offset_xyz)

    def planner(depth, rgb, camera):
        return world_grasp_pose(top, yaw, opening, world.layout.T_world_camera)

    episode = Episode(world, planner, Camera(world, noise=False))
    return episode.attempt(0, np.random.default_rng(0)), episode


def test_grasp_across_short_side_at_centre_lifts_the_box():
    world = _box_world()
    attempt, episode = _attempt(world)
    assert attempt.outcome == "success", attempt
    assert attempt.object == "box"
    assert attempt.closed_opening_m == pytest.approx(BOX_SIZE[0], abs=0.004)
    assert episode.cleared == [0]
    assert attempt.sim_time_s > 2.0  # the 2 s hold was simulated


def test_the_gripper_lets_go_just_above_the_tote_walls():
    # A spy on the fingers: where the gripper is when they first open wide after the
    # close, over the tote.
    # The box turned by -1 rad and grasped across it: the jaws go to the diagonal on
    # their side, -45 degrees.
    world = _box_world()
    world.set_object_pose(0, np.array([*BOX_XY, BOX_SIZE[2] / 2]), yaw_quaternion(-1.0))
    released = []
    episode = Episode(world, lambda depth, rgb, camera: world_grasp_pose(
        np.array([*BOX_XY, BOX_SIZE[2]]), -1.0, 0.09, world.layout.T_world_camera),
        Camera(world, noise=False))
    set_opening = episode.driver.set_opening

    def spy(opening_m, speed=0.2):
        if opening_m == world.gripper.max_opening_m and episode.driver.world.opening_m < 0.06:
            released.append(world.tcp)
        set_opening(opening_m, speed)

    episode.driver.set_opening = spy
    assert episode.attempt(0, np.random.default_rng(0)).outcome == "success"
    motion = MotionParams()
    tip_z = BOX_SIZE[2] - motion.grasp_depth_m
    # The box hangs at most tip_z below the fingertips: its bottom clears the walls.
    expected_z = world.layout.tote_wall_height_m + motion.place_clearance_m + tip_z
    assert released[0][2] == pytest.approx(expected_z, abs=0.005)
    assert released[0][2] < episode._approach_z - 0.05
    assert np.hypot(*(released[0][:2] - np.asarray(world.layout.tote_m))) < 0.005
    assert released[0][3] == pytest.approx(-math.pi / 4, abs=0.02)


def test_an_object_longer_than_the_tote_lies_along_its_diagonal():
    # 34 cm long, the tote 30 cm inside: released across a side it rests on the walls.
    size = (0.03, 0.34, 0.03)
    outcomes = []
    for motion in (MotionParams(), MotionParams(place_yaw_rad=0.0)):
        bar = trimesh.creation.box(size)
        world = build_world([make_object(
            "bar", [MeshPart(np.asarray(bar.vertices), np.asarray(bar.faces))], 0.15)])
        world.set_object_pose(0, np.array([*BOX_XY, size[2] / 2]), yaw_quaternion(0.0))
        top = np.array([*BOX_XY, size[2]])
        episode = Episode(world, lambda depth, rgb, camera, w=world, t=top: world_grasp_pose(
            t, 0.0, 0.07, w.layout.T_world_camera), Camera(world, noise=False), motion)
        outcomes.append(episode.attempt(0, np.random.default_rng(0)))
    assert outcomes[0].outcome == "success", outcomes[0]
    assert outcomes[1].outcome == "dropped_transfer", outcomes[1]
    assert outcomes[1].detail == "landed outside the tote"


def test_an_object_that_comes_to_rest_half_out_of_view_leaves_the_round():
    # One box inside the camera's view, one across the image's right border (the view
    # reaches 0.49 m from the table's centre at 0.8 m): as if dropped there on the way.
    box = trimesh.creation.box(BOX_SIZE)
    part = MeshPart(np.asarray(box.vertices), np.asarray(box.faces))
    world = build_world([make_object("in", [part], 0.2), make_object("across", [part], 0.2)])
    world.set_object_pose(0, np.array([*BOX_XY, BOX_SIZE[2] / 2]), yaw_quaternion(0.0))
    world.set_object_pose(1, np.array([0.49, 0.0, BOX_SIZE[2] / 2]), yaw_quaternion(0.0))
    episode = Episode(world, lambda depth, rgb, camera: None, Camera(world, noise=False))
    episode.driver.step(0.2)
    assert episode.remaining() == [0, 1]
    episode.park_lost()
    assert episode.remaining() == [0] and not world.on_table(1)


def test_grasp_in_the_air_closes_on_nothing():
    attempt, _ = _attempt(_box_world(), offset_xyz=(0.25, 0.0, 0.0))
    assert attempt.outcome == "empty_close"
    assert attempt.closed_opening_m < 0.002


def test_finger_landing_on_the_box_is_a_collision():
    # Shifted by 4.5 cm along the closing axis, one finger comes down on the box's top.
    world = _box_world()
    attempt, _ = _attempt(world, offset_xyz=(0.045, 0.0, 0.0))
    assert attempt.outcome == "collision"
    assert "landed on itself" in attempt.detail
    assert world.on_table(0)


def test_object_heavier_than_the_grip_force_slips():
    # 2 fingers x 40 N x friction 1 hold 8 kg at most.
    attempt, _ = _attempt(_box_world(mass_kg=20.0))
    assert attempt.outcome == "slip"


def test_physics_stays_finite_and_the_box_rests():
    world = _box_world()
    episode = Episode(world, lambda *a: None, Camera(world, noise=False))
    episode.driver.step(1.0)
    assert not world.unstable()
    assert world.object_speed(0) < 1e-3
    attempt = episode.attempt(0, np.random.default_rng(0))
    assert attempt.outcome == "no_grasp"


def test_a_physics_blow_up_ends_the_round_as_invalid():
    world = _box_world()

    def sabotage(depth, rgb, camera):
        world.data.qvel[:] = np.nan  # what a diverging solver leaves behind
        return world_grasp_pose(np.array([*BOX_XY, BOX_SIZE[2]]), 0.0, 0.09,
                                world.layout.T_world_camera)

    episode = Episode(world, sabotage, Camera(world, noise=False))
    attempts, end = episode.run(np.random.default_rng(0), max_attempts=3)
    assert attempts == []
    assert end.startswith("invalid: physics blew up")
