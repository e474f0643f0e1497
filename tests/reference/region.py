""":mod:`skelgrasp.steps.region`'s kernels in NumPy."""

import numpy as np

from skelgrasp.cloud import valid_depth


def any_deep(inside: np.ndarray, depth: np.ndarray, floor: np.floating) -> bool:
    with np.errstate(invalid="ignore"):
        return bool((inside & valid_depth(depth) & (depth > floor)).any())


def near_surface(depth: np.ndarray, deepest: np.floating) -> tuple[np.ndarray, np.ndarray]:
    ok = valid_depth(depth)
    with np.errstate(invalid="ignore"):
        return ok, ok & (depth <= deepest)


def surface(smooth_z: np.ndarray, near: np.ndarray, step: np.float32) -> np.ndarray:
    jump = np.zeros(smooth_z.shape, dtype=bool)
    across = np.abs(np.diff(smooth_z, axis=1)) >= step
    down = np.abs(np.diff(smooth_z, axis=0)) >= step
    jump[:, 1:] |= across
    jump[:, :-1] |= across
    jump[1:, :] |= down
    jump[:-1, :] |= down
    return near & (smooth_z > 0) & ~jump
