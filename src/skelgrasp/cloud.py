"""Depth image <-> organised point cloud in the camera frame (frames: :mod:`skelgrasp.types`)."""

from __future__ import annotations

import numpy as np

from skelgrasp.errors import InputError
from skelgrasp.types import CameraIntrinsics


def valid_depth(depth: np.ndarray) -> np.ndarray:
    """``H x W`` bool: where depth holds a measurement (finite and positive)."""
    with np.errstate(invalid="ignore"):
        return np.isfinite(depth) & (depth > 0)


def organised_cloud(depth: np.ndarray, camera: CameraIntrinsics, stride: int = 1
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Back-project depth (metres) to the organised cloud, every ``stride``-th pixel.

    Returns ``points`` (``h x w x 3`` float64, metres, NaN where missing) and ``pixels``
    (``h x w x 2`` int, the ``(x, y)`` pixel of each point), with ``h = ceil(H / stride)``.
    """
    sub = depth[::stride, ::stride].astype(np.float64)
    rows = np.arange(0, depth.shape[0], stride)
    cols = np.arange(0, depth.shape[1], stride)
    ok = valid_depth(sub)
    z = np.where(ok, sub, np.nan)
    x = (cols[None, :] - camera.cx) * z / camera.fx
    y = (rows[:, None] - camera.cy) * z / camera.fy
    pixels = np.stack(np.broadcast_arrays(cols[None, :], rows[:, None]), axis=-1)
    return np.stack([x, y, z], axis=-1), pixels


def pixel_to_point(x: float, y: float, z: float, camera: CameraIntrinsics) -> np.ndarray:
    """The camera-frame point (metres) seen at pixel ``(x, y)`` with depth ``z`` (metres)."""
    return np.array([(x - camera.cx) * z / camera.fx, (y - camera.cy) * z / camera.fy, z])


def metres_to_pixels(length_m: float, z: float, camera: CameraIntrinsics) -> float:
    """How many pixels a length (metres) parallel to the image plane spans at depth ``z``."""
    return length_m * 0.5 * (camera.fx + camera.fy) / z


def check_depth(depth: np.ndarray, camera: CameraIntrinsics | None, source: str = "depth"
                ) -> np.ndarray:
    """Return ``depth`` as float metres after checking what a detector can use.

    Raises :class:`~skelgrasp.errors.InputError` naming ``source`` and the problem: not a
    2-D numeric array, a size that disagrees with the intrinsics (unless ``camera`` is
    None), values that look like millimetres, or no valid depth at all.
    """
    array = np.asarray(depth)
    if array.ndim != 2:
        raise InputError(f"{source}: depth must be a 2-D H x W array, got shape {array.shape}")
    if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        raise InputError(f"{source}: depth must be numeric, got dtype {array.dtype}")
    if camera is not None and array.shape != camera.shape:
        raise InputError(f"{source} is {array.shape[1]} x {array.shape[0]} pixels but the "
                         f"intrinsics are {camera.width} x {camera.height}")
    array = array.astype(np.float32 if array.dtype != np.float64 else np.float64, copy=False)
    # A sparse sample settles the unit and the presence of depth at a fraction of the cost.
    sample = array[::4, ::4]
    ok = valid_depth(sample)
    if not ok.any() and not valid_depth(array).any():
        raise InputError(f"{source}: no valid depth (every pixel is 0 or NaN)")
    median = float(np.median(sample[ok])) if ok.any() else 0.0
    if median > MAX_PLAUSIBLE_DEPTH_M:
        raise InputError(f"{source} has a median of {median:g}; depth looks like "
                         "millimetres, expected metres")
    return array


MAX_PLAUSIBLE_DEPTH_M = 20.0
"""Depth beyond this (metres) is taken for a unit error: no RGB-D camera sees that far."""
