"""The frame every reader returns: depth in metres, the camera, the colour."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skelgrasp.types import CameraIntrinsics

DEFAULT_DEPTH_SCALE = 1000.0
"""Units per metre of a depth PNG unless told otherwise: millimetres."""


@dataclass(frozen=True, eq=False)
class Frame:
    """One RGB-D frame read from files: depth in metres (``H x W`` float32, 0 = missing),
    the camera's intrinsics, the RGB image (``H x W x 3`` uint8, RGB order) if there is one,
    and ``source``, where it came from (for messages)."""

    depth_m: np.ndarray
    intrinsics: CameraIntrinsics
    rgb: np.ndarray | None
    source: str
