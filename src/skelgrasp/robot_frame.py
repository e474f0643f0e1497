"""The robot's base frame: the camera's pose in it, and grasps mapped into it.

A camera pose file gives ``T_base_camera``, the pose of the camera frame (OpenCV convention,
:mod:`skelgrasp.types`) in the robot's base frame, so that ``p_base = R p_camera + t``. Two
forms, either as JSON or as plain text:

* **JSON**: ``{"matrix": [[4 numbers] x 4]}`` (the homogeneous 4 x 4 matrix, row by row), or
  ``{"position_m": [x, y, z], "orientation_xyzw": [x, y, z, w]}``; an optional
  ``"frame_id"`` names the base frame (default ``base_link``).
* **Text**: 16 numbers (the 4 x 4 matrix row by row, as ``numpy.savetxt`` writes it) or 7
  numbers ``x y z qx qy qz qw``, whitespace separated; the base frame is ``base_link``.

Lengths are metres. A matrix must be a rigid transform (orthonormal rotation, determinant
+1, last row ``0 0 0 1``, to 1e-6); a quaternion must be unit length to 1 % and is
normalised.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from skelgrasp.errors import InputError
from skelgrasp.transforms import compose, rotation_matrix
from skelgrasp.types import GraspPose

DEFAULT_BASE_FRAME = "base_link"
"""The base frame's name when a camera pose file does not give one (the ROS convention)."""

RIGID_TOLERANCE = 1e-6
QUATERNION_TOLERANCE = 0.01


@dataclass(frozen=True, eq=False)
class CameraPose:
    """``T_base_camera``: the camera frame's pose in the robot's base frame ``frame_id``."""

    matrix: np.ndarray
    """``4 x 4`` homogeneous transform, metres."""
    frame_id: str = DEFAULT_BASE_FRAME

    def grasp_in_base(self, pose: GraspPose) -> tuple[tuple[float, float, float],
                                                    tuple[float, float, float, float]]:
        """The grasp's pose in the base frame: the gripper frame's composed with the camera's.

        Parameters
        ----------
        pose : GraspPose
            The grasp in the camera frame.

        Returns
        -------
        position_m : (3,) float tuple, metres
            The gripper frame's origin in the base frame.
        orientation_xyzw : (4,) float tuple
            The gripper frame's orientation in the base frame, ``w >= 0``.
        """
        rotation = self.matrix[:3, :3]
        position = rotation @ np.asarray(pose.position_m, dtype=float) + self.matrix[:3, 3]
        return (tuple(float(v) for v in position),  # type: ignore[return-value]
                compose(rotation, pose.orientation_xyzw))


def camera_pose_from_xyz_quat(position_m: Any, orientation_xyzw: Any, frame_id: str,
                              source: str) -> CameraPose:
    """A :class:`CameraPose` from a position and a unit quaternion.

    Parameters
    ----------
    position_m : (3,) float sequence, metres
        The camera's origin in the base frame.
    orientation_xyzw : (4,) float sequence
        The camera frame's orientation in the base frame, unit length to 1 % (normalised).
    frame_id : str
        The base frame's name.
    source : str
        Where the numbers came from, for the error message.

    Returns
    -------
    CameraPose
        ``T_base_camera`` in metres; an :class:`InputError` where the numbers are not 3 and
        4 finite ones or the quaternion is not unit length.
    """
    xyz = _numbers(position_m, 3, f"{source}: position_m")
    quat = _numbers(orientation_xyzw, 4, f"{source}: orientation_xyzw")
    norm = float(np.linalg.norm(quat))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise InputError(f"{source}: orientation_xyzw must be a unit quaternion (x, y, z, w), "
                         f"its length is {norm:.4g}")
    matrix = np.eye(4)
    matrix[:3, :3] = rotation_matrix(quat / norm)
    matrix[:3, 3] = xyz
    return CameraPose(matrix=matrix, frame_id=frame_id)


def camera_pose_from_matrix(values: Any, frame_id: str, source: str) -> CameraPose:
    """A :class:`CameraPose` from a 4 x 4 rigid transform (nested rows or 16 numbers).

    Parameters
    ----------
    values : (4, 4) or (16,) float sequence, metres
        ``T_base_camera`` row by row; a rigid transform to 1e-6, or an :class:`InputError`.
    frame_id : str
        The base frame's name.
    source : str
        Where the numbers came from, for the error message.
    """
    matrix = _numbers(values, 16, f"{source}: matrix").reshape(4, 4)
    rotation = matrix[:3, :3]
    if not np.allclose(matrix[3], [0.0, 0.0, 0.0, 1.0], atol=RIGID_TOLERANCE, rtol=0):
        raise InputError(f"{source}: the matrix's last row must be 0 0 0 1, got "
                         f"{' '.join(f'{v:g}' for v in matrix[3])}")
    if (np.abs(rotation.T @ rotation - np.eye(3)).max() > RIGID_TOLERANCE
            or np.linalg.det(rotation) < 0):
        raise InputError(f"{source}: the matrix's upper-left 3 x 3 is not a rotation "
                         f"(orthonormal, determinant +1)")
    return CameraPose(matrix=matrix, frame_id=frame_id)


def read_camera_pose(path: str | Path) -> CameraPose:
    """Read a camera pose file (see the module docstring).

    Parameters
    ----------
    path : str or Path
        A JSON file, or a text file of 16 or 7 numbers.

    Returns
    -------
    CameraPose
        ``T_base_camera`` in metres; every problem is an :class:`InputError` naming the file.
    """
    path = Path(path)
    source = f"camera pose {path}"
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError(f"{source} not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{source} cannot be read: {err}") from None
    if path.suffix.lower() == ".json" or text.lstrip()[:1] in ("{", "["):
        return _from_json(text, source)
    try:
        values = [float(word) for word in text.split()]
    except ValueError:
        raise InputError(f"{source} is neither JSON nor whitespace-separated numbers "
                         f"(16 for a 4 x 4 matrix, 7 for x y z qx qy qz qw)") from None
    if len(values) == 16:
        return camera_pose_from_matrix(values, DEFAULT_BASE_FRAME, source)
    if len(values) == 7:
        return camera_pose_from_xyz_quat(values[:3], values[3:], DEFAULT_BASE_FRAME, source)
    raise InputError(f"{source} holds {len(values)} numbers; expected 16 (a 4 x 4 matrix) or "
                     f"7 (x y z qx qy qz qw)")


def _from_json(text: str, source: str) -> CameraPose:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError(f"{source} is not valid JSON: {err.msg} (line {err.lineno})"
                         ) from None
    if not isinstance(data, dict):
        raise InputError(f"{source} must hold a JSON object")
    frame_id = data.get("frame_id", DEFAULT_BASE_FRAME)
    if not isinstance(frame_id, str) or not frame_id:
        raise InputError(f"{source}: frame_id must be a non-empty string")
    unknown = sorted(set(data) - {"frame_id", "matrix", "position_m", "orientation_xyzw"})
    if unknown:
        raise InputError(f"{source}: unknown key(s) {', '.join(unknown)}; expected matrix, or "
                         f"position_m and orientation_xyzw, and optionally frame_id")
    if "matrix" in data:
        if "position_m" in data or "orientation_xyzw" in data:
            raise InputError(f"{source}: give matrix or position_m with orientation_xyzw, "
                             f"not both")
        return camera_pose_from_matrix(data["matrix"], frame_id, source)
    missing = [k for k in ("position_m", "orientation_xyzw") if k not in data]
    if missing:
        raise InputError(f"{source} lacks {' and '.join(missing)} (or give matrix)")
    return camera_pose_from_xyz_quat(data["position_m"], data["orientation_xyzw"], frame_id,
                                     source)


def _numbers(values: Any, count: int, what: str) -> np.ndarray:
    """``count`` finite numbers from a (nested) list, or an :class:`InputError`."""
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be {count} numbers") from None
    if array.size != count or (count == 16 and array.shape not in ((4, 4), (16,))):
        raise InputError(f"{what} must be {'a 4 x 4 matrix' if count == 16 else ''}"
                         f"{'' if count == 16 else f'{count} numbers'}, got shape "
                         f"{array.shape}")
    if not all(math.isfinite(v) for v in array.ravel()):
        raise InputError(f"{what} must be finite numbers")
    return array.ravel()
