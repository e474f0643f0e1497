"""The JSON records every output shares: one object per frame and one per grasp (the
command line's lines, the ROS node's and the bags' ``record`` fields)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from skelgrasp.robot_frame import CameraPose
from skelgrasp.types import Detection, Grasp

# The JSON's digits: 0.1 mm, 1e-4 rad, 1e-4 in the score, 0.01 px, unit vectors to 1e-6;
# well below what a depth sensor or a gripper resolves, so nothing a robot uses is lost.
M_DIGITS, RAD_DIGITS, SCORE_DIGITS, PX_DIGITS, UNIT_DIGITS, DEG_DIGITS = 4, 4, 4, 2, 6, 3


def _rounded(values: Iterable[float], digits: int) -> list[float]:
    return [round(float(v), digits) for v in values]


def detection_record(label: str, detection: Detection, timings_ms: dict[str, float], *,
                     camera_pose: CameraPose | None = None) -> dict[str, Any]:
    """The JSON object of one frame (the command line's output contract); with a camera
    pose each grasp has its pose in the robot's base frame too.

    Parameters
    ----------
    label : str
        The frame's name (its file, or a bag's ``BAG@stamp``).
    detection : Detection
        The detector's result on it.
    timings_ms : dict of str to float, milliseconds
        The per-step timings (:data:`~skelgrasp.clock.STEPS`).
    camera_pose : CameraPose, optional
        ``T_base_camera``: each grasp's pose in the robot's base frame too.

    Returns
    -------
    dict
        ``frame``, ``strategy``, ``grasp`` (the best, or None), ``grasps``, ``reason``,
        counts of ``candidates``, ``valid`` and ``objects``, the ``support`` plane (or None)
        and ``timings_ms``; lengths in metres, angles in radians or degrees as their keys say,
        rounded to the digits the output keeps.
    """
    grasps = [grasp_record(grasp, camera_pose=camera_pose) for grasp in detection.grasps]
    view = detection.view
    return {
        "frame": label,
        "strategy": detection.strategy,
        "grasp": grasps[0] if grasps else None,
        "grasps": grasps,
        "reason": detection.reason,
        "candidates": sum(len(o.candidates) for o in detection.objects),
        "valid": sum(o.candidates.valid_count for o in detection.objects),
        "objects": len(detection.objects),
        "support": None if view is None else {
            "normal": _rounded(view.support.normal, UNIT_DIGITS),
            "offset_m": round(view.support.offset_m, M_DIGITS),
            "tilt_deg": round(math.degrees(view.support.tilt_rad), DEG_DIGITS),
            "estimated": view.support_estimated,
            "source": view.support.source,
        },
        "timings_ms": {k: round(v, 4) for k, v in timings_ms.items()},
    }


def grasp_record(grasp: Grasp, *, camera_pose: CameraPose | None = None) -> dict[str, Any]:
    """The JSON object of one grasp (camera pixels and frame; and the robot's base frame
    with a camera pose).

    Returns
    -------
    dict
        The rectangle (``center_px``, ``angle_rad``, ``length_px``, ``width_px``), the pose
        (``position_m``, ``orientation_xyzw``, ``opening_m``, ``object_width_m``,
        ``finger_depth_m``), ``object_index`` and ``score``; ``view_center_px`` from the view,
        and with a camera pose ``position_base_m``, ``orientation_base_xyzw`` and
        ``base_frame``.
    """
    rect, pose = grasp.rect, grasp.pose
    record = {
        "center_px": _rounded(rect.center_px, PX_DIGITS),
        "angle_rad": round(rect.angle_rad, RAD_DIGITS),
        "length_px": round(rect.length_px, PX_DIGITS),
        "width_px": round(rect.width_px, PX_DIGITS),
        "position_m": _rounded(pose.position_m, M_DIGITS),
        "orientation_xyzw": _rounded(pose.orientation_xyzw, UNIT_DIGITS),
        "opening_m": round(pose.opening_m, M_DIGITS),
        "object_width_m": round(pose.object_width_m, M_DIGITS),
        "finger_depth_m": (None if pose.finger_depth_m is None  # the paper's grasp states none
                           else round(pose.finger_depth_m, M_DIGITS)),
        "object_index": grasp.object_index,
        "score": round(grasp.score, SCORE_DIGITS),
    }
    if grasp.view_rect is not None:
        record["view_center_px"] = _rounded(grasp.view_rect.center_px, PX_DIGITS)
    if camera_pose is not None:
        position, orientation = camera_pose.grasp_in_base(pose)
        record.update(position_base_m=_rounded(position, M_DIGITS),
                      orientation_base_xyzw=_rounded(orientation, UNIT_DIGITS),
                      base_frame=camera_pose.frame_id)
    return record
