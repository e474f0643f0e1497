"""Shadows: the space the camera cannot see behind an object, up to its line of sight.

A cell the camera did not see, in an object's shadow, may hide anything up to the line of
sight: its top is the highest level (every :data:`SHADOW_STEP_M` from the support up) at
which a point above the cell lies behind something the camera saw, plus a step
(:meth:`Sightlines.top`). Behind an object that is a ramp from its top down to the support.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from skelgrasp import compiled
from skelgrasp.types import VIRTUAL_HEIGHT_M, CameraIntrinsics

SHADOW_STEP_M = 0.01
"""The levels of the space hidden in a shadow are tried every this much: a ramp exact to a
centimetre, at a cost that grows with its levels."""


class ViewLens(NamedTuple):
    """The view's camera as the shadow loops take it (view cells; a tuple, as the compiled
    loop takes it)."""

    block: int
    """View cells per side of a render cell."""
    half_block: float
    """From a render cell's first view cell to its centre, ``(block - 1) / 2``."""
    cx: float
    cy: float
    focal: float


class SensorLens(NamedTuple):
    """The depth camera as the shadow loops take it (pixels), and its sample step."""

    fx: float
    fy: float
    cx: float
    cy: float
    stride: int


@dataclasses.dataclass(frozen=True, eq=False)
class Sightlines:
    """What a shadow's top is judged from: the camera's samples and where the camera and
    the view lie."""

    z: np.ndarray
    """``h x w`` float32 sample depth, metres (NaN where missing)."""
    stride: int
    """The samples' pixel step."""
    camera: CameraIntrinsics
    """The depth camera."""
    support_to_camera: np.ndarray
    """``4 x 4`` float64, the support frame in the camera frame (metres)."""
    view_camera: CameraIntrinsics
    """The view's virtual camera (its pixels are the view's cells)."""
    block: int
    """View cells per side of a render cell."""
    tolerance_m: float
    """A sample this much nearer the camera than a point (metres) hides it."""

    def top(self, rows: np.ndarray, cols: np.ndarray, top_m: np.ndarray) -> np.ndarray:
        """Per render cell, the top of the space hidden from the camera there.

        Parameters
        ----------
        rows, cols
            ``(n,)`` int, the render cells.
        top_m
            ``(n,)`` float64, the highest level to try at each (metres above the support).

        Returns
        -------
        ``(n,)`` float64 metres: the highest of the cell's levels (every
        :data:`SHADOW_STEP_M` from the support up to ``top_m``) at which the camera saw
        something in front of the point, plus a step; 0 where none.
        """
        view = ViewLens(self.block, (self.block - 1) / 2, self.view_camera.cx,
                        self.view_camera.cy, self.view_camera.fx)
        camera = self.camera
        sensor = SensorLens(camera.fx, camera.fy, camera.cx, camera.cy, self.stride)
        if compiled.enabled():
            reached = top_m + 1e-9
            levels = np.arange(0.0, float(reached.max()) + SHADOW_STEP_M, SHADOW_STEP_M)
            return _shadow_top_loop((rows, cols), reached, levels, view, sensor,
                                    self.support_to_camera, self.z, self.tolerance_m)
        return _shadow_top((rows, cols), top_m, view, sensor, self.support_to_camera, self.z,
                           self.tolerance_m)


def _shadow_top(cells: tuple[np.ndarray, np.ndarray], top_m: np.ndarray, view: ViewLens,
                sensor: SensorLens, pose: np.ndarray, z: np.ndarray, tolerance_m: float
                ) -> np.ndarray:
    """:meth:`Sightlines.top` in NumPy: every cell asked at a level at once, the levels from
    the support up."""
    rows, cols = cells
    block, half_block, view_cx, view_cy, focal = view
    fx, fy, cx, cy, stride = sensor
    step_m = SHADOW_STEP_M
    rotation, shift = pose[:3, :3], pose[:3, 3]
    order = np.argsort(-top_m, kind="stable")  # the cells asked at a level: a prefix
    reached = top_m[order] + 1e-9
    # A cell's point at level L in the camera frame is linear in L: (V - L) q + L r_z + t.
    across = (cols[order] * block + half_block - view_cx) / focal
    down = -(rows[order] * block + half_block - view_cy) / focal
    # One contiguous row per camera axis (NumPy is slow on the columns of (n, 3)), and
    # each level's three coordinates in one operation.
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
            col = np.rint((fx * x / depth_m + cx) / stride)
            row = np.rint((fy * y / depth_m + cy) / stride)
            seen_px = ((depth_m > 0) & (col >= 0) & (col < z_cols) & (row >= 0)
                       & (row < z_rows))
            # Off the image the index is anything; it is clipped into the image and the
            # answer masked. NaN depth there: not blocked.
            at = (row * z_cols + col).astype(np.intp)
            blocked = seen_px & (z_flat.take(at, mode="clip") < depth_m - tolerance_m)
        highest[:asked][blocked] = level + step_m
    out = np.empty_like(highest)
    out[order] = highest
    return out


@compiled.kernel
def _shadow_top_loop(cells: tuple[np.ndarray, np.ndarray], reached: np.ndarray,
                     levels: np.ndarray, view: ViewLens, sensor: SensorLens,
                     pose: np.ndarray, z: np.ndarray, tolerance_m: float) -> np.ndarray:
    """:func:`_shadow_top` one cell at a time (:mod:`skelgrasp.compiled`): each cell's
    ``levels`` up to ``reached``, computed as the NumPy code does, from the top down to the
    first that is blocked (the highest, which the NumPy code keeps of all it tries)."""
    rows, cols = cells
    block, half_block, view_cx, view_cy, focal = view
    fx, fy, cx, cy, stride = sensor
    rotation, shift = pose[:3, :3], pose[:3, 3]
    z_rows, z_cols = z.shape
    highest = np.zeros(rows.shape[0])
    q = np.empty(3)
    # A power of two divides exactly as its reciprocal multiplies, at a fraction of the
    # cost (the sample step is 2 on a 640 x 480 frame, 4 on a 1280 x 720 one).
    halving = stride & (stride - 1) == 0
    inverse = 1.0 / stride
    # What a level adds to every cell's point, once per level.
    lifts = VIRTUAL_HEIGHT_M - levels
    offsets = np.empty((levels.shape[0], 3))
    for index in range(levels.shape[0]):
        for k in range(3):
            offsets[index, k] = levels[index] * rotation[k, 2] + shift[k]
    for i in range(rows.shape[0]):
        across = (cols[i] * block + half_block - view_cx) / focal
        down = -(rows[i] * block + half_block - view_cy) / focal
        for k in range(3):
            q[k] = across * rotation[k, 0] + down * rotation[k, 1]
        for index in range(levels.shape[0] - 1, -1, -1):
            level = levels[index]
            if not reached[i] >= level:
                continue
            lift = lifts[index]
            x = lift * q[0] + offsets[index, 0]
            y = lift * q[1] + offsets[index, 1]
            depth_m = lift * q[2] + offsets[index, 2]
            u, v = fx * x / depth_m + cx, fy * y / depth_m + cy
            if halving:
                col, row = np.rint(u * inverse), np.rint(v * inverse)
            else:
                col, row = np.rint(u / stride), np.rint(v / stride)
            if (depth_m > 0 and 0 <= col < z_cols and 0 <= row < z_rows
                    and z[int(row), int(col)] < depth_m - tolerance_m):
                highest[i] = level + SHADOW_STEP_M
                break
    return highest
