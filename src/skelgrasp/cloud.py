"""Depth image <-> organised point cloud in the camera frame (frames: :mod:`skelgrasp.types`)."""

from __future__ import annotations

import math

import numpy as np

from skelgrasp import _cloud
from skelgrasp.errors import InputError
from skelgrasp.masks import bounding_rect
from skelgrasp.medians import flagged_median
from skelgrasp.types import CameraIntrinsics


def valid_depth(depth: np.ndarray) -> np.ndarray:
    """``H x W`` bool: where depth holds a measurement (finite and positive)."""
    with np.errstate(invalid="ignore"):
        return np.isfinite(depth) & (depth > 0)


def organised_cloud(depth: np.ndarray, camera: CameraIntrinsics, *, stride: int = 1
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Back-project depth (metres) to the organised cloud, every ``stride``-th pixel.

    Returns ``points`` (``h x w x 3`` float64, metres, NaN where missing) and ``pixels``
    (``h x w x 2`` int, the ``(x, y)`` pixel of each point), with ``h = ceil(H / stride)``.

    Parameters
    ----------
    depth : (H, W) float array, metres
        The depth image; 0 or NaN where unknown.
    camera : CameraIntrinsics
        Its intrinsics (pixels).
    stride : int, pixels
        The sampling step in both directions.
    """
    return _cloud.organised_cloud(_depth_floats(depth), camera.fx, camera.fy, camera.cx,
                                  camera.cy, stride)


def _depth_floats(depth: np.ndarray) -> np.ndarray:
    """``depth`` as the kernels take it: float32 stays, anything else is float64."""
    return depth if depth.dtype in (np.float32, np.float64) else depth.astype(np.float64)


def pixel_to_point(x: float, y: float, z: float, camera: CameraIntrinsics) -> np.ndarray:
    """The camera-frame point (metres) seen at pixel ``(x, y)`` with depth ``z`` (metres).

    Parameters
    ----------
    x, y : float, pixels
        The pixel (column, row).
    z : float, metres
        Its depth along the optical axis.
    camera : CameraIntrinsics
        The image's camera.

    Returns
    -------
    (3,) float array, metres
        ``(x, y, z)`` in the camera frame.
    """
    return np.array([(x - camera.cx) * z / camera.fx, (y - camera.cy) * z / camera.fy, z])


def metres_to_pixels(length_m: float, z: float, camera: CameraIntrinsics) -> float:
    """How many pixels a length (metres) parallel to the image plane spans at depth ``z``.

    Parameters
    ----------
    length_m : float, metres
        The length.
    z : float, metres
        The depth it lies at.
    camera : CameraIntrinsics
        The image's camera (its mean focal length).

    Returns
    -------
    float, pixels
    """
    return length_m * 0.5 * (camera.fx + camera.fy) / z


def check_depth(depth: np.ndarray, camera: CameraIntrinsics | None, source: str = "depth"
                ) -> np.ndarray:
    """Return ``depth`` as float metres after checking what a detector can use.

    ``depth`` is ``H x W``, or ``H x W x 1`` (Dex-Net's layout; the trailing axis is dropped).
    Raises :class:`~skelgrasp.errors.InputError` naming ``source`` and the problem: not a
    2-D numeric array, a size that disagrees with the intrinsics (unless ``camera`` is
    None), values that look like another unit than metres (a median beyond
    :data:`MAX_PLAUSIBLE_DEPTH_M`; the message names the likely scale), or no valid depth at
    all. Any depth a camera can measure passes, a virtual one's too; the stricter tabletop
    test of frames read from files is :func:`check_tabletop_depth`.

    Parameters
    ----------
    depth : (H, W) or (H, W, 1) numeric array, metres
        The depth image; 0 or NaN where unknown.
    camera : CameraIntrinsics or None
        The camera whose size the image must have; None: any size.
    source : str
        The image's name in the error messages.

    Returns
    -------
    (H, W) float32 or float64 array, metres
        ``depth`` (float64 stays float64, anything else becomes float32); no copy where none
        is needed.
    """
    array = np.asarray(depth)
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[:, :, 0]
    if array.ndim != 2:
        raise InputError(f"{source}: depth must be a 2-D H x W array (or H x W x 1), got "
                         f"shape {array.shape}")
    if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        raise InputError(f"{source}: depth must be numeric, got dtype {array.dtype}")
    if camera is not None and array.shape != camera.shape:
        raise InputError(f"{source} is {array.shape[1]} x {array.shape[0]} pixels but the "
                         f"intrinsics are {camera.width} x {camera.height}")
    array = array.astype(np.float32 if array.dtype != np.float64 else np.float64, copy=False)
    # A sparse sample settles the unit and the presence of depth at a fraction of the cost.
    valid, far = _cloud.depth_counts(array, SAMPLE_STEP, MAX_PLAUSIBLE_DEPTH_M)
    if valid == 0 and not valid_depth(array).any():
        raise InputError(f"{source}: no valid depth (every pixel is 0 or NaN)")
    # The median exceeds the bound only when half the values do: most frames are settled
    # by one count, and only the others pay for the median the message names.
    if far < valid // 2:
        return array
    sample = array[::SAMPLE_STEP, ::SAMPLE_STEP]
    values = sample[valid_depth(sample)]
    with np.errstate(over="ignore"):  # two middle values near the float's top: inf, refused
        median = float(np.median(values)) if values.size else 0.0
    if median > MAX_PLAUSIBLE_DEPTH_M:
        scale = likely_depth_scale(median)
        unit = (f"{scale_name(scale)} (depth scale {scale:g}: {median / scale:.2f} m)"
                if scale is not None else "another unit")
        raise InputError(f"{source} has a median of {median:g}; depth looks like {unit}, "
                         f"expected metres")
    return array


SAMPLE_STEP = 4
""":func:`check_depth` reads every this many rows and columns."""


MAX_PLAUSIBLE_DEPTH_M = 20.0
"""Depth beyond this (metres) is taken for a unit error: no RGB-D camera sees that far."""

TABLETOP_DEPTH_RANGE_M = (0.1, 4.0)
"""The median depth of a tabletop frame read from a file lies in this range (metres);
outside it, the depth scale is wrong."""

LIKELY_DEPTH_RANGE_M = (0.3, 2.0)
"""Where a depth scale must bring the median to be suggested (metres)."""

COMMON_DEPTH_SCALES = (1.0, 100.0, 1000.0, 4000.0, 5000.0, 10000.0)
"""Units per metre that depth files use: metres, centimetres, millimetres (Kinect, most
data sets), 1/4000 m (RealSense D400 at 0.25 mm), 1/5000 m (TUM RGB-D), 1/10000 m
(RealSense SR300 recordings)."""

_TYPICAL_TABLETOP_M = 0.8


def scale_name(scale: float) -> str:
    """A depth scale (units per metre) in words: ``"millimetres"``, ``"1/10000 m"``, ..."""
    names = {1.0: "metres", 100.0: "centimetres", 1000.0: "millimetres"}
    return names.get(float(scale), f"1/{scale:g} m")


def likely_depth_scale(median_raw: float, scales: tuple[float, ...] = COMMON_DEPTH_SCALES
                       ) -> float | None:
    """The depth scale (units per metre) that most plausibly turns a raw median depth into a
    tabletop distance: among ``scales``, those that bring it into
    :data:`LIKELY_DEPTH_RANGE_M`, the one nearest 0.8 m (in ratio); ``None`` if none does.

    Returns
    -------
    float or None
        The scale (raw units per metre), one of ``scales``.
    """
    fits = [s for s in scales
            if LIKELY_DEPTH_RANGE_M[0] <= median_raw / s <= LIKELY_DEPTH_RANGE_M[1]]
    if not fits:
        return None
    return min(fits, key=lambda s: abs(np.log(median_raw / s / _TYPICAL_TABLETOP_M)))


def median_depth(depth_m: np.ndarray) -> float:
    """The median of the valid depth (metres), from every 4th pixel when that has any;
    NaN when there is no valid depth.

    Returns
    -------
    float, metres
    """
    sample = depth_m[::4, ::4]
    ok = valid_depth(sample)
    if not ok.any():
        sample = depth_m
        ok = valid_depth(sample)
    with np.errstate(over="ignore"):  # as in check_depth
        return float(np.median(sample[ok])) if ok.any() else float("nan")


def check_tabletop_depth(depth_m: np.ndarray, source: str, scale: float | None = None,
                         fix: str = "pass --depth-scale {scale:g}") -> None:
    """Raise :class:`~skelgrasp.errors.InputError` when the median of ``depth_m`` (metres)
    is implausible for a tabletop frame, outside :data:`TABLETOP_DEPTH_RANGE_M`.

    The check of frames read from files, where a wrong depth scale is the usual cause;
    :func:`check_depth` alone accepts any distance a camera could measure. ``scale`` is
    the scale the depth was read with (units per metre; ``None`` for a file in metres), and
    the message names the scale that would make the median plausible, followed by ``fix``
    (formatted with ``scale``, the suggested one).

    Parameters
    ----------
    depth_m : (H, W) float array, metres
        The depth as read; 0 or NaN where unknown.
    source : str
        The frame's name in the message.
    scale : float, optional
        The depth scale it was read with, raw units per metre.
    fix : str
        What the message suggests, ``{scale}`` formatted with the likely scale.
    """
    median = median_depth(depth_m)
    low, high = TABLETOP_DEPTH_RANGE_M
    if not math.isfinite(median) or low <= median <= high:
        return
    used = 1.0 if scale is None else float(scale)
    raw = median * used
    likely = likely_depth_scale(raw)
    shown = f"{median:.2f}" if median >= 0.095 else f"{median:.2g}"
    head = (f"{source}: median depth {shown} m is implausible for a tabletop "
            f"(expected {low:g} to {high:g} m)")
    if likely is None or likely == used:
        raise InputError(f"{head}; no common depth scale "
                         f"({', '.join(f'{s:g}' for s in COMMON_DEPTH_SCALES)}) brings it "
                         f"into {LIKELY_DEPTH_RANGE_M[0]:g} to {LIKELY_DEPTH_RANGE_M[1]:g} m")
    others = [s for s in COMMON_DEPTH_SCALES if s not in (likely, used)
              and LIKELY_DEPTH_RANGE_M[0] <= raw / s <= LIKELY_DEPTH_RANGE_M[1]]
    others.sort(key=lambda s: abs(math.log(raw / s / _TYPICAL_TABLETOP_M)))
    also = f" ({others[0]:g} would give {raw / others[0]:.2f} m)" if others else ""
    raise InputError(f"{head}; is the depth scale {likely:g} ({scale_name(likely)}), not "
                     f"{used:g}? {fix.format(scale=likely)}{also}")


def depth_at(depth: np.ndarray, centres_px: np.ndarray) -> np.ndarray:
    """The depth at the nearest pixel of each centre.

    Parameters
    ----------
    depth
        ``H x W`` metres (0 or NaN: missing).
    centres_px
        ``(n, 2)`` pixels, ``(x, y)``; one off the image takes the nearest border pixel.

    Returns
    -------
    ``(n,)`` float64 metres, NaN where missing.
    """
    # (np.minimum and np.maximum: np.clip costs several times more on a few centres.)
    xi = np.minimum(np.maximum(np.rint(centres_px[:, 0]).astype(int), 0), depth.shape[1] - 1)
    yi = np.minimum(np.maximum(np.rint(centres_px[:, 1]).astype(int), 0), depth.shape[0] - 1)
    z = depth[yi, xi].astype(float)
    return np.where(np.isfinite(z) & (z > 0), z, np.nan)


def median_depth_within(depth: np.ndarray, mask: np.ndarray, *, fallback_m: float) -> float:
    """The median valid depth (metres) of the ``H x W`` ``depth`` inside the ``H x W`` bool
    ``mask``, or ``fallback_m`` where it has none (:func:`median_depth` is the whole
    frame's).

    Parameters
    ----------
    depth : (H, W) float array, metres
        The depth image; 0 or NaN where unknown.
    mask : (H, W) bool array
        The region (not empty).
    fallback_m : float, metres
        The depth where the region has none.

    Returns
    -------
    float, metres
    """
    x, y, w, h = bounding_rect(mask)
    values = depth[y:y + h, x:x + w]
    median = flagged_median(values, mask[y:y + h, x:x + w] & valid_depth(values))
    return median if math.isfinite(median) else fallback_m
