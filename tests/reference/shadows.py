""":mod:`skelgrasp.view.shadows`' kernel in NumPy: every cell asked at a level at once, the
levels from the support up (the kernel goes down each cell's levels to the first that is
blocked, the highest, which this keeps of all it tries)."""

import numpy as np

from skelgrasp.types import VIRTUAL_HEIGHT_M
from skelgrasp.view.shadows import SHADOW_STEP_M, Sightlines


def top(sightlines: Sightlines, rows: np.ndarray, cols: np.ndarray, top_m: np.ndarray
        ) -> np.ndarray:
    block = sightlines.block
    half_block = (block - 1) / 2
    view, camera = sightlines.view_camera, sightlines.camera
    pose, z, stride = sightlines.support_to_camera, sightlines.z, sightlines.stride
    step_m = SHADOW_STEP_M
    rotation, shift = pose[:3, :3], pose[:3, 3]
    order = np.argsort(-top_m, kind="stable")  # the cells asked at a level: a prefix
    reached = top_m[order] + 1e-9
    across = (cols[order] * block + half_block - view.cx) / view.fx
    down = -(rows[order] * block + half_block - view.cy) / view.fx
    q = np.stack([across * rotation[k, 0] + down * rotation[k, 1] for k in range(3)])
    neg_reached = -reached  # ascending, for the prefix's length
    z_flat, (z_rows, z_cols) = z.ravel(), z.shape
    highest = np.zeros(rows.size)
    for level in np.arange(0.0, float(reached[0]) + step_m, step_m):
        asked = int(np.searchsorted(neg_reached, -level, side="right"))
        if asked == 0:
            break
        x, y, depth_m = ((VIRTUAL_HEIGHT_M - level) * q[:, :asked]
                         + (level * rotation[:, 2] + shift)[:, None])
        with np.errstate(invalid="ignore", divide="ignore"):
            col = np.rint((camera.fx * x / depth_m + camera.cx) / stride)
            row = np.rint((camera.fy * y / depth_m + camera.cy) / stride)
            seen_px = ((depth_m > 0) & (col >= 0) & (col < z_cols) & (row >= 0)
                       & (row < z_rows))
            # Off the image the index is anything; it is clipped into the image and the
            # answer masked. NaN depth there: not blocked.
            at = (row * z_cols + col).astype(np.intp)
            blocked = seen_px & (z_flat.take(at, mode="clip") < depth_m - sightlines.tolerance_m)
        highest[:asked][blocked] = level + step_m
    out = np.empty_like(highest)
    out[order] = highest
    return out
