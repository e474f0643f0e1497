"""Depth and colour images from and to files: 16-bit PNG and float ``.npy`` depth, 8-bit RGB."""

from __future__ import annotations

import io
import math
from pathlib import Path

import cv2
import numpy as np

from skelgrasp.cloud import check_depth, check_tabletop_depth
from skelgrasp.errors import InputError
from skelgrasp.io.files import PathLike, brief, read_bytes, write_bytes
from skelgrasp.io.frame import DEFAULT_DEPTH_SCALE
from skelgrasp.io.intrinsics import check_depth_scale
from skelgrasp.types import CameraIntrinsics


def read_depth(path: PathLike, intrinsics: CameraIntrinsics | None = None,
               depth_scale: float | None = None, *, tabletop: bool = True) -> np.ndarray:
    """Depth in metres from a 16-bit PNG or a float ``.npy``.

    Parameters
    ----------
    path
        A ``.png`` of units of 1/``depth_scale`` metres (0 = missing), or a ``.npy`` of
        metres, ``H x W`` or ``H x W x 1`` (NaN and infinite values become 0, missing).
    intrinsics
        The camera (pixels): the image must be its size. None: any size.
    depth_scale
        A PNG's units per metre; None: 1000 (millimetres).
    tabletop
        Refuse a median depth outside 0.1 to 4 m, naming the likely depth scale.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` float32 metres, 0 = missing.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".png":
        scale = check_depth_scale(DEFAULT_DEPTH_SCALE if depth_scale is None else depth_scale,
                             "the depth scale")
        unit = f"units of 1/{scale:g} m" if scale != DEFAULT_DEPTH_SCALE else "millimetres"
        image = _decode_image(path, "depth")
        if image.ndim == 3 and image.shape[2] > 1:
            raise InputError(f"depth {path} has {image.shape[2]} channels; depth PNG must be "
                             f"single-channel 16-bit {unit}")
        image = image.reshape(image.shape[:2])
        if image.dtype == np.uint8:
            raise InputError(f"depth {path} is 8-bit; depth PNG must be 16-bit {unit}")
        if image.dtype != np.uint16:
            raise InputError(f"depth {path} has pixel type {image.dtype}; depth PNG must be "
                             f"16-bit {unit}")
        check_size(path, "depth", image.shape, intrinsics)
        depth = image.astype(np.float32) / np.float32(scale)
        if tabletop:
            check_tabletop_depth(depth, f"depth {path}", scale)
        depth = check_depth(depth, intrinsics, f"depth {path}")
    elif suffix == ".npy":
        array = _load_npy(path)
        if array.ndim == 3 and array.shape[2] == 1:
            array = array[:, :, 0]
        if array.ndim != 2:
            raise InputError(f"depth {path} has shape {array.shape}; depth .npy must be 2-D "
                             f"H x W (or H x W x 1)")
        if not np.issubdtype(array.dtype, np.floating):
            raise InputError(f"depth {path} has dtype {array.dtype}; depth .npy must be float "
                             f"metres (store other units as a 16-bit PNG with a depth scale)")
        with np.errstate(over="ignore"):  # beyond float32's range is as missing as inf
            single = array.astype(np.float32)
        depth = np.where(np.isfinite(single), single, np.float32(0))
        if np.any(depth < 0):
            raise InputError(f"depth {path} has negative values; depth must be >= 0 metres "
                             f"(0 = missing)")
        check_size(path, "depth", depth.shape, intrinsics)
        if tabletop:
            check_tabletop_depth(depth, f"depth {path}", None,
                                 fix="a depth .npy holds metres: divide it by {scale:g}")
        depth = check_depth(depth, intrinsics, f"depth {path}")
    else:
        raise InputError(f"depth {path}: unsupported format '{suffix}'; use .png (16-bit, "
                         f"millimetres or --depth-scale) or .npy (float metres)")
    return depth


def read_rgb(path: PathLike, intrinsics: CameraIntrinsics | None = None) -> np.ndarray:
    """An 8-bit colour image as ``H x W x 3`` uint8 in RGB order.

    A grey image is repeated into three channels and an alpha channel is dropped. With
    ``intrinsics`` an image of the camera's aspect ratio but another resolution is scaled
    to the camera's size (area averaging to shrink, bilinear to enlarge); another aspect
    ratio raises.
    """
    image = _decode_image(path, "rgb")
    if image.dtype != np.uint8:
        raise InputError(f"rgb {path} has pixel type {image.dtype}; RGB must be 8-bit")
    if image.ndim == 2 or image.shape[2] == 1:
        rgb = cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
    elif image.shape[2] == 3:
        rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    elif image.shape[2] == 4:
        rgb = cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
    else:
        raise InputError(f"rgb {path} has {image.shape[2]} channels; expected 1, 3 or 4")
    if intrinsics is not None:
        rgb = fit_rgb(rgb, intrinsics.shape, f"rgb {path}")
    return rgb


def fit_rgb(rgb: np.ndarray, shape: tuple[int, int], source: str = "rgb") -> np.ndarray:
    """``rgb`` scaled to ``shape`` (``(height, width)``, the depth's) when it has the same
    aspect ratio (within 0.5 %); raises :class:`InputError` naming both sizes otherwise.

    Parameters
    ----------
    rgb : (h, w, 3) uint8 array
        The colour image.
    shape : (H, W) ints, pixels
        The depth image's size.
    source : str
        The image's name in the error message.

    Returns
    -------
    (H, W, 3) uint8 array
        ``rgb`` itself when it has the depth's size, else resized (area averaging when it
        shrinks, bilinear when it grows).
    """
    height, width = shape
    h, w = rgb.shape[:2]
    if (h, w) == (height, width):
        return rgb
    if abs(w * height - h * width) > 0.005 * h * width:
        raise InputError(f"{source} is {w} x {h} pixels but the depth is {width} x {height}: "
                         f"another aspect ratio ({w / h:.4g} against {width / height:.4g}), "
                         f"so it cannot be scaled to the depth")
    shrink = w * h > width * height
    return cv2.resize(rgb, (width, height),
                      interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def write_depth_png(path: PathLike, depth_m: np.ndarray) -> None:
    """Write depth (metres, 0 or NaN = missing) as a 16-bit PNG of whole millimetres.

    Millimetres are rounded to the nearest; a depth beyond 65.535 m does not fit and raises.
    """
    depth = np.asarray(depth_m, dtype=np.float64)
    if depth.ndim != 2:
        raise InputError(f"depth for {path} must be 2-D H x W, got shape {depth.shape}")
    depth = np.where(np.isfinite(depth), depth, 0.0)
    if np.any(depth < 0):
        raise InputError(f"depth for {path} has negative values")
    mm = np.rint(depth * 1000.0)
    if np.any(mm > np.iinfo(np.uint16).max):
        raise InputError(f"depth for {path} exceeds 65.535 m, the range of a 16-bit mm PNG")
    _write_png(path, mm.astype(np.uint16))


def write_rgb_png(path: PathLike, rgb: np.ndarray) -> None:
    """Write an ``H x W x 3`` uint8 image in RGB order as a PNG."""
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise InputError(f"rgb for {path} must be H x W x 3 uint8, got {rgb.dtype} "
                         f"{rgb.shape}")
    _write_png(path, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def _decode_image(path: PathLike, what: str) -> np.ndarray:
    # imdecode on the bytes, not imread: imread fails silently on some non-ASCII paths.
    data = np.frombuffer(read_bytes(path, what), dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise InputError(f"{what} {path} is not an image OpenCV can decode")
    return image


def _write_png(path: PathLike, image: np.ndarray) -> None:
    ok, buffer = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise InputError(f"cannot encode {path} as PNG")
    write_bytes(path, buffer.tobytes())


def _load_npy(path: PathLike) -> np.ndarray:
    data = read_bytes(path, "depth")
    stream = io.BytesIO(data)
    try:
        version = np.lib.format.read_magic(stream)
        # Version 3 differs from 2 only in the header's text encoding (utf-8).
        read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                       else np.lib.format.read_array_header_2_0)
        shape, _, dtype = read_header(stream)
        # The header is checked before numpy allocates what it claims: a corrupted shape
        # would ask for terabytes.
        needed = math.prod(shape) * dtype.itemsize
        if dtype.hasobject:
            raise InputError(f"depth {path} holds Python objects; depth .npy must be float "
                             f"metres")
        if needed > len(data) - stream.tell():
            raise InputError(f"depth {path} is truncated: its header says {shape} of "
                             f"{dtype} ({needed} bytes), it holds "
                             f"{len(data) - stream.tell()}")
        return np.load(io.BytesIO(data), allow_pickle=False)
    except InputError:
        raise
    except Exception as exc:  # numpy's header parser raises anything, tokenize errors too
        raise InputError(f"depth {path} is not a readable .npy array: "
                         f"{brief(exc)}") from None


def check_size(
    path: PathLike, what: str, shape: tuple[int, ...], intrinsics: CameraIntrinsics | None
) -> None:
    """Refuse an image that is not ``H x W`` or not the camera's size (``intrinsics``).

    Parameters
    ----------
    path : str or Path
        The image's file, for the message.
    what : str
        What the image is (``"depth"``, ``"rgb"``), for the message.
    shape : tuple of ints, pixels
        The image's array shape.
    intrinsics : CameraIntrinsics or None
        The camera whose ``(H, W)`` the image must have; None: any size.
    """
    if len(shape) != 2:
        raise InputError(f"{what} {path} must be an H x W image, got shape {tuple(shape)}")
    if intrinsics is not None and tuple(shape) != intrinsics.shape:
        raise InputError(
            f"{what} {path} is {shape[1]} x {shape[0]} pixels but the intrinsics are "
            f"{intrinsics.width} x {intrinsics.height}"
        )
