"""The simulated work cell in MuJoCo: table, tote, view camera, WSG-50-like gripper, objects.

World frame: z up, origin on the table top at the centre of the workspace, lengths in metres.
The camera hangs ``camera_height_m`` above the table and looks at the origin (the table
centre, where the objects are laid out), which therefore lies on its optical axis, at the
principal point. By default it looks straight down with image x along world +x and image y
along world -y, so that

    T_world_camera = [[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, h], [0, 0, 0, 1]].

``camera_tilt_deg`` = t tilts it about the table's x axis: the camera moves out to
``y = h tan t`` (towards the tote, which stays out of view) and looks back at the origin, its
optical axis at t from the vertical; image x stays along world +x:

    R_world_camera = [[1, 0, 0], [0, -cos t, -sin t], [0, sin t, -cos t]].

The gripper is a body driven by position servos along world x, y, z and about z (yaw); its
frame (the tool centre point) sits between the fingertips, +x is the closing direction. Each
finger is a slide joint with its own force-limited servo. Physics settings are the ones that
gave stable grasps on this machine (DESIGN.md section 3).

The ``bin`` scenario adds a pick bin (:func:`build_world` with ``pick_bin=True``): four walls
standing on the table around the origin, in view of the camera, rendered and physical.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from skelgrasp.sim.objects import ObjectModel, hull_volume
from skelgrasp.transforms import Quaternion, from_mujoco, to_mujoco
from skelgrasp.types import KINECT_V1, WSG50, CameraIntrinsics, GripperSpec


@dataclass(frozen=True)
class CellLayout:
    """Where things are in the cell (metres, world frame)."""

    camera_height_m: float = 0.8
    camera_tilt_deg: float = 0.0
    """Tilt of the view camera about the table's x axis (degrees); see the module docstring."""
    table_half_m: tuple[float, float] = (0.6, 0.45)
    workspace_half_m: tuple[float, float] = (0.38, 0.27)
    """Isolated objects are placed inside this rectangle, inside the camera's view of the table
    (+-0.49 x +-0.37 m for a Kinect v1 at 0.8 m)."""
    tote_centre_m: tuple[float, float] = (0.0, 0.75)
    """Where the tote stands with a straight-down camera; see :attr:`tote_m`."""
    tote_inner_half_m: float = 0.15
    tote_wall_height_m: float = 0.12
    floor_z_m: float = -0.6
    """The floor under the table catches what falls off."""
    parking_m: tuple[float, float] = (3.0, 3.0)
    """Placed objects are parked in a row on the floor, far from the cell, from here on."""
    pick_bin_inner_half_m: float = 0.17
    """The ``bin`` scenario's pick bin: inner half side (m), centred on the origin."""
    pick_bin_wall_height_m: float = 0.15
    pick_bin_wall_m: float = 0.01
    """Wall thickness of the pick bin (m)."""

    @property
    def camera_position_m(self) -> tuple[float, float, float]:
        """Where the view camera is (world frame, m)."""
        t = math.radians(self.camera_tilt_deg)
        return (0.0, self.camera_height_m * math.tan(t) + 0.0, self.camera_height_m)

    @property
    def tote_m(self) -> tuple[float, float]:
        """Where the tote stands: :attr:`tote_centre_m`, or with a tilted camera on the
        camera's side of the table and at least 5 cm beyond the camera, behind its view."""
        x, y = self.tote_centre_m
        if self.camera_tilt_deg == 0:
            return (x, y)
        camera_y = self.camera_position_m[1]
        far = max(abs(y), abs(camera_y) + self.tote_inner_half_m + 0.06)
        return (x, math.copysign(far, camera_y))

    def tote_corners_m(self) -> np.ndarray:
        """The 8 corners of the tote's outer box (world frame, m)."""
        x, y = self.tote_m
        r = self.tote_inner_half_m + 0.02
        return np.array([[x + dx, y + dy, z] for dx in (-r, r) for dy in (-r, r)
                         for z in (-0.02, self.tote_wall_height_m)])

    @property
    def home_m(self) -> tuple[float, float, float]:
        """The gripper's view pose: just above the camera, out of its sight."""
        x, y, z = self.camera_position_m
        return (x, y, z + 0.1)

    @property
    def R_world_camera(self) -> np.ndarray:
        """3 x 3 rotation of the (OpenCV-convention) camera frame in the world frame."""
        t = math.radians(self.camera_tilt_deg)
        c, s = math.cos(t), math.sin(t)
        return np.array([[1.0, 0, 0], [0, -c, -s], [0, s, -c]]) + 0.0  # no negative zeros

    @property
    def T_world_camera(self) -> np.ndarray:
        """4 x 4 pose of the (OpenCV-convention) camera frame in the world frame."""
        T = np.eye(4)
        T[:3, :3] = self.R_world_camera
        T[:3, 3] = self.camera_position_m
        return T


TOTE_SCENARIOS = ("bin", "pile")
"""The scenarios whose cell has the pick bin (:func:`build_world` with ``pick_bin=True``)."""

TOTE_TIP_HEIGHT_M = 0.02
"""How far above the pick bin's floor the tote cell's fingertips reach with the palm at the
walls' top (:func:`cell_gripper`)."""


def cell_gripper(scenarios: Iterable[str], layout: CellLayout | None = None) -> GripperSpec:
    """The gripper of the cell that ``scenarios`` run in, before a user's settings.

    On the table it is the WSG-50 (:data:`~skelgrasp.types.WSG50`). Over the pick bin its
    fingers are as long as the walls are high, less :data:`TOTE_TIP_HEIGHT_M`: the palm
    then stays above the walls while the tips reach an object on the floor. With the
    WSG-50's 6 cm fingers the palm (15 cm along the closing axis) comes down inside the
    walls, so that an object whose centre lies within half the palm of a wall can only be
    closed on along that wall, and one in a corner not at all: in the ``bin`` scenario
    (seed 0) most rounds ended on such an object, and the ``oracle`` cleared 67 % of a
    ``pile`` (docs/sim.md, "The tote cell's gripper").

    Parameters
    ----------
    scenarios
        The scenarios of the run (:data:`~skelgrasp.sim.scenes.SCENARIOS`); any over the
        pick bin gives the tote cell's gripper.
    layout
        The cell (its walls' height); None: the default cell.

    Returns
    -------
    GripperSpec
        The gripper's sizes (metres) and force (newtons).
    """
    if not any(s in TOTE_SCENARIOS for s in scenarios):
        return WSG50
    walls_m = (layout or CellLayout()).pick_bin_wall_height_m
    return replace(WSG50, finger_length_m=round(walls_m - TOTE_TIP_HEIGHT_M, 6))


_GRIPPER_MASS_KG = 0.6
_SERVO_KP = 20000.0
_YAW_KP = 400.0
_FINGER_KP = 8000.0

_BASE_XML = """
<mujoco model="skelgrasp_cell">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" cone="elliptic" impratio="10" integrator="implicitfast"
          noslip_iterations="3"/>
  <visual>
    <global offwidth="{w}" offheight="{h}"/>
    <quality shadowsize="0" offsamples="0"/>
    <map znear="0.01" zfar="50"/>
  </visual>
  <default>
    <geom condim="4" friction="1 0.005 0.0001" solref="0.004 1"/>
  </default>
  <worldbody>
    <light pos="0 0 2.5" dir="0 0 -1" directional="true" castshadow="false"/>
    <geom name="floor" type="plane" pos="0 0 {floor_z}" size="6 6 0.1" rgba="0.3 0.3 0.3 1"/>
    <body name="table">
      <geom name="table" type="box" pos="0 0 -0.02" size="{tx} {ty} 0.02" rgba="0.72 0.6 0.45 1"/>
      <geom type="box" pos="0 0 {leg_z}" size="0.05 0.05 {leg_h}" rgba="0.4 0.3 0.2 1"/>
    </body>
    <body name="tote" pos="{tote_x} {tote_y} 0">
      <geom name="tote_bottom" type="box" pos="0 0 -0.01" size="{ti} {ti} 0.01"
            rgba="0.2 0.35 0.6 1"/>
      <geom type="box" pos="{tw} 0 {wz}" size="0.01 {ti} {wz}" rgba="0.2 0.35 0.6 1"/>
      <geom type="box" pos="-{tw} 0 {wz}" size="0.01 {ti} {wz}" rgba="0.2 0.35 0.6 1"/>
      <geom type="box" pos="0 {tw} {wz}" size="{ti} 0.01 {wz}" rgba="0.2 0.35 0.6 1"/>
      <geom type="box" pos="0 -{tw} {wz}" size="{ti} 0.01 {wz}" rgba="0.2 0.35 0.6 1"/>
    </body>
    <camera name="view" pos="{cam_pos}" xyaxes="{cam_xyaxes}"/>
    <body name="gripper" gravcomp="1">
      <joint name="gx" type="slide" axis="1 0 0" damping="400" armature="1"/>
      <joint name="gy" type="slide" axis="0 1 0" damping="400" armature="1"/>
      <joint name="gz" type="slide" axis="0 0 1" damping="400" armature="1"/>
      <joint name="gyaw" type="hinge" axis="0 0 1" damping="20" armature="0.1"/>
      <geom name="palm" type="box" pos="0 0 {palm_z}" size="{palm_x} {palm_y} 0.025"
            mass="{palm_mass}" rgba="0.25 0.25 0.28 1"/>
      <body name="finger_a" gravcomp="1">
        <joint name="finger_a" type="slide" axis="1 0 0" range="0 {half_open}" damping="60"
               armature="0.05"/>
        <geom name="finger_a" type="box" pos="{pad} 0 {fz}" size="{pad} {fy} {fz}" mass="0.05"
              friction="1.2 0.01 0.0002" rgba="0.8 0.8 0.82 1"/>
      </body>
      <body name="finger_b" gravcomp="1">
        <joint name="finger_b" type="slide" axis="-1 0 0" range="0 {half_open}" damping="60"
               armature="0.05"/>
        <geom name="finger_b" type="box" pos="-{pad} 0 {fz}" size="{pad} {fy} {fz}" mass="0.05"
              friction="1.2 0.01 0.0002" rgba="0.8 0.8 0.82 1"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="finger_a" body2="finger_b"/>
    <exclude body1="gripper" body2="finger_a"/>
    <exclude body1="gripper" body2="finger_b"/>
  </contact>
  <actuator>
    <position name="gx" joint="gx" kp="{kp}" forcerange="-300 300"/>
    <position name="gy" joint="gy" kp="{kp}" forcerange="-300 300"/>
    <position name="gz" joint="gz" kp="{kp}" forcerange="-300 300"/>
    <position name="gyaw" joint="gyaw" kp="{yaw_kp}" forcerange="-30 30"/>
    <position name="finger_a" joint="finger_a" kp="{finger_kp}" ctrlrange="-0.006 {half_open}"
              forcerange="-{force} {force}"/>
    <position name="finger_b" joint="finger_b" kp="{finger_kp}" ctrlrange="-0.006 {half_open}"
              forcerange="-{force} {force}"/>
  </actuator>
</mujoco>
"""


def _set_intrinsics(spec: mujoco.MjSpec, camera: CameraIntrinsics) -> None:
    """Give the view camera the pinhole intrinsics (pixels) of ``camera``."""
    cam = spec.camera("view")
    cam.resolution = [camera.width, camera.height]
    cam.focal_pixel = [camera.fx, camera.fy]
    # MuJoCo's principal point is an offset from the image centre, which in the pixel-centre
    # convention of skelgrasp.types lies at ((W - 1) / 2, (H - 1) / 2); measured: it shifts the
    # image the other way in both axes (tests/test_sim_camera.py checks it).
    cam.principal_pixel = [(camera.width - 1) / 2 - camera.cx, (camera.height - 1) / 2 - camera.cy]
    cam.sensor_size = [camera.width, camera.height]  # any non-zero size enables the intrinsics


def _add_object(spec: mujoco.MjSpec, index: int, obj: ObjectModel, pos: np.ndarray) -> None:
    body = spec.worldbody.add_body(name=f"obj{index}", pos=pos.tolist())
    body.add_freejoint(name=f"obj{index}")
    volume = sum(hull_volume(p.vertices) for p in obj.collision)
    density = obj.mass_kg / max(volume, 1e-9)
    for k, part in enumerate(obj.collision):
        mesh = spec.add_mesh(name=f"obj{index}_c{k}")
        mesh.uservert = part.vertices.astype(np.float32).ravel().tolist()
        body.add_geom(name=f"obj{index}_c{k}", type=mujoco.mjtGeom.mjGEOM_MESH,
                      meshname=mesh.name, density=density, group=3,
                      friction=[obj.friction, 0.005, 0.0001], rgba=[0, 0, 0, 0])
    for k, part in enumerate(obj.visual):
        mesh = spec.add_mesh(name=f"obj{index}_v{k}")
        mesh.uservert = part.vertices.astype(np.float32).ravel().tolist()
        mesh.userface = part.faces.astype(np.int32).ravel().tolist()
        body.add_geom(name=f"obj{index}_v{k}", type=mujoco.mjtGeom.mjGEOM_MESH,
                      meshname=mesh.name, contype=0, conaffinity=0, density=0, group=1,
                      rgba=list(obj.rgba))


@dataclass
class World:
    """A compiled cell: model, data and the ids the episode needs.

    Object ``i`` is body ``obj{i}`` with a free joint; :attr:`object_bodies` lists their body
    ids in order, so a segmentation id maps back to an object by position in that list.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    objects: tuple[ObjectModel, ...]
    layout: CellLayout
    gripper: GripperSpec
    camera: CameraIntrinsics
    pick_bin: bool = False
    """Whether the cell has the ``bin`` scenario's pick bin (body ``pick_bin``)."""

    def __post_init__(self) -> None:
        m = self.model
        self.object_bodies = [m.body(f"obj{i}").id for i in range(len(self.objects))]
        self._qpos_adr = [m.jnt_qposadr[m.body_jntadr[b]] for b in self.object_bodies]
        self._dof_adr = [m.jnt_dofadr[m.body_jntadr[b]] for b in self.object_bodies]
        self.arm_qpos = [m.jnt_qposadr[m.joint(n).id] for n in ("gx", "gy", "gz", "gyaw")]
        self.finger_qpos = [m.jnt_qposadr[m.joint(n).id] for n in ("finger_a", "finger_b")]
        self.finger_bodies = (m.body("finger_a").id, m.body("finger_b").id)
        self.gripper_bodies = {m.body("gripper").id, *self.finger_bodies}
        self.body_object = {b: i for i, b in enumerate(self.object_bodies)}

    # --------------------------------------------------------------------- object state
    def object_pose(self, i: int) -> tuple[np.ndarray, Quaternion]:
        """Position (``(3,)``, metres) and orientation ``(x, y, z, w)`` of object ``i``."""
        adr = self._qpos_adr[i]
        return self.data.qpos[adr:adr + 3].copy(), from_mujoco(self.data.qpos[adr + 3:adr + 7])

    def set_object_pose(self, i: int, pos: np.ndarray, quat: Sequence[float]) -> None:
        """Teleport object ``i`` at rest (velocities zeroed) to ``pos`` (``(3,)``, metres) and
        orientation ``quat`` (``(x, y, z, w)``).

        Parameters
        ----------
        i : int
            The object's index.
        pos : (3,) float array, metres
            Its position, world frame.
        quat : (4,) floats
            Its orientation ``(x, y, z, w)``.
        """
        adr, dof = self._qpos_adr[i], self._dof_adr[i]
        self.data.qpos[adr:adr + 3] = pos
        self.data.qpos[adr + 3:adr + 7] = to_mujoco(quat)
        self.data.qvel[dof:dof + 6] = 0.0

    def object_speed(self, i: int) -> float:
        """Linear speed of object ``i`` (m/s)."""
        dof = self._dof_adr[i]
        return float(np.linalg.norm(self.data.qvel[dof:dof + 3]))

    def park(self, i: int) -> None:
        """Move object ``i`` out of the cell for good (after it was placed in the tote)."""
        x, y = self.layout.parking_m
        pos = np.array([x + 0.35 * i, y, self.layout.floor_z_m + 0.15])
        self.set_object_pose(i, pos, (0.0, 0.0, 0.0, 1.0))

    def object_points(self, i: int) -> np.ndarray:
        """``(n, 3)`` world positions (m) of the vertices of object ``i``'s visual mesh (what the
        camera can see of it), as of the last physics step.

        Returns
        -------
        (n, 3) float array, metres
        """
        m, d = self.model, self.data
        out = []
        for k in range(len(self.objects[i].visual)):
            geom = m.geom(f"obj{i}_v{k}").id
            mesh = m.geom_dataid[geom]
            start, count = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
            local = m.mesh_vert[start:start + count]
            out.append(d.geom_xpos[geom] + local @ d.geom_xmat[geom].reshape(3, 3).T)
        return np.concatenate(out)

    def on_table(self, i: int) -> bool:
        """Whether object ``i`` rests on the table (whether the camera sees it or not)."""
        pos, _ = self.object_pose(i)
        hx, hy = self.layout.table_half_m
        return bool(abs(pos[0]) < hx and abs(pos[1]) < hy and -0.02 < pos[2] < 0.3)

    def in_tote(self, i: int) -> bool:
        """Whether object ``i`` lies inside the tote."""
        pos, _ = self.object_pose(i)
        tx, ty = self.layout.tote_m
        half = self.layout.tote_inner_half_m
        return bool(abs(pos[0] - tx) < half and abs(pos[1] - ty) < half
                    and pos[2] < self.layout.tote_wall_height_m)

    def in_pick_bin(self, i: int) -> bool:
        """Whether object ``i`` lies inside the pick bin's walls (below their top)."""
        pos, _ = self.object_pose(i)
        half = self.layout.pick_bin_inner_half_m
        return bool(self.pick_bin and abs(pos[0]) < half and abs(pos[1]) < half
                    and -0.02 < pos[2] < self.layout.pick_bin_wall_height_m)

    @property
    def pick_area_top_m(self) -> float:
        """Height of the highest fixed obstacle around the pick area (the bin's walls)."""
        return self.layout.pick_bin_wall_height_m if self.pick_bin else 0.0

    # ------------------------------------------------------------------------- gripper
    @property
    def tcp(self) -> np.ndarray:
        """Gripper tool centre point (x, y, z, yaw), metres and radians."""
        return self.data.qpos[self.arm_qpos].copy()

    @property
    def opening_m(self) -> float:
        """Distance between the finger pads (m)."""
        return float(self.data.qpos[self.finger_qpos].sum())

    def set_gripper(self, tcp: np.ndarray, opening_m: float) -> None:
        """Teleport the gripper (and its servo targets) to ``tcp`` with the given opening."""
        self.data.qpos[self.arm_qpos] = tcp
        self.data.qvel[[self.model.jnt_dofadr[self.model.joint(n).id]
                        for n in ("gx", "gy", "gz", "gyaw")]] = 0.0
        self.data.qpos[self.finger_qpos] = opening_m / 2
        self.data.ctrl[:4] = tcp
        self.data.ctrl[4:6] = opening_m / 2

    def contacts_with(self, bodies: set[int]) -> list[tuple[int, int, np.ndarray]]:
        """Active contacts touching ``bodies``: ``(body in bodies, other body, force)``, the
        contact force as a world-frame vector in newtons (its sign is not resolved).

        Returns
        -------
        list of (int, int, (3,) float array)
            Body ids and the force, newtons.
        """
        m, d = self.model, self.data
        found = []
        local = np.zeros(6)
        for k in range(d.ncon):
            c = d.contact[k]
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if b1 in bodies or b2 in bodies:
                mujoco.mj_contactForce(m, d, k, local)
                # The contact frame's rows are its normal and tangents in world coordinates.
                world = c.frame.reshape(3, 3).T @ local[:3]
                mine, other = (b1, b2) if b1 in bodies else (b2, b1)
                found.append((int(mine), int(other), world))
        return found

    def unstable(self) -> bool:
        """Whether the physics has blown up: non-finite state or absurd velocities."""
        d = self.data
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            return True
        for dof in self._dof_adr:
            linear, angular = d.qvel[dof:dof + 3], d.qvel[dof + 3:dof + 6]
            if np.abs(linear).max() > 20.0 or np.abs(angular).max() > 1e3:  # m/s, rad/s
                return True
        # MuJoCo resets a diverged state itself and only leaves a warning behind.
        bad = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
               mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)
        return any(d.warning[w].number > 0 for w in bad)


def _floats(values) -> str:
    """Numbers for the XML, each exactly as the double it is (and no negative zero)."""
    return " ".join(repr(float(v) + 0.0) for v in values)


def _add_pick_bin(spec: mujoco.MjSpec, layout: CellLayout) -> None:
    """Four walls standing on the table around the origin: the ``bin`` scenario's pick area.

    The table top is the bin's floor. Static (group 0): rendered, and the fingers collide
    with them; the camera's segmentation gives them -1 like the table.
    """
    body = spec.worldbody.add_body(name="pick_bin")
    inner, wall = layout.pick_bin_inner_half_m, layout.pick_bin_wall_m
    hz = layout.pick_bin_wall_height_m / 2
    centre, along = inner + wall / 2, inner + wall
    walls = ((centre, 0, wall / 2, along), (-centre, 0, wall / 2, along),
             (0, centre, along, wall / 2), (0, -centre, along, wall / 2))
    for k, (x, y, sx, sy) in enumerate(walls):
        body.add_geom(name=f"pick_bin_{k}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[x, y, hz],
                      size=[sx, sy, hz], rgba=[0.55, 0.3, 0.2, 1], condim=4,
                      friction=[1, 0.005, 0.0001], solref=[0.004, 1])


def build_world(
    objects: tuple[ObjectModel, ...] | list[ObjectModel],
    gripper: GripperSpec = WSG50,
    camera: CameraIntrinsics = KINECT_V1,
    layout: CellLayout | None = None,
    pick_bin: bool = False,
) -> World:
    """Compile a cell with ``objects`` (all parked until a scene places them).

    ``pick_bin`` adds the ``bin`` scenario's pick bin around the origin.

    The gripper's fingers are ``gripper.finger_thickness_m`` wide across the closing axis and
    ``gripper.finger_length_m`` long, open up to ``gripper.max_opening_m`` and close with at
    most ``gripper.grip_force_n`` per finger.

    Parameters
    ----------
    objects : sequence of ObjectModel
        The objects (metres, kilograms).
    gripper : GripperSpec
        The gripper's sizes (metres) and force (newtons).
    camera : CameraIntrinsics
        The cell's camera.
    layout : CellLayout, optional
        Where things are in the cell; None: the default cell.
    pick_bin : bool
        Add the ``bin`` scenario's pick bin.

    Returns
    -------
    World
    """
    layout = layout or CellLayout()
    R = layout.R_world_camera
    half_open = gripper.max_opening_m / 2
    leg_h = (-0.04 - layout.floor_z_m) / 2
    xml = _BASE_XML.format(
        w=camera.width, h=camera.height, floor_z=layout.floor_z_m,
        tx=layout.table_half_m[0], ty=layout.table_half_m[1],
        leg_z=-0.04 - leg_h, leg_h=leg_h,
        tote_x=layout.tote_m[0], tote_y=layout.tote_m[1],
        ti=layout.tote_inner_half_m, tw=layout.tote_inner_half_m + 0.01,
        wz=layout.tote_wall_height_m / 2, cam_pos=_floats(layout.camera_position_m),
        # MuJoCo's camera looks along its -z with image y up: x and -y of the OpenCV frame.
        cam_xyaxes=_floats([*R[:, 0], *-R[:, 1]]),
        palm_z=gripper.finger_length_m + 0.025, palm_x=gripper.palm_length_m / 2,
        palm_y=gripper.palm_width_m / 2,
        palm_mass=_GRIPPER_MASS_KG, half_open=half_open, pad=gripper.pad_thickness_m / 2,
        fy=gripper.finger_thickness_m / 2, fz=gripper.finger_length_m / 2,
        kp=_SERVO_KP, yaw_kp=_YAW_KP, finger_kp=_FINGER_KP, force=gripper.grip_force_n,
    )
    spec = mujoco.MjSpec.from_string(xml)
    _set_intrinsics(spec, camera)
    if pick_bin:
        _add_pick_bin(spec, layout)
    for i, obj in enumerate(objects):
        x, y = layout.parking_m
        _add_object(spec, i, obj, np.array([x + 0.35 * i, y, layout.floor_z_m + 0.15]))
    model = spec.compile()
    data = mujoco.MjData(model)
    world = World(model, data, tuple(objects), layout, gripper, camera, pick_bin)
    world.set_gripper(np.array([*layout.home_m, 0.0]), gripper.max_opening_m)
    mujoco.mj_forward(model, data)
    return world
