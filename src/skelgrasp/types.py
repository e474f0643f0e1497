"""The data that crosses module borders, and the one place where frames and units are defined.

Frames and units (used everywhere in skelgrasp):

* **Image frame.** Pixel ``(x, y)`` = (column, row), origin at the centre of the top-left
  pixel, x to the right, y down. Image-plane lengths are in pixels. Arrays are indexed
  ``[row, col]`` = ``[y, x]``.
* **Image angle.** ``angle_rad`` of a grasp is the direction of the *closing axis* (the line
  through both fingers) measured from the +x (column) axis toward the +y (row) axis, folded
  into ``(-pi/2, pi/2]`` because a two-finger grasp is symmetric under a half turn.
* **Camera frame.** Right-handed, OpenCV convention: origin at the optical centre, x right,
  y down, z forward along the optical axis (depth). Lengths in metres. A pixel ``(x, y)`` with
  depth ``z`` back-projects to ``((x - cx) z / fx, (y - cy) z / fy, z)``.
* **Depth.** An ``H x W`` float array of the z coordinate in metres (not the ray length);
  ``0`` or ``NaN`` marks a missing measurement.
* **Gripper frame** of a :class:`GraspPose`, expressed in the camera frame: origin at the
  grasp point on the object's surface under the rectangle's centre; +z is the approach
  direction (the camera's optical axis, i.e. pointing into the scene for a top-down view);
  +x is the closing direction, ``(cos angle, sin angle, 0)`` in the camera frame; +y = z x x.
  Quaternions are ``(x, y, z, w)`` with ``w >= 0`` (:mod:`skelgrasp.transforms`). In the
  ``support`` view (the default) the approach is the support's normal pointing into it
  (``-normal``), whatever the camera's tilt, and +x is the closing direction in the support
  plane; in the ``camera`` view (the paper's) the approach is the optical axis.
* **Support frame.** The surface the objects rest on (table, bin floor), estimated per frame
  or calibrated (:class:`SupportPlane`). Origin where the camera's optical axis meets the
  plane (the foot of the camera's perpendicular when the axis is nearly parallel to it),
  +z the plane's normal toward the camera ("up"), +x the camera's x axis projected onto the
  plane, +y = z x x. Heights are along +z, metres above the support.
* **View frame.** The virtual top-down image the detector's steps run on
  (:class:`TopDownView`): a pinhole camera ``VIRTUAL_HEIGHT_M`` above the support looking
  along ``-normal``, its x along the support's +x and its y along the support's -y (so that
  a camera already looking straight down sees its own axes), with a fixed metric
  resolution on the support plane. At that height it is orthographic to within
  height / ``VIRTUAL_HEIGHT_M`` (0.3 % for a 30 cm object).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Literal, get_args, overload

import numpy as np

from skelgrasp.transforms import rotation_matrix

Verdict = Literal[
    "valid",
    "centre_off_object",
    "object_too_wide",
    "finger_collision",
    "finger_depth_missing",
    "out_of_image",
    "palm_collision",
    "contact_slope",
    "contact_oblique",
]
"""Why a candidate rectangle was accepted or rejected by the final selection (step 4).
``contact_oblique``: a contact square in the closing axis's vertical plane but turned from
it in plan beyond the friction cone (a box's corner clipped); such grasps count only for an
object with no other (:mod:`skelgrasp.fit.fingers`)."""

VERDICTS: tuple[Verdict, ...] = get_args(Verdict)
"""The verdict names, in order: arrays of verdicts hold indices into this tuple."""


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the depth camera (pixels), for an image of ``width x height``."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size must be positive, got {self.width} x {self.height}")
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"intrinsic {name} must be finite, got {value}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``, the shape of the arrays this camera produces."""
        return (self.height, self.width)

    @property
    def matrix(self) -> np.ndarray:
        """The 3 x 3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


KINECT_V1 = CameraIntrinsics(width=640, height=480, fx=525.0, fy=525.0, cx=319.5, cy=239.5)
"""The Kinect v1 depth camera at 640 x 480 (the paper's sensor), commonly used intrinsics."""


@dataclass(frozen=True)
class GripperSpec:
    """A parallel-jaw gripper seen as the paper's rectangle (Jiang et al. 2011).

    ``max_opening_m`` is the rectangle's length (closing direction), ``finger_thickness_m``
    its breadth (each finger's width across the closing axis). ``finger_length_m`` bounds how
    deep the fingers reach below the grasp point, ``grip_force_n`` is the closing force
    limit (used by the simulator). Beyond the paper's rectangle: ``pad_thickness_m``, each
    pad's thickness along the closing axis, outside the opening; the palm, a box
    ``palm_length_m`` along the closing axis and ``palm_width_m`` across, whose underside is
    ``finger_length_m`` above the fingertips (the simulator builds its gripper from these).
    """

    max_opening_m: float = 0.10
    finger_thickness_m: float = 0.025
    finger_length_m: float = 0.06
    grip_force_n: float = 40.0
    pad_thickness_m: float = 0.008
    palm_length_m: float = 0.152
    palm_width_m: float = 0.07

    def __post_init__(self) -> None:
        for name in ("max_opening_m", "finger_thickness_m", "finger_length_m", "grip_force_n",
                     "pad_thickness_m", "palm_length_m", "palm_width_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"gripper {name} must be positive, got {getattr(self, name)}")
        if self.palm_length_m < self.max_opening_m + 2 * self.pad_thickness_m:
            raise ValueError(f"gripper palm_length_m ({self.palm_length_m}) must hold the open "
                             f"fingers: at least max_opening_m + 2 pad_thickness_m = "
                             f"{self.max_opening_m + 2 * self.pad_thickness_m:g}")


WSG50 = GripperSpec()
"""SCHUNK WSG-50: 10 cm maximum opening, 2.5 cm thick fingers (paper, Parameters v); pads
and palm as the simulator's WSG-50-like gripper has them."""


SupportSource = Literal["fitted", "stated", "calibration"]
"""Where a frame's support plane came from: ``fitted`` to the frame (the surface with
nothing behind it), ``stated`` by the user (``--support-plane``, ``[support] plane``), or
from the cell's ``calibration`` (the camera's pose and the table's height in the robot's
base frame, ``[support] height_base_m``)."""

SUPPORT_SOURCES: tuple[SupportSource, ...] = get_args(SupportSource)


@dataclass(frozen=True)
class SupportPlane:
    """The plane the objects rest on, in the camera frame: points ``p`` with ``n . p + d = 0``.

    ``normal`` is unit length and points toward the camera ("up"), so ``height_m(p) = n . p +
    d`` is the height above the support and ``offset_m = d`` is the camera's own height
    above it (positive).
    """

    normal: tuple[float, float, float]
    offset_m: float
    source: SupportSource = "stated"

    def __post_init__(self) -> None:
        if self.source not in SUPPORT_SOURCES:
            raise ValueError(f"support source must be one of {', '.join(SUPPORT_SOURCES)}, "
                             f"got {self.source!r}")
        n = np.asarray(self.normal, dtype=float)
        if n.shape != (3,) or not np.isfinite(n).all() or not math.isfinite(self.offset_m):
            raise ValueError(f"support plane must be 3 finite normal components and a finite "
                             f"offset, got {self.normal}, {self.offset_m}")
        if abs(float(np.linalg.norm(n)) - 1.0) > 1e-6:
            raise ValueError(f"support normal must be unit length, got |n| = "
                             f"{float(np.linalg.norm(n)):.6f}")
        if self.offset_m <= 0:
            raise ValueError("support plane must lie in front of the camera with its normal "
                             f"toward it (offset_m > 0), got offset_m = {self.offset_m}")

    @classmethod
    def from_coefficients(cls, a: float, b: float, c: float, d: float,
                          source: SupportSource = "stated") -> SupportPlane:
        """The plane ``a x + b y + c z + d = 0`` (camera frame, metres), scaled and oriented.

        Parameters
        ----------
        a, b, c : float
            The plane's normal, camera frame, any scale (not all zero).
        d : float
            Its constant term, metres times the normal's scale.
        source : {"fitted", "stated", "calibration"}
            Where the plane came from (:data:`SUPPORT_SOURCES`).

        Returns
        -------
        SupportPlane
            The same plane with a unit normal, turned so that ``offset_m`` > 0 (the normal toward
            the camera); a plane through the camera is a :class:`ValueError`.
        """
        n = np.array([a, b, c], dtype=float)
        norm = float(np.linalg.norm(n))
        if not norm > 0 or not math.isfinite(norm):
            raise ValueError(f"support plane coefficients {a, b, c, d} have no normal")
        n, d = n / norm, float(d) / norm
        if d < 0:
            n, d = -n, -d
        return cls(normal=(float(n[0]), float(n[1]), float(n[2])), offset_m=d, source=source)

    def height_m(self, points: np.ndarray) -> np.ndarray:
        """Height above the plane (metres) of ``(..., 3)`` camera-frame points."""
        return np.asarray(points) @ np.asarray(self.normal) + self.offset_m

    def frame(self) -> np.ndarray:
        """``4 x 4`` pose of the support frame in the camera frame (see the module docstring)."""
        n = np.asarray(self.normal)
        axis = np.array([0.0, 0.0, 1.0])
        along = float(axis @ n)
        # The optical axis meets the plane at t axis with n . (t axis) + d = 0; for an axis
        # (nearly) parallel to the plane, the foot of the perpendicular stands in.
        if along < -0.05:
            origin = axis * (-self.offset_m / along)
        else:
            origin = -self.offset_m * n
        x = np.array([1.0, 0.0, 0.0]) - n[0] * n
        if np.linalg.norm(x) < 1e-6:
            x = np.array([0.0, 1.0, 0.0]) - n[1] * n
        x /= np.linalg.norm(x)
        pose = np.eye(4)
        # n x x written out: np.cross costs as much as the rest of the frame.
        y = np.array([n[1] * x[2] - n[2] * x[1], n[2] * x[0] - n[0] * x[2],
                      n[0] * x[1] - n[1] * x[0]])
        pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, n, origin
        return pose

    @property
    def tilt_rad(self) -> float:
        """Angle between the camera's optical axis and the support's downward normal."""
        return math.acos(max(-1.0, min(1.0, -float(self.normal[2]))))


VIRTUAL_HEIGHT_M = 100.0
"""Height of the virtual top-down camera above the support (metres): far enough that its view
is orthographic to 0.3 % for a 30 cm object, near enough that float32 depth resolves 10 um."""


@dataclass(frozen=True, eq=False)
class TopDownView:
    """The scene as a virtual camera straight above the support sees it (the view frame).

    The paper's steps run on ``depth_m`` with ``camera``; ``height_m`` is the same data as
    heights above the support (NaN where nothing was seen). ``objects`` marks the cells that
    may belong to an object in the workspace (above the support, inside the workspace, not
    an intruder from the image border); everything else seen (walls, rims, arms) still
    blocks fingers. ``filled`` marks cells that no camera pixel saw (occlusion shadows and
    dropouts inside the support area), filled with the lowest height around them;
    ``shadowed`` those of them filled as occlusion shadows, with the top of the space the
    camera cannot see there (:mod:`skelgrasp.view`). ``support_to_camera`` is the ``4 x 4``
    pose of the support frame in the camera frame.
    """

    depth_m: np.ndarray
    height_m: np.ndarray
    camera: CameraIntrinsics
    resolution_m: float
    support: SupportPlane
    support_to_camera: np.ndarray
    objects: np.ndarray
    workspace: np.ndarray
    filled: np.ndarray
    shadowed: np.ndarray
    origin_m: tuple[float, float]
    """Support-frame ``(x, y)`` of the view's pixel ``(0, 0)``."""
    support_estimated: bool
    """Whether ``support`` was estimated from this frame (False: calibrated)."""
    object_height_m: float
    """This frame's least height of an object above the support (the configured one, or
    more where the support's heights are noisier; :func:`skelgrasp.view.object_height`)."""
    support_spread_m: float = 0.0
    """The support's own height spread in this frame (the sensor's noise there, a robust
    standard deviation; :func:`skelgrasp.view.support_spread`)."""
    cut_off: np.ndarray | None = None
    """Inside a tote whose pile runs on past the image's border: the view's cells where it
    does (bool). An object there is cut off by the camera's view and cannot be judged
    whole. None outside a tote (there the view's edge already parts what crosses it)."""
    sparse: np.ndarray | None = None
    """The filled cells a sparse surface covers (bool; :mod:`skelgrasp.view.sparse`): object
    between a dark or shiny object's few samples, but not seen, so a finger's contact there
    is not either. None: none."""

    def view_to_camera(self, points_view: np.ndarray) -> np.ndarray:
        """Camera-frame points of ``(..., 3)`` view-frame points (metres)."""
        return support_points_to_camera(self.view_to_support(points_view),
                                        self.support_to_camera)

    def view_to_support(self, points_view: np.ndarray) -> np.ndarray:
        """Support-frame points of ``(..., 3)`` view-frame points (metres)."""
        p = np.asarray(points_view, dtype=float)
        return np.stack([p[..., 0], -p[..., 1], VIRTUAL_HEIGHT_M - p[..., 2]], axis=-1)


def support_points_to_camera(points: np.ndarray, support_to_camera: np.ndarray) -> np.ndarray:
    """Camera-frame points of ``(..., 3)`` support-frame points (metres)."""
    return np.asarray(points) @ support_to_camera[:3, :3].T + support_to_camera[:3, 3]


@dataclass(frozen=True)
class GraspRect:
    """A grasp as the paper's oriented rectangle in the image (pixels, radians).

    ``length_px`` runs along the closing axis (max opening), ``width_px`` is the finger
    thickness. ``angle_rad`` follows the image-angle convention of this module.
    """

    center_px: tuple[float, float]
    angle_rad: float
    length_px: float
    width_px: float

    def corners(self) -> np.ndarray:
        """The 4 corners as a ``(4, 2)`` array of ``(x, y)`` pixels, in drawing order."""
        c, s = math.cos(self.angle_rad), math.sin(self.angle_rad)
        axis = np.array([c, s]) * (self.length_px / 2)
        across = np.array([-s, c]) * (self.width_px / 2)
        centre = np.asarray(self.center_px, dtype=float)
        return np.stack(
            [centre - axis - across, centre + axis - across, centre + axis + across,
             centre - axis + across]
        )


@dataclass(frozen=True)
class GraspPose:
    """A grasp as a 6-DoF pose in the camera frame (see the module docstring for the frame).

    ``position_m`` lies on the object's surface under the rectangle's centre,
    ``orientation_xyzw`` rotates the camera frame onto the gripper frame, ``opening_m`` is
    the opening to pre-shape before descending and ``object_width_m`` the measured width
    of the object between the fingers.
    """

    position_m: tuple[float, float, float]
    orientation_xyzw: tuple[float, float, float, float]
    opening_m: float
    object_width_m: float
    finger_depth_m: float | None = None
    """How far below ``position_m``, along the approach, the fingertips go; None: the
    paper's grasp, which states no depth (its check was th below the object's top)."""

    @property
    def rotation(self) -> np.ndarray:
        """The 3 x 3 rotation matrix whose columns are the gripper's x, y, z in the camera frame."""
        return rotation_matrix(self.orientation_xyzw)


@dataclass(frozen=True)
class Candidate:
    """One grasp rectangle proposed by a strategy, with the final-selection verdict."""

    rect: GraspRect
    verdict: Verdict
    reference_depth_m: float
    """Depth of the object's top surface under the rectangle, the reference of the depth test
    (metres; NaN when the centre is off the object)."""
    object_width_px: float
    """Length of the object part between the finger parts, along the closing axis."""
    score: float = 0.0
    """The selection's score, higher first within one object (:mod:`skelgrasp.fit.fingers`;
    the ``paper`` preset: nearness to the centroid)."""
    opening_m: float | None = None
    """The pre-shaped opening (None: the paper's full stroke)."""
    finger_depth_m: float | None = None
    """How far below the object's top (``reference_depth_m``) the fingertips go (None: the
    paper's, which states none)."""

    @property
    def valid(self) -> bool:
        return self.verdict == "valid"


@dataclass(frozen=True, eq=False)
class Candidates(Sequence[Candidate]):
    """One object's candidates in the selection's order, as arrays (length ``n``): each
    :class:`Candidate` record is made when it is read, since an object can have thousands
    and a grasp needs the first few. Equal to any sequence of the same records."""

    rects: np.ndarray
    """``(n, 5)`` float: centre x, centre y (pixels), angle (radians), length, width."""
    verdicts: np.ndarray
    """``(n,)`` int: index into the :data:`Verdict` names."""
    reference_depth_m: np.ndarray
    object_width_px: np.ndarray
    score: np.ndarray
    opening_m: np.ndarray
    """NaN where there is none (:attr:`Candidate.opening_m` None)."""
    finger_depth_m: np.ndarray
    """Likewise."""

    def __len__(self) -> int:
        return len(self.verdicts)

    @overload
    def __getitem__(self, index: int) -> Candidate: ...

    @overload
    def __getitem__(self, index: slice) -> tuple[Candidate, ...]: ...

    def __getitem__(self, index: int | slice) -> Candidate | tuple[Candidate, ...]:
        if isinstance(index, slice):
            return tuple(self[k] for k in range(*index.indices(len(self))))
        k = range(len(self))[index]  # negative indices, and IndexError beyond the end

        def optional(value: float) -> float | None:
            return value if math.isfinite(value) else None

        x, y, angle, length, width = (float(v) for v in self.rects[k])
        return Candidate(rect=GraspRect(center_px=(x, y), angle_rad=angle, length_px=length,
                                        width_px=width),
                         verdict=VERDICTS[int(self.verdicts[k])],
                         reference_depth_m=float(self.reference_depth_m[k]),
                         object_width_px=float(self.object_width_px[k]),
                         score=float(self.score[k]),
                         opening_m=optional(float(self.opening_m[k])),
                         finger_depth_m=optional(float(self.finger_depth_m[k])))

    def __iter__(self) -> Iterator[Candidate]:
        return (self[k] for k in range(len(self)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Sequence) or len(other) != len(self):
            return NotImplemented if not isinstance(other, Sequence) else False
        return all(a == b for a, b in zip(self, other, strict=True))

    __hash__ = None  # type: ignore[assignment]

    @property
    def valid_count(self) -> int:
        """How many are valid, without making the records."""
        return int(np.count_nonzero(self.verdicts == VERDICTS.index("valid")))


@dataclass(frozen=True)
class Grasp:
    """The chosen grasp, as a rectangle in the image and as a pose in the camera frame."""

    rect: GraspRect
    """The grasp in the camera image (pixels): in the ``support`` view, the jaws' line at the
    grasp point projected into the camera, the breadth the finger's thickness there."""
    pose: GraspPose
    object_index: int
    """Index into :attr:`Detection.objects` of the object this grasp is on."""
    view_rect: GraspRect | None = None
    """The same grasp in the view's pixels (:attr:`Detection.view`), None in the camera view."""
    score: float = 0.0
    """Its candidate's score (:attr:`Candidate.score`)."""


@dataclass(frozen=True)
class ObjectRegion:
    """Everything the pipeline found for one object (one closed contour), steps 1b to 4."""

    loop_px: np.ndarray
    """``(n, 2)`` int pixels ``(x, y)`` of the closed contour, in walk order."""
    mask: np.ndarray
    """``H x W`` bool object region in the image plane."""
    centroid_px: tuple[float, float]
    """Mean ``(x, y)`` of the mask's pixels."""
    skeleton: np.ndarray
    """``H x W`` bool skeleton of the mask."""
    candidates: Candidates
    """Every rectangle the strategy proposed, in the order the selection ranked them."""
    best: int | None
    """Index into ``candidates`` of the chosen rectangle, or ``None`` when none is valid."""


@dataclass(frozen=True)
class Detection:
    """The result of one call of the detector on one frame.

    ``grasp is None`` is a normal outcome (nothing graspable); ``reason`` then says why
    (``"no boundary points"``, ``"no closed contour"``, ``"no valid grasp"``, ...).
    """

    strategy: str
    grasp: Grasp | None
    reason: str
    objects: tuple[ObjectRegion, ...]
    boundary_px: np.ndarray
    """``(n, 2)`` int pixels ``(x, y)`` of the boundary points of step 1a."""
    timings_ms: dict[str, float] = field(default_factory=dict)
    """Wall time of each step in milliseconds, plus ``"total"``."""
    grasps: tuple[Grasp, ...] = ()
    """The ``config.top_k`` best grasps, best first (``grasps[0] is grasp``): highest object
    first, then by score within an object."""
    view: TopDownView | None = None
    """The virtual top-down view the steps ran on (``support`` view): then ``objects``,
    their candidates and ``boundary_px`` are in the view's pixels, and only
    :attr:`Grasp.rect` and :attr:`Grasp.pose` are in the camera's. None in the ``camera``
    view, where everything is in the camera image."""

    @property
    def candidates(self) -> tuple[Candidate, ...]:
        """All candidates of all objects, object by object."""
        return tuple(c for o in self.objects for c in o.candidates)
