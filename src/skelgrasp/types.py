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
  Quaternions are ``(x, y, z, w)`` with ``w >= 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Verdict = Literal[
    "valid",
    "centre_off_object",
    "object_too_wide",
    "finger_collision",
    "finger_depth_missing",
    "out_of_image",
]
"""Why a candidate rectangle was accepted or rejected by the final selection (step 4)."""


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
    its breadth. ``finger_length_m`` bounds how deep the fingers reach below the grasp
    point, ``grip_force_n`` is the closing force limit (used by the simulator).
    """

    max_opening_m: float = 0.10
    finger_thickness_m: float = 0.025
    finger_length_m: float = 0.06
    grip_force_n: float = 40.0

    def __post_init__(self) -> None:
        for name in ("max_opening_m", "finger_thickness_m", "finger_length_m", "grip_force_n"):
            if not getattr(self, name) > 0:
                raise ValueError(f"gripper {name} must be positive, got {getattr(self, name)}")


WSG50 = GripperSpec()
"""SCHUNK WSG-50: 10 cm maximum opening, 2.5 cm thick fingers (paper, Parameters v)."""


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

    @property
    def rotation(self) -> np.ndarray:
        """The 3 x 3 rotation matrix whose columns are the gripper's x, y, z in the camera frame."""
        x, y, z, w = self.orientation_xyzw
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )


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

    @property
    def valid(self) -> bool:
        return self.verdict == "valid"


@dataclass(frozen=True)
class Grasp:
    """The chosen grasp, as a rectangle in the image and as a pose in the camera frame."""

    rect: GraspRect
    pose: GraspPose
    object_index: int
    """Index into :attr:`Detection.objects` of the object this grasp is on."""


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
    candidates: tuple[Candidate, ...]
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

    @property
    def candidates(self) -> tuple[Candidate, ...]:
        """All candidates of all objects, object by object."""
        return tuple(c for o in self.objects for c in o.candidates)
