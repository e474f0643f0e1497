"""The camera samples the view is built from: which pixels, their depths and their rays.

A frame is read every few pixels (:func:`sampling`), so the view's cost follows the
workspace's size in metres, not the sensor's pixels. A sample's point is its depth times
its pixel's ray ``(x, y, 1)``: in any frame its coordinates are the depth times a
combination of the ray, plus a constant (:func:`support_coordinates`).
"""

from __future__ import annotations

import math

import numpy as np

from skelgrasp import compiled
from skelgrasp.medians import valid_median
from skelgrasp.types import CameraIntrinsics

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
    return (_samples_loop if compiled.enabled() else _samples)(depth, stride)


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
    return (_camera_points_loop if compiled.enabled() else _camera_points)(z, ok, ray_x, ray_y)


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
    return (_support_coordinates_loop if compiled.enabled() else _support_coordinates)(
        z, ray_x, ray_y, rotation, shift)


def _samples(depth: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Every ``stride``-th pixel's depth as float32 (NaN where missing) and where it holds
    a measurement."""
    z = depth[::stride, ::stride].astype(np.float32)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(z) & (z > 0)
    return np.where(ok, z, np.float32(np.nan)), ok


@compiled.kernel
def _samples_loop(depth: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_samples` one sample at a time (:mod:`skelgrasp.compiled`).

    The samples are read through a strided view by the loop's own indices, without a
    branch: the compiler vectorises that loop, not one indexing ``depth[r * stride, ...]``
    (an index it cannot prove non-negative is wrapped around first, sample by sample)."""
    sub = depth[::stride, ::stride]
    rows, cols = sub.shape
    z = np.empty((rows, cols), dtype=np.float32)
    ok = np.empty((rows, cols), dtype=np.bool_)
    nan = np.float32(np.nan)
    for r in range(rows):
        line, z_row, ok_row = sub[r], z[r], ok[r]
        for c in range(cols):
            value = np.float32(line[c])
            good = (value > 0) & (value < np.inf)  # neither NaN nor infinite, as isfinite
            z_row[c] = value if good else nan
            ok_row[c] = good
    return z, ok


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


def _camera_points(z: np.ndarray, ok: np.ndarray, ray_x: np.ndarray, ray_y: np.ndarray
                   ) -> np.ndarray:
    """The ``(n, 3)`` camera-frame points (float64, of float32 products) of the samples
    flagged ``ok``: depth ``z`` on the rays ``(ray_x, ray_y, 1)`` of their columns and rows."""
    x = np.broadcast_to(ray_x[None], z.shape)[ok] * z[ok]
    y = np.broadcast_to(ray_y[:, None], z.shape)[ok] * z[ok]
    return np.stack([x, y, z[ok]], axis=1).astype(np.float64)


@compiled.kernel
def _camera_points_loop(z: np.ndarray, ok: np.ndarray, ray_x: np.ndarray, ray_y: np.ndarray
                        ) -> np.ndarray:
    """:func:`_camera_points` one sample at a time (:mod:`skelgrasp.compiled`)."""
    out = np.empty((np.count_nonzero(ok), 3))
    k = 0
    for row in range(z.shape[0]):
        for col in range(z.shape[1]):
            if ok[row, col]:
                out[k, 0] = ray_x[col] * z[row, col]
                out[k, 1] = ray_y[row] * z[row, col]
                out[k, 2] = z[row, col]
                k += 1
    return out


def _support_coordinates(z: np.ndarray, ray_x: np.ndarray, ray_y: np.ndarray,
                         rotation: np.ndarray, shift: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The camera samples (depth ``z`` on the rays ``(ray_x, ray_y, 1)`` of their columns and
    rows) in the support's frame, ``x``, ``y`` and height: ``z`` times a combination of the
    ray, less the camera's position there (float32 ``rotation`` columns and ``shift``)."""
    return tuple(z * (rotation[0, k] * ray_x[None] + rotation[1, k] * ray_y[:, None]
                      + rotation[2, k]) - shift[k] for k in range(3))


@compiled.kernel
def _support_coordinates_loop(z: np.ndarray, ray_x: np.ndarray, ray_y: np.ndarray,
                              rotation: np.ndarray, shift: np.ndarray
                              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_support_coordinates` one sample at a time (:mod:`skelgrasp.compiled`)."""
    out = np.empty((3, z.shape[0], z.shape[1]), dtype=np.float32)
    for k in range(3):
        for row in range(z.shape[0]):
            for col in range(z.shape[1]):
                out[k, row, col] = z[row, col] * (rotation[0, k] * ray_x[col]
                                                  + rotation[1, k] * ray_y[row]
                                                  + rotation[2, k]) - shift[k]
    return out[0], out[1], out[2]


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
    spacing_m = _sparse_spacing_m(z, ray_x, ray_y, flags, normal, stride=stride,
                                  focal_px=focal_px)
    return int(round(spacing_m / resolution_m))


def _sparse_spacing_m(z: np.ndarray, ray_x: np.ndarray, ray_y: np.ndarray, flags: np.ndarray,
                      normal: np.ndarray, *, stride: int, focal_px: float) -> float:
    """The :data:`SPARSE_PERCENTILE` of the flagged samples' steps along the support
    (metres; :func:`sparse_spacing_cells`)."""
    if compiled.enabled():
        return float(_sparse_spacing_loop(z, ray_x.ravel(), ray_y.ravel(), flags, normal,
                                          np.float32(stride), np.float32(focal_px),
                                          np.true_divide(SPARSE_PERCENTILE, 100)))
    rows, cols = np.nonzero(flags)
    x, y = ray_x.ravel()[cols], ray_y.ravel()[rows]
    # (A ray grazing the support within 3 degrees would make the step unbounded.)
    facing = np.abs(normal[0] * x + normal[1] * y + normal[2])
    step_m = stride * z[rows, cols] * (x * x + y * y + 1) / (focal_px * np.maximum(facing, 0.05))
    return float(np.percentile(step_m, SPARSE_PERCENTILE))


@compiled.kernel
def _sparse_spacing_loop(z: np.ndarray, ray_x: np.ndarray, ray_y: np.ndarray,
                         flags: np.ndarray, normal: np.ndarray, stride: np.float32,
                         focal_px: np.float32, quantile: float) -> np.float32:
    """:func:`sparse_spacing_cells`'s percentile of the flagged samples' steps (float32,
    as the NumPy code computes them), one sample at a time (:mod:`skelgrasp.compiled`):
    by selection, interpolated as NumPy's linear method does."""
    steps = np.empty(z.size, dtype=np.float32)
    n = 0
    least, one = np.float32(0.05), np.float32(1.0)
    for r in range(z.shape[0]):
        y = ray_y[r]
        for c in range(z.shape[1]):
            if flags[r, c]:
                x = ray_x[c]
                facing = abs(normal[0] * x + normal[1] * y + normal[2])
                if facing < least:
                    facing = least
                steps[n] = stride * z[r, c] * (x * x + y * y + one) / (focal_px * facing)
                n += 1
    steps = steps[:n]
    for i in range(n):
        if np.isnan(steps[i]):
            return np.float32(np.nan)
    virtual = (n - 1) * quantile
    below = int(np.floor(virtual))
    if virtual >= n - 1:
        return np.max(steps)
    part = np.partition(steps, below + 1)
    upper = part[below + 1]
    lower = part[0]
    for i in range(1, below + 1):
        lower = max(lower, part[i])
    gamma = virtual - below
    diff = upper - lower
    if gamma >= 0.5:
        return upper - diff * np.float32(1.0 - gamma)
    return lower + diff * np.float32(gamma)
