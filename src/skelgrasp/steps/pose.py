"""From the chosen rectangle to a 6-DoF grasp pose in the camera frame (paper Sec. IV-B-i)."""

from __future__ import annotations

import math

import numpy as np

from skelgrasp.cloud import metres_to_pixels, pixel_to_point
from skelgrasp.types import CameraIntrinsics, GraspPose, GraspRect, GripperSpec


def grasp_pose(rect: GraspRect, surface_depth_m: float, camera: CameraIntrinsics,
               opening_m: float, object_width_px: float) -> GraspPose:
    """The rectangle's grasp as a pose in the camera frame (frames in :mod:`skelgrasp.types`).

    The registered cloud gives the 3D point under the rectangle's centre at
    ``surface_depth_m``; the gripper approaches along the optical axis (the paper always
    grasps vertically) and alpha is the rotation about that axis, so the orientation is a
    rotation by ``rect.angle_rad`` about the camera's z: quaternion (0, 0, sin a/2, cos a/2),
    with w > 0 because the angle lies in (-pi/2, pi/2].

    Parameters
    ----------
    rect : GraspRect
        The grasp's rectangle, image pixels and radians.
    surface_depth_m : float, metres
        The depth under the rectangle's centre.
    camera : CameraIntrinsics
        The image's camera.
    opening_m : float, metres
        The jaws' opening.
    object_width_px : float, pixels
        The object's width along the closing axis, in the image.

    Returns
    -------
    GraspPose
        Position (metres) and orientation (``xyzw``) in the camera frame, the opening and the
        object's width in metres (no finger depth: the paper's grasp states none).
    """
    x, y = rect.center_px
    position = pixel_to_point(x, y, surface_depth_m, camera)
    half = rect.angle_rad / 2
    width_m = object_width_px / metres_to_pixels(1.0, surface_depth_m, camera)
    return GraspPose(
        position_m=(float(position[0]), float(position[1]), float(position[2])),
        orientation_xyzw=(0.0, 0.0, math.sin(half), math.cos(half)),
        opening_m=opening_m,
        object_width_m=float(width_m),
    )


def finger_boxes(pose: GraspPose, gripper: GripperSpec, default_depth_m: float
                 ) -> list[tuple[np.ndarray, tuple[float, float, float]]]:
    """The two fingers of a grasp as boxes in the camera frame, ``(centre_m, size_m)`` each,
    the one on the closing axis' negative side first.

    The size is along the gripper's x (closing: the pad's thickness), y (the finger's
    thickness) and z (approach: its length); the boxes share the pose's orientation. Their
    inner faces are ``opening_m`` apart and their tips ``finger_depth_m`` below the grasp
    point along the approach (``default_depth_m`` for a pose that states no depth).

    Parameters
    ----------
    pose : GraspPose
        The grasp, camera frame.
    gripper : GripperSpec
        The fingers' sizes (metres).
    default_depth_m : float, metres
        The fingertips' depth below the grasp point where the pose states none.

    Returns
    -------
    list of (centre_m, size_m)
        Two boxes: ``(3,)`` float centres (metres, camera frame) and ``(x, y, z)`` sizes
        (metres, gripper frame).
    """
    depth_m = default_depth_m if pose.finger_depth_m is None else pose.finger_depth_m
    along = 0.5 * pose.opening_m + 0.5 * gripper.pad_thickness_m
    size = (gripper.pad_thickness_m, gripper.finger_thickness_m, gripper.finger_length_m)
    position, rotation = np.asarray(pose.position_m, dtype=float), pose.rotation
    return [(position + rotation @ np.array([side * along, 0.0,
                                             depth_m - 0.5 * gripper.finger_length_m]), size)
            for side in (-1.0, 1.0)]
