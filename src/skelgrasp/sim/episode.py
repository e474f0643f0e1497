"""One pick-and-place attempt and one round, by the paper's motion sequence, with the judge.

Attempt: view -> detect -> move above the grasp at a fixed height -> descend -> close ->
lift vertically -> hold -> move to the tote (the closing axis along its diagonal) -> down
to just above its walls -> open -> back to the view pose.

The judge: an attempt succeeds when the object lifted between the fingers stays there through
the lift and a 2 s hold and lands in the tote. Otherwise the attempt records one of
:data:`FAILURES`. A round repeats attempts until the table is clear, the planner finds no
grasp, or 3 attempts in a row fail; in the field's clutter removal (the ``pile`` scenario) a
frame without a grasp is one of those failures and does not end the round by itself.

The arm is a top-down picker (x, y, z and yaw, like the paper's): the planner's camera-frame
pose is mapped to the world by the camera's pose, and the gripper descends vertically onto the
pose's point with its closing axis along the pose's closing axis projected onto the table
plane. The pose's approach axis (its z, mapped to the world) is not assumed vertical: its angle
from the world's down direction is recorded with every attempt (``approach_tilt_deg``), and a
pose whose approach is tilted is executed as that top-down grasp (see docs/sim.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from skelgrasp.sim.camera import Camera, Frame
from skelgrasp.sim.gripper import GripperDriver, MoveResult, PhysicsBlowup
from skelgrasp.sim.planner import Planner, RetryingPlanner, TruthPlanner
from skelgrasp.sim.scenes import seen_whole, settle
from skelgrasp.sim.world import World
from skelgrasp.transforms import quaternion, yaw_quaternion
from skelgrasp.types import CameraIntrinsics, GraspPose

SUCCESS = "success"
FAILURES = ("no_grasp", "empty_close", "slip", "collision", "dropped_transfer")
"""Failure reasons: no grasp found, closed on nothing, slipped during lift or hold, collided
on the way down, dropped on the way to the tote (or missed it)."""
NOT_PLANNED_AGAIN = ("empty_close", "slip", "collision")
"""Failures after which the round's planner is told the grasp failed
(:class:`~skelgrasp.sim.planner.RetryingPlanner`): the object is about where it was, and the
same frame would give the same grasp. (After a drop it lies elsewhere.)"""


@dataclass(frozen=True)
class MotionParams:
    """The fixed parts of the motion sequence (metres, seconds, m/s)."""

    approach_height_m: float = 0.25
    """Height above the table of the intermediate point above the grasp, and of the lift
    (raised to 15 cm above the pick bin's walls in the ``bin`` scenario)."""
    grasp_depth_m: float = 0.027
    """How far below the detected surface point the fingertips go when the grasp states no
    depth (``GraspPose.finger_depth_m`` None: the paper's, and the baselines in the camera
    view). Their check is that the finger regions lie ``depth_threshold_m`` (3 cm) below the
    object's top, so going deeper than that, less a margin for the depth noise, lands
    fingers on neighbours."""
    table_clearance_m: float = 0.004
    """The fingertips never go lower than this above the table."""
    free_speed: float = 0.8
    descent_speed: float = 0.25
    lift_speed: float = 0.25
    transfer_speed: float = 0.5
    place_yaw_rad: float = math.pi / 4
    """Yaw of the closing axis over the tote: along a diagonal, the longest line inside it.
    Whether the object is longest across the jaws (a handle held) or along them, its long
    axis then lies along one of the two diagonals (a 33 cm hammer in a 30 cm tote). Of
    ``+-place_yaw_rad`` the one on the grasp's side is taken: the jaws turn 45 degrees at
    most on the way (a fast turn shakes loose what is held far from its centre of mass)."""
    place_clearance_m: float = 0.03
    """Over the tote the gripper goes down until what it holds clears the tote's walls by
    this (it hangs at most as far below the fingertips as they went above what it stood
    on), then opens: from the lift's height, what was let go fell 15 to 25 cm."""
    hold_s: float = 2.0
    max_consecutive_failures: int = 3


@dataclass(frozen=True)
class Attempt:
    """The record of one attempt (positions in the world frame, metres and radians)."""

    index: int
    outcome: str
    """``"success"`` or one of :data:`FAILURES`."""
    object: str
    """Name of the object the grasp was on (``""`` when no grasp was found)."""
    latency_ms: float
    sim_time_s: float
    wall_time_s: float
    grasp_xyz_m: tuple[float, float, float] | None
    grasp_yaw_rad: float | None
    opening_m: float | None
    """Opening the planner asked for."""
    closed_opening_m: float | None
    """Opening measured after closing."""
    detail: str = ""
    approach_tilt_deg: float | None = None
    """Angle between the pose's approach axis, in the world, and the world's down direction
    (the direction the gripper descends in); None when no grasp was found."""
    motion_s: float = 0.0
    """Simulated time the arm was moving: approach, descent, close, lift, transfer, release
    and the way back to the view pose; :attr:`sim_time_s` less the judge's hold and the
    waits for objects to come to rest (a real cell does neither). 0 when no grasp was found."""


@dataclass(frozen=True)
class FrameRecord:
    """The frame an attempt was planned on, with the planner's pose (for ``--save-frames``)."""

    index: int
    frame: Frame
    pose: GraspPose | None


def pose_to_world(pose: GraspPose, T_world_camera: np.ndarray) -> tuple[np.ndarray, float]:
    """The grasp point (m) and the closing direction's yaw (rad, folded into (-pi/2, pi/2])."""
    p = T_world_camera @ np.array([*pose.position_m, 1.0])
    closing = T_world_camera[:3, :3] @ pose.rotation[:, 0]
    yaw = math.atan2(closing[1], closing[0])
    # A two-finger grasp is the same after a half turn: take the smaller rotation.
    if yaw > math.pi / 2:
        yaw -= math.pi
    elif yaw <= -math.pi / 2:
        yaw += math.pi
    return p[:3], yaw


def approach_tilt_deg(pose: GraspPose, T_world_camera: np.ndarray) -> float:
    """Angle (degrees) between the pose's approach axis in the world and world -z."""
    approach = T_world_camera[:3, :3] @ pose.rotation[:, 2]
    cos = -approach[2] / max(float(np.linalg.norm(approach)), 1e-12)
    return math.degrees(math.acos(float(np.clip(cos, -1.0, 1.0))))


def world_grasp_pose(
    point_m: np.ndarray, yaw_rad: float, opening_m: float, T_world_camera: np.ndarray,
    object_width_m: float = 0.0,
) -> GraspPose:
    """The camera-frame :class:`GraspPose` of a top-down grasp at a world point and yaw.

    The approach (the pose's z) is world -z and the closing axis (its x) is horizontal at
    ``yaw_rad``, whatever the camera's pose: the inverse of :func:`pose_to_world`. Scripted
    planners (and the tests) use it to grasp from ground truth.

    Parameters
    ----------
    point_m : (3,) float array, metres
        The grasp point, world frame.
    yaw_rad : float, radians
        The closing axis' angle about world z.
    opening_m : float, metres
        The jaws' opening.
    T_world_camera : (4, 4) float array
        The camera's pose in the world (metres).
    object_width_m : float, metres
        The object's width along the closing axis, for the record.

    Returns
    -------
    GraspPose
        In the camera frame (metres, ``xyzw``).
    """
    T_camera_world = np.linalg.inv(T_world_camera)
    p = T_camera_world @ np.array([*point_m, 1.0])
    closing = T_camera_world[:3, :3] @ np.array([math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
    approach = T_camera_world[:3, :3] @ np.array([0.0, 0.0, -1.0])
    if np.allclose(approach, (0.0, 0.0, 1.0), rtol=0.0, atol=1e-12):
        # Straight-down camera: a rotation about the camera's z (the historical formula).
        quat = yaw_quaternion(math.atan2(closing[1], closing[0]))
    else:
        quat = quaternion(np.column_stack([closing, np.cross(approach, closing), approach]))
    return GraspPose(tuple(float(v) for v in p[:3]), quat, opening_m, object_width_m)


def project_px(point_m: np.ndarray, T_world_camera: np.ndarray,
               camera: CameraIntrinsics) -> np.ndarray:
    """Pixel ``(x, y)`` (float) of a world point in front of the camera.

    Parameters
    ----------
    point_m : (3,) float array, metres
        The point, world frame.
    T_world_camera : (4, 4) float array
        The camera's pose in the world (metres).
    camera : CameraIntrinsics
        Its intrinsics (pixels).

    Returns
    -------
    (2,) float array, pixels
    """
    p = np.linalg.inv(T_world_camera) @ np.array([*point_m, 1.0])
    return np.array([camera.fx * p[0] / p[2] + camera.cx, camera.fy * p[1] / p[2] + camera.cy])


class Episode:
    """Runs attempts in one world with one planner; ``on_frame`` sees every planned frame.

    Parameters
    ----------
    world : World
        The cell, its objects placed.
    planner : Planner
        What turns a frame into a grasp pose.
    camera : Camera
        The cell's camera.
    motion : MotionParams, optional
        The motion sequence's fixed parts (metres, seconds); None: the defaults.
    on_frame : callable, optional
        Called with each attempt's :class:`FrameRecord` (``--save-frames``).
    """

    def __init__(
        self,
        world: World,
        planner: Planner,
        camera: Camera,
        motion: MotionParams | None = None,
        on_frame: Callable[[FrameRecord], None] | None = None,
    ) -> None:
        self.world = world
        self.planner = planner
        self.camera = camera
        self.motion = motion or MotionParams()
        self.driver = GripperDriver(world)
        self._waited_s = 0.0
        self.on_frame = on_frame
        self.cleared: list[int] = []
        self.failed: list[GraspPose] = []
        """The grasps of the failures in :data:`NOT_PLANNED_AGAIN` so far (camera frame)."""
        self._obstacles = {world.model.body("table").id, world.model.body("tote").id,
                           *world.object_bodies}
        if world.pick_bin:
            self._obstacles.add(world.model.body("pick_bin").id)
        # Above the grasp, and the lift: the motion's height, or clear of the bin's walls.
        self._approach_z = max(self.motion.approach_height_m, world.pick_area_top_m + 0.15)

    # ---------------------------------------------------------------------------- helpers
    def remaining(self) -> list[int]:
        """Objects still on the table (a query: it changes nothing)."""
        return [i for i in range(len(self.world.objects))
                if i not in self.cleared and self.world.on_table(i)]

    def park_lost(self) -> None:
        """Park the objects that fell off the table, so that they cost no physics, and those
        that came to rest where the camera no longer sees them whole (a drop on the way to
        the tote): as at a round's start (:func:`~skelgrasp.sim.scenes.seen_whole`), they
        are not objects the robot could be asked to clear, and the drop was its failure."""
        # The vertices where the poses are now, also when one was set since the last step
        # (positions only: the next step is the same).
        mujoco.mj_kinematics(self.world.model, self.world.data)
        for i in range(len(self.world.objects)):
            if i in self.cleared:
                continue
            if self.world.object_pose(i)[0][2] < -0.1 or (self.world.on_table(i)
                                                          and not seen_whole(self.world, i)):
                self.world.park(i)

    def _held(self) -> set[int]:
        """Objects touching both fingers."""
        touching: dict[int, set[int]] = {}
        for finger, other, _ in self.world.contacts_with(set(self.world.finger_bodies)):
            if other in self.world.body_object:
                touching.setdefault(self.world.body_object[other], set()).add(finger)
        return {i for i, fingers in touching.items() if len(fingers) == 2}

    def _target(self, frame: Frame, grasp_xyz: np.ndarray) -> int | None:
        """The object under the grasp point (segmentation), else the nearest one on the table."""
        x, y = np.round(project_px(grasp_xyz, self.world.layout.T_world_camera,
                                   self.world.camera)).astype(int)
        c = self.world.camera
        if 0 <= x < c.width and 0 <= y < c.height and frame.segmentation[y, x] >= 0:
            return int(frame.segmentation[y, x])
        left = self.remaining()
        if not left:
            return None
        dist = [np.linalg.norm(self.world.object_pose(i)[0][:2] - grasp_xyz[:2]) for i in left]
        return left[int(np.argmin(dist))]

    def _go_home(self) -> None:
        """Open, rise clear of the table, return to the view pose and let the scene settle."""
        m, tcp = self.motion, self.world.tcp
        self.driver.set_opening(self.world.gripper.max_opening_m, speed=0.4)
        if tcp[2] < self._approach_z:
            self.driver.move((tcp[0], tcp[1], self._approach_z), speed=m.lift_speed)
        self.driver.move(self.world.layout.home_m, 0.0, speed=m.free_speed, settle_s=0.0)
        start = self.world.data.time
        settle(self.driver, self.remaining(), max_s=1.0)
        self._waited_s += self.world.data.time - start

    def _wait(self, seconds: float) -> None:
        """Let the physics run with the arm still (not motion: see ``Attempt.motion_s``)."""
        start = self.world.data.time
        self.driver.step(seconds)
        self._waited_s += self.world.data.time - start

    # ---------------------------------------------------------------------------- attempt
    def attempt(self, index: int, rng: np.random.Generator) -> Attempt:
        """One attempt from the view pose back to the view pose: a frame, the planner's
        grasp, and the pick and place it asks for.

        Returns
        -------
        Attempt
            Its outcome, the grasp (world frame, metres and radians) and its times (seconds,
            the planner's latency in milliseconds).
        """
        world, m = self.world, self.motion
        wall0, sim0 = time.perf_counter(), world.data.time
        self._waited_s = 0.0
        frame, pose, latency_ms = self._plan(index, rng)

        def record(outcome: str, name: str = "", detail: str = "", **grasp) -> Attempt:
            sim_s = world.data.time - sim0
            return Attempt(index, outcome, name, latency_ms, sim_s, time.perf_counter() - wall0,
                           detail=detail, motion_s=sim_s - self._waited_s, **grasp)

        if pose is None:
            return record("no_grasp", grasp_xyz_m=None, grasp_yaw_rad=None, opening_m=None,
                          closed_opening_m=None)
        point, yaw = pose_to_world(pose, world.layout.T_world_camera)
        target = self._target(frame, point)
        depth = m.grasp_depth_m if pose.finger_depth_m is None else pose.finger_depth_m
        tip_z = max(point[2] - depth, m.table_clearance_m)
        # The planner's pre-shape, as the contract of GraspPose says; measured: opening any
        # less lands the pads on round objects whenever the grasp is a few mm off-centre.
        opening = float(np.clip(pose.opening_m, 0.0, world.gripper.max_opening_m))
        grasp = dict(grasp_xyz_m=tuple(float(v) for v in point), grasp_yaw_rad=float(yaw),
                     opening_m=opening, closed_opening_m=None,
                     approach_tilt_deg=approach_tilt_deg(pose, world.layout.T_world_camera))
        outcome, name, detail = self._pick(point, yaw, tip_z, target, grasp)
        if outcome in NOT_PLANNED_AGAIN:
            self.failed.append(pose)
        return record(outcome, name, detail, **grasp)

    def _plan(self, index: int, rng: np.random.Generator
              ) -> tuple[Frame, GraspPose | None, float]:
        """The frame seen from the view pose, the planner's grasp on it (None: none) and how
        long the planner took (milliseconds)."""
        frame = self.camera.capture(rng)
        t0 = time.perf_counter()
        if isinstance(self.planner, RetryingPlanner):
            pose = self.planner.plan(frame, self.world.camera, tuple(self.failed))
        elif isinstance(self.planner, TruthPlanner):
            pose = self.planner.from_truth(frame, self.world.camera)
        else:
            pose = self.planner(frame.depth_m, frame.rgb, self.world.camera)
        latency_ms = (time.perf_counter() - t0) * 1e3
        if self.on_frame is not None:
            self.on_frame(FrameRecord(index, frame, pose))
        return frame, pose, latency_ms

    def _pick(self, point: np.ndarray, yaw: float, tip_z: float, target: int | None,
              grasp: dict) -> tuple[str, str, str]:
        """Pre-shape, descend and close at the grasp (world ``point``, metres, and ``yaw``,
        radians; the fingertips down to ``tip_z``), then lift and place what the fingers hold.

        Returns the outcome, the object's name and a detail; ``grasp`` gets the opening the
        fingers closed to (``closed_opening_m``)."""
        world, m = self.world, self.motion
        name = world.objects[target].name if target is not None else ""
        self.driver.set_opening(grasp["opening_m"], speed=0.4)
        self.driver.move((point[0], point[1], self._approach_z), yaw, speed=m.free_speed)
        hit: MoveResult = self.driver.move((point[0], point[1], tip_z), yaw,
                                           speed=m.descent_speed, watch=self._obstacles)
        if hit.blocked:
            other = world.body_object.get(hit.blocked_by)
            what = (world.model.body(hit.blocked_by).name if other is None
                    else "itself" if other == target else world.objects[other].name)
            self._go_home()
            return "collision", name, f"landed on {what} ({hit.contact_force_n:.0f} N)"
        grasp["closed_opening_m"] = self.driver.close()
        held = self._held()
        if not held:
            self._go_home()
            return "empty_close", name, ""
        if target not in held:
            # The fingers caught another object than the one under the grasp point.
            target = min(held)
            name = world.objects[target].name
        return self._lift_and_place(point, yaw, tip_z, target, name)

    def _lift_and_place(self, point: np.ndarray, yaw: float, tip_z: float, target: int,
                        name: str) -> tuple[str, str, str]:
        """Lift the held ``target`` out, hold it, carry it to the tote and let go; the
        outcome, ``name`` and a detail."""
        world, m = self.world, self.motion
        approach_z = self._approach_z
        lift_from = world.object_pose(target)[0][2]
        self.driver.move((point[0], point[1], approach_z), yaw, speed=m.lift_speed)
        self._wait(m.hold_s)
        lifted = world.object_pose(target)[0][2] - lift_from
        if target not in self._held() or lifted < 0.5 * (approach_z - tip_z):
            self._go_home()
            return "slip", name, f"lifted {lifted:.3f} m"

        tx, ty = world.layout.tote_m
        place_yaw = math.copysign(m.place_yaw_rad, yaw)
        self.driver.move((tx, ty, approach_z), place_yaw, speed=m.transfer_speed)
        release_z = world.layout.tote_wall_height_m + m.place_clearance_m + tip_z
        if release_z < approach_z:
            self.driver.move((tx, ty, release_z), place_yaw, speed=m.lift_speed)
        carried = target in self._held()
        self.driver.set_opening(world.gripper.max_opening_m, speed=0.4)
        self._wait(0.6)
        for i in range(len(world.objects)):  # anything that came along and landed counts
            if i not in self.cleared and world.in_tote(i):
                self.cleared.append(i)
                world.park(i)
        success = target in self.cleared
        self._go_home()
        if success:
            return SUCCESS, name, ""
        return "dropped_transfer", name, ("fell on the way" if not carried
                                          else "landed outside the tote")

    # ------------------------------------------------------------------------------ round
    def run(self, rng: np.random.Generator, *, max_attempts: int,
            no_grasp_ends: bool = True) -> tuple[list[Attempt], str]:
        """Attempts until the table is clear, no grasp, 3 failures in a row or the limit.

        With ``no_grasp_ends`` False (the field's clutter removal, the ``pile`` scenario) a
        frame without a grasp is one more failed attempt, and the next frame is another
        draw of the noise. Returns the attempts and how the round ended; a physics blow-up
        ends it as ``"invalid: ..."`` (the attempts before it are kept for the record).

        Parameters
        ----------
        rng : numpy.random.Generator
            The round's randomness (the noise's draws).
        max_attempts : int
            The most attempts.
        no_grasp_ends : bool
            Whether a frame without a grasp ends the round.

        Returns
        -------
        attempts : list of Attempt
            In order.
        end : str
            How the round ended.
        """
        attempts: list[Attempt] = []
        failures = 0
        while True:
            self.park_lost()
            if not self.remaining():
                return attempts, "cleared"
            if len(attempts) >= max_attempts:
                return attempts, "attempt_limit"
            try:
                attempt = self.attempt(len(attempts), np.random.default_rng(rng.integers(2**63)))
            except PhysicsBlowup as exc:
                return attempts, f"invalid: {exc}"
            attempts.append(attempt)
            if attempt.outcome == "no_grasp" and no_grasp_ends:
                return attempts, "no_grasp"
            failures = 0 if attempt.outcome == SUCCESS else failures + 1
            if failures >= self.motion.max_consecutive_failures:
                return attempts, "failures"
