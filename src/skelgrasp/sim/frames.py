"""Saved frames of a run: each attempt's colour, depth, planned fingers and the detector's
overlay, for looking at what the planner saw (``skelgrasp sim --save-frames``)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from skelgrasp.io import write_depth_png, write_intrinsics, write_rgb_png
from skelgrasp.sim.episode import FrameRecord, pose_to_world, project_px
from skelgrasp.sim.planner import Planner
from skelgrasp.sim.world import CellLayout
from skelgrasp.types import CameraIntrinsics, GripperSpec


def grasp_drawing(record: FrameRecord, layout: CellLayout, camera: CameraIntrinsics,
                  gripper: GripperSpec) -> np.ndarray:
    """The frame's RGB with the planned pads drawn (red) where they will close.

    Parameters
    ----------
    record : FrameRecord
        The frame and the planner's pose.
    layout : CellLayout
        The cell (the camera's pose, metres).
    camera : CameraIntrinsics
        The frame's camera.
    gripper : GripperSpec
        The pads' sizes (metres).

    Returns
    -------
    (H, W, 3) uint8 array
        A copy of the frame's RGB, drawn on where there is a pose.
    """
    picture = record.frame.rgb.copy()
    if record.pose is None:
        return picture
    point, yaw = pose_to_world(record.pose, layout.T_world_camera)
    closing = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    across = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    half_pad = gripper.pad_thickness_m / 2
    for side in (-1, 1):
        centre = point + side * closing * (record.pose.opening_m / 2 + half_pad)
        corners = [centre + a * closing * half_pad + b * across * gripper.finger_thickness_m / 2
                   for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        pixels = [project_px(c, layout.T_world_camera, camera) for c in corners]
        cv2.polylines(picture, [np.round(pixels).astype(np.int32)], True, (255, 0, 0), 2)
    return picture


def save_frame(stem: Path, record: FrameRecord, layout: CellLayout, camera: CameraIntrinsics,
               gripper: GripperSpec, planner: Planner) -> None:
    """``stem_rgb.png``, ``stem_depth.png`` (16-bit millimetres), ``stem_intrinsics.json``
    (so that ``skelgrasp detect --depth --intrinsics`` runs on it), ``stem_grasp.png`` (the
    planned pads) and, for a planner that keeps its ``last_detection`` (the built-in
    strategies), the detector's overlay of every step, ``stem_overlay.png``.

    Parameters
    ----------
    stem : Path
        The files' common prefix.
    record : FrameRecord
        The frame and the planner's pose.
    layout : CellLayout
        The cell (the camera's pose, metres).
    camera : CameraIntrinsics
        The frame's camera.
    gripper : GripperSpec
        The pads' sizes (metres).
    planner : Planner
        The planner, for its ``last_detection``.
    """
    stem.parent.mkdir(parents=True, exist_ok=True)
    frame = record.frame
    write_rgb_png(f"{stem}_rgb.png", frame.rgb)
    write_depth_png(f"{stem}_depth.png", frame.depth_m)
    write_intrinsics(f"{stem}_intrinsics.json", camera)
    write_rgb_png(f"{stem}_grasp.png", grasp_drawing(record, layout, camera, gripper))
    detection = getattr(planner, "last_detection", None)
    if detection is not None:
        from skelgrasp.viz import overlay

        write_rgb_png(f"{stem}_overlay.png", overlay(detection, frame.depth_m, frame.rgb))
