"""The camera samples the view is built from: which pixels, their depths and their rays.

A frame is read every few pixels (:func:`sampling`), so the view's cost follows the
workspace's size in metres, not the sensor's pixels. A sample's point is its depth times
its pixel's ray ``(x, y, 1)``: in any frame its coordinates are the depth times a
combination of the ray, plus a constant (:func:`support_coordinates`).
"""

from __future__ import annotations

import math

import numpy as np

from skelgrasp.masks import as_cells
from skelgrasp.medians import valid_median
from skelgrasp.types import CameraIntrinsics
from skelgrasp.view import _sampling

SUPPORT_STRIDE_PX = 8
"""Pixel step of the camera samples the support plane is fitted to."""


def samples(depth: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Every ``stride``-th pixel's depth and where it holds a measurement.

    Parameters
    ----------
    depth
        ``H x W`` depth, metres (0 or NaN missing).
    stride
        The pixel step along both axes.

    Returns
    -------
    z
        ``ceil(H / stride) x ceil(W / stride)`` float32 depth, metres (NaN where missing).
    ok
        The same shape, bool: where a sample holds a measurement.
    """
    return _sampling.samples(depth, stride)


def rays(camera: CameraIntrinsics, shape: tuple[int, int], stride: int
         ) -> tuple[np.ndarray, np.ndarray]:
    """The rays ``(x, y, 1)`` of the samples' columns and rows.

    Parameters
    ----------
    camera
        The frame's intrinsics (pixels).
    shape
        The frame's ``(H, W)``, pixels.
    stride
        The pixel step of the samples.

    Returns
    -------
    ray_x
        ``1 x W'`` float32, the ray's ``x`` per sample column (unitless: metres per metre of
        depth).
    ray_y
        ``H' x 1`` float32, the ray's ``y`` per sample row.
    """
    height, width = shape
    ray_x = ((np.arange(0, width, stride) - camera.cx) / camera.fx).astype(np.float32)
    ray_y = ((np.arange(0, height, stride) - camera.cy) / camera.fy).astype(np.float32)
    return ray_x[None], ray_y[:, None]


def camera_points(z: np.ndarray, ok: np.ndarray, ray_x: np.ndarray, ray_y: np.ndarray
                  ) -> np.ndarray:
    """The camera-frame points of the samples that hold a measurement.

    Parameters
    ----------
    z, ok
        ``h x w`` float32 depth (metres) and bool, where it holds a measurement.
    ray_x, ray_y
        ``(w,)`` and ``(h,)`` float32: the rays' ``x`` per column and ``y`` per row.

    Returns
    -------
    ``(n, 3)`` float64 camera-frame points (metres) of the ``ok`` samples, in row order.
    """
    return _sampling.camera_points(z, as_cells(ok), ray_x, ray_y)


def support_coordinates(z: np.ndarray, ray_x: np.ndarray, ray_y: np.ndarray,
                        rotation: np.ndarray, shift: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The samples in the support's frame.

    Parameters
    ----------
    z
        ``h x w`` float32 depth, metres (NaN where missing).
    ray_x, ray_y
        ``(w,)`` and ``(h,)`` float32: the rays' ``x`` per column and ``y`` per row.
    rotation
        ``3 x 3`` float32, the support frame's axes in the camera frame (columns).
    shift
        ``(3,)`` float32, the camera's position in the support frame, negated (metres).

    Returns
    -------
    ``x``, ``y`` and height above the support, each ``h x w`` float32 metres (NaN where
    ``z`` is).
    """
    return _sampling.support_coordinates(*(np.ascontiguousarray(a) for a in (
        z, ray_x, ray_y, rotation, shift)))


SAMPLE_BUDGET = 80_000
"""Camera samples the view is built from, at most (about): a 640 x 480 frame is read every
second pixel, a 1280 x 720 one every fourth, so the cost does not grow with the sensor."""


def sampling(depth: np.ndarray, camera: CameraIntrinsics, resolution_m: float
             ) -> tuple[int, int]:
    """The camera pixel step and the render block (view cells per side of a render cell).

    The step keeps the samples within :data:`SAMPLE_BUDGET`; the block is how many view cells
    a sample's footprint at the median depth covers (rounded, and 2 at least where it exceeds
    one cell), so that every render cell gets a sample on a surface facing the camera. The
    heights are rendered at ``block`` times the view's cell and repeated onto the view's cells.

    Parameters
    ----------
    depth
        ``H x W`` depth, metres (0 or NaN missing).
    camera
        Its intrinsics (pixels).
    resolution_m
        Size of a view cell on the support (metres).

    Returns
    -------
    ``(stride, block)``: pixels, and view cells (1 and 1 for a frame without depth).
    """
    height, width = depth.shape
    sample = depth[::8, ::8]
    count, median = valid_median(sample)
    if count == 0:
        return 1, 1
    valid = float(count / sample.size) * height * width
    stride = max(1, math.ceil(math.sqrt(valid / SAMPLE_BUDGET)))
    footprint_m = stride * median / (0.5 * (camera.fx + camera.fy))
    cells = footprint_m / resolution_m
    # Samples sparser than the cells rendered at block 1 would leave cells between them
    # without a sample: those render at 2 at least, closed over the gaps like any block.
    return stride, 1 if cells <= 1 else max(2, int(round(cells)))


SPARSE_PERCENTILE = 90
"""The closing of the object samples spans the spacing of this percentile of them."""


def sparse_spacing_cells(z: np.ndarray, ray_x: np.ndarray, ray_y: np.ndarray,
                          flags: np.ndarray, normal: np.ndarray, *, stride: int,
                          focal_px: float, resolution_m: float) -> int:
    """View cells between neighbouring flagged camera samples on the support where they lie
    sparsest (:data:`SPARSE_PERCENTILE`), rounded.

    A sample ``stride`` pixels from the next, at depth ``z`` along the ray ``r = (x, y, 1)``,
    lands at most ``stride z |r|^2 / (f |n . r|)`` farther along the support, ``n`` its normal
    (camera frame). The bound is exact along the slant on the optical axis and at most
    ``|r|^2`` too large off it (1.3 in a Kinect image's corners), so a camera straight down
    keeps its block.

    Parameters
    ----------
    z
        ``h x w`` float32 sample depth, metres.
    ray_x, ray_y
        ``1 x w`` and ``h x 1`` float32, the samples' rays (:func:`rays`).
    flags
        ``h x w`` bool, the samples measured (with depth there).
    normal
        ``(3,)`` float32, the support's normal in the camera frame.
    stride
        The samples' pixel step.
    focal_px
        The camera's focal length, pixels.
    resolution_m
        Size of a view cell (metres).

    Returns
    -------
    View cells.
    """
    spacing_m = _sampling.sparse_spacing(z, ray_x.ravel(), ray_y.ravel(), as_cells(flags),
                                         normal, np.float32(stride), np.float32(focal_px),
                                         np.true_divide(SPARSE_PERCENTILE, 100))
    return int(round(float(spacing_m) / resolution_m))
