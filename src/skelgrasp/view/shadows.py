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

from skelgrasp.types import VIRTUAL_HEIGHT_M, CameraIntrinsics
from skelgrasp.view import _shadows

SHADOW_STEP_M = 0.01
"""The levels of the space hidden in a shadow are tried every this much: a ramp exact to a
centimetre, at a cost that grows with its levels."""


class ViewLens(NamedTuple):
    """The view's camera as the shadow kernel takes it (view cells; a tuple)."""

    block: int
    """View cells per side of a render cell."""
    half_block: float
    """From a render cell's first view cell to its centre, ``(block - 1) / 2``."""
    cx: float
    cy: float
    focal: float


class SensorLens(NamedTuple):
    """The depth camera as the shadow kernel takes it (pixels), and its sample step."""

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
        reached = top_m + 1e-9
        levels = np.arange(0.0, float(reached.max()) + SHADOW_STEP_M, SHADOW_STEP_M)
        return _shadows.shadow_top(
            (rows.astype(np.int64, copy=False), cols.astype(np.int64, copy=False)), reached,
            np.stack([levels, VIRTUAL_HEIGHT_M - levels, levels + SHADOW_STEP_M]), view, sensor,
            self.support_to_camera, self.z, self.tolerance_m)
