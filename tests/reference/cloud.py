""":mod:`skelgrasp.cloud`'s kernels in NumPy."""

import numpy as np

from skelgrasp.cloud import valid_depth
from skelgrasp.types import CameraIntrinsics


def organised_cloud(depth: np.ndarray, camera: CameraIntrinsics, *, stride: int = 1
                    ) -> tuple[np.ndarray, np.ndarray]:
    sub = depth[::stride, ::stride].astype(np.float64)
    rows = np.arange(0, depth.shape[0], stride)
    cols = np.arange(0, depth.shape[1], stride)
    z = np.where(valid_depth(sub), sub, np.nan)
    x = (cols[None, :] - camera.cx) * z / camera.fx
    y = (rows[:, None] - camera.cy) * z / camera.fy
    pixels = np.stack(np.broadcast_arrays(cols[None, :], rows[:, None]), axis=-1)
    return np.stack([x, y, z], axis=-1), pixels


def depth_counts(depth: np.ndarray, step: int, limit: float) -> tuple[int, int]:
    """How many depth values of every ``step``-th row and column hold a measurement, and
    how many of those exceed ``limit`` (in the depth's float type)."""
    sample = depth[::step, ::step]
    values = sample[valid_depth(sample)]
    return values.size, int(np.count_nonzero(values > depth.dtype.type(limit)))
