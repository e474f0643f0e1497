"""Frames from ROS ``sensor_msgs/Image`` and ``sensor_msgs/CameraInfo`` messages.

One decoder for every source of messages: rospy's (ROS 1 on the wire) and rosbags' (ROS 1
bags, ROS 2 sqlite3 and MCAP bags), whose objects differ only in spelling (``stamp.secs``
against ``stamp.sec``, ``K`` against ``k``, ``bytes`` against a uint8 array). Nothing here
imports ROS.

* **Depth**: ``16UC1`` (and ``mono16``) in millimetres, ``32FC1`` in metres (REP 118); 0 or
  NaN mark a missing measurement. The result is the same ``float32`` metres array a 16-bit
  millimetre PNG gives (:func:`skelgrasp.io.read_depth`), so a frame detects the same from a
  message as from a file.
* **Colour**: ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``mono8``, returned as RGB.
* **Intrinsics**: ``K`` of the ``CameraInfo`` (row-major 3 x 3), its ``width`` and
  ``height``; the image's size must agree with them.

Every problem raises :class:`~skelgrasp.errors.InputError` with one line naming the source,
the message's stamp and the problem.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from skelgrasp.cloud import check_depth
from skelgrasp.errors import InputError
from skelgrasp.io import Frame, fit_rgb
from skelgrasp.types import CameraIntrinsics

DEPTH_ENCODINGS: dict[str, tuple[str, float]] = {
    "16UC1": ("u2", 1000.0),
    "mono16": ("u2", 1000.0),
    "32FC1": ("f4", 1.0),
}
"""Depth encodings: numpy element type and units per metre."""

COLOUR_ENCODINGS: dict[str, tuple[int, list[int]]] = {
    "rgb8": (3, [0, 1, 2]),
    "bgr8": (3, [2, 1, 0]),
    "rgba8": (4, [0, 1, 2]),
    "bgra8": (4, [2, 1, 0]),
    "mono8": (1, [0, 0, 0]),
}
"""Colour encodings: channels per pixel and which of them are red, green and blue."""


def stamp_ns(msg: Any) -> int:
    """The message's ``header.stamp`` in nanoseconds (ROS 1 ``secs``/``nsecs`` or ROS 2
    ``sec``/``nanosec``).

    Returns
    -------
    int, nanoseconds
        ``sec * 10**9 + nanosec``.
    """
    stamp = msg.header.stamp
    sec = getattr(stamp, "sec", None)
    if sec is None:
        return int(stamp.secs) * 1_000_000_000 + int(stamp.nsecs)
    return int(sec) * 1_000_000_000 + int(stamp.nanosec)


def stamp_text(ns: int) -> str:
    """A stamp as ``seconds.nanoseconds`` (``1700000000.000000042``)."""
    return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def describe(msg: Any, source: str) -> str:
    """``source`` and the message's stamp, for error lines."""
    try:
        return f"{source} at {stamp_text(stamp_ns(msg))}"
    except (AttributeError, TypeError, ValueError):
        return source


def _intrinsics(info: Any, where: str) -> CameraIntrinsics:
    k = getattr(info, "k", None)
    if k is None:
        k = getattr(info, "K", None)
    try:
        values = [float(v) for v in k]  # type: ignore[union-attr]
        width, height = int(info.width), int(info.height)
    except (TypeError, ValueError, AttributeError):
        raise InputError(f"{where}: not a CameraInfo (no K, width and height)") from None
    if len(values) != 9 or not all(math.isfinite(v) for v in values):
        raise InputError(f"{where}: K must be 9 finite numbers, got {len(values)}")
    if width <= 0 or height <= 0:
        raise InputError(f"{where}: image size {width} x {height} is not positive (an "
                         f"uncalibrated camera)")
    fx, fy, cx, cy = values[0], values[4], values[2], values[5]
    if not (fx > 0 and fy > 0):
        raise InputError(f"{where}: focal lengths must be positive, got fx={fx:g}, "
                         f"fy={fy:g} (an uncalibrated camera has K all zero)")
    return CameraIntrinsics(width=width, height=height, fx=fx, fy=fy, cx=cx, cy=cy)


def _pixels(image: Any, where: str, itemsize: int, channels: int) -> np.ndarray:
    """The image's rows as an ``H x W x channels`` byte-exact view (padding dropped)."""
    try:
        height, width, step = int(image.height), int(image.width), int(image.step)
        data = image.data
    except (TypeError, ValueError, AttributeError):
        raise InputError(f"{where}: not an Image (no height, width, step and data)") from None
    if height <= 0 or width <= 0:
        raise InputError(f"{where}: image size {width} x {height} is not positive")
    row = width * channels * itemsize
    if step < row:
        raise InputError(f"{where}: step {step} is shorter than a row of {width} pixels "
                         f"({row} bytes)")
    buffer = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else (
        data.reshape(-1).view(np.uint8))
    if buffer.size < step * (height - 1) + row:
        raise InputError(f"{where}: {buffer.size} bytes of data for {width} x {height} "
                         f"pixels with step {step} (needs {step * height})")
    rows = np.lib.stride_tricks.as_strided(buffer, shape=(height, row), strides=(step, 1))
    return rows


def _encoding(image: Any, known: dict[str, Any], where: str, kind: str, expected: str) -> Any:
    """What ``known`` holds for the image's encoding; another encoding is bad input."""
    encoding = str(getattr(image, "encoding", ""))
    if encoding not in known:
        raise InputError(f"{where}: encoding {encoding!r} is not a {kind} encoding; expected "
                         f"{expected}")
    return known[encoding]


def _depth(image: Any, camera: CameraIntrinsics | None, where: str) -> np.ndarray:
    kind, per_metre = _encoding(image, DEPTH_ENCODINGS, where, "depth",
                                "16UC1 (millimetres) or 32FC1 (metres)")
    rows = _pixels(image, where, int(kind[1]), 1)
    if camera is not None and rows.shape != (camera.height, camera.width * int(kind[1])):
        raise InputError(f"{where} is {int(image.width)} x {int(image.height)} pixels but "
                         f"its CameraInfo says {camera.width} x {camera.height}")
    order = ">" if bool(getattr(image, "is_bigendian", 0)) else "<"
    values = np.ascontiguousarray(rows).view(order + kind)
    if kind == "u2":
        depth = values.astype(np.float32) / np.float32(per_metre)
    else:
        values = values.astype(np.float32)
        depth = np.where(np.isfinite(values) & (values > 0), values, np.float32(0))
    return check_depth(depth, camera, where)


def _rgb(image: Any, camera: CameraIntrinsics | None, where: str) -> np.ndarray:
    channels, order = _encoding(image, COLOUR_ENCODINGS, where, "colour",
                                f"one of {', '.join(COLOUR_ENCODINGS)}")
    rows = _pixels(image, where, 1, channels)
    pixels = rows.reshape(rows.shape[0], -1, channels)
    rgb = np.ascontiguousarray(pixels[:, :, order])
    return fit_rgb(rgb, camera.shape, where) if camera is not None else rgb


def frame_from_messages(depth: Any, info: Any, rgb: Any | None = None, *,
                        source: str) -> Frame:
    """A :class:`~skelgrasp.io.Frame` from a depth ``Image``, its ``CameraInfo`` and an
    optional colour ``Image``; ``source`` names it (and its stamp) in messages and results.

    Parameters
    ----------
    depth : sensor_msgs/Image
        ``16UC1`` (millimetres) or ``32FC1`` (metres), the CameraInfo's size.
    info : sensor_msgs/CameraInfo
        Its camera.
    rgb : sensor_msgs/Image, optional
        A colour image (``rgb8``, ``bgr8``...), scaled to the depth's size where it has its
        aspect ratio (:func:`~skelgrasp.io.images.fit_rgb`).
    source : str
        The frame's name in messages and results.

    Returns
    -------
    Frame
        Depth in metres (``(H, W)`` float32, 0 where unknown), the intrinsics (pixels), the
        colour image (``(H, W, 3)`` uint8, RGB order) or None, and ``source``.
    """
    camera = _intrinsics(info, f"{source}: camera_info")
    depth_m = _depth(depth, camera, f"{source}: depth")
    colour = _rgb(rgb, camera, f"{source}: rgb") if rgb is not None else None
    return Frame(depth_m=depth_m, intrinsics=camera, rgb=colour, source=source)
