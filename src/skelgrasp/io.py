"""Frames and point clouds from and to files, in the formats of the field.

* **Intrinsics**: JSON, either plain ``{"width", "height", "fx", "fy", "cx", "cy"}`` (pixels)
  or Open3D's ``PinholeCameraIntrinsic`` ``{"width", "height", "intrinsic_matrix"}`` with the
  3 x 3 matrix stored as 9 numbers in column-major order; either may carry ``depth_scale``
  (units per metre of its depth PNG). Or Berkeley AutoLab's ``.intr`` (the calibration
  files of Dex-Net and GQ-CNN data: ``{"_fx", "_fy", "_cx", "_cy", "_width", "_height",
  "_skew", ...}``). Or a text file holding the 3 x 3 matrix, row by row, whitespace
  separated (``camera-0.intrinsics.txt``), whose image size comes from the depth.
* **Depth**: a 16-bit single-channel PNG in units of 1/``depth_scale`` metres (0 = missing):
  millimetres by default (Kinect and most RGB-D data sets), 5000 for TUM RGB-D, 10000 for
  RealSense SR300 recordings. Or a float ``.npy`` in metres, ``H x W`` or ``H x W x 1``
  (Dex-Net). A frame whose median depth is implausible for a tabletop (outside 0.1 to 4 m)
  is refused with the depth scale that would fit.
* **RGB**: any 8-bit image OpenCV reads (PNG, JPEG, ...), returned in RGB order; one of
  another resolution with the depth's aspect ratio is scaled to the depth's size.
* **Frame folder**: ``depth.png`` or ``depth.npy``, ``intrinsics.json`` (or
  ``intrinsics.txt``, or ``intrinsics.intr``), optional ``rgb.png``.
* **Point clouds** (the optional ``clouds`` extra: pypcd4 and plyfile): PCD (``ascii``,
  ``binary``, ``binary_compressed``) and PLY (``ascii``, ``binary_little_endian``,
  ``binary_big_endian``), ``x y z`` in metres. An organised cloud is also a frame
  (:func:`frame_from_cloud`): depth is z, the intrinsics are fitted to the points.

Every problem with a file raises :class:`~skelgrasp.errors.InputError` whose message names
the file and the problem.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from skelgrasp.cloud import check_depth, check_tabletop_depth, valid_depth
from skelgrasp.errors import InputError, optional_module
from skelgrasp.types import CameraIntrinsics

PathLike = str | os.PathLike[str]

DEFAULT_DEPTH_SCALE = 1000.0
"""Units per metre of a depth PNG unless told otherwise: millimetres."""

CLOUDS_EXTRA_HINT = "pip install 'skelgrasp[clouds]'"


@dataclass(frozen=True, eq=False)
class Frame:
    """One RGB-D frame read from files: depth in metres (``H x W`` float32, 0 = missing),
    the camera's intrinsics, the RGB image (``H x W x 3`` uint8, RGB order) if there is one,
    and ``source``, where it came from (for messages)."""

    depth_m: np.ndarray
    intrinsics: CameraIntrinsics
    rgb: np.ndarray | None
    source: str


# --------------------------------------------------------------------------- intrinsics


def read_intrinsics(path: PathLike, image_shape: tuple[int, int] | None = None
                    ) -> CameraIntrinsics:
    """Camera intrinsics (pixels) from a plain or an Open3D JSON file, or from a text file
    holding the 3 x 3 camera matrix.

    A matrix file has no image size: ``image_shape`` (``(height, width)``, the depth's) gives
    it. A JSON file's own size wins over ``image_shape``.
    """
    data = _intrinsics_json(path)
    if data is not None and AUTOLAB_KEYS[0] in data:
        data = _from_autolab(path, data)
    if data is None:
        fx, fy, cx, cy = _camera_matrix_text(path)
        if image_shape is None:
            raise InputError(f"intrinsics {path} is a bare 3 x 3 matrix without the image "
                             f"size; read it together with the depth image")
        height, width = image_shape
        return _intrinsics(path, width, height, fx, fy, cx, cy)

    if "intrinsic_matrix" in data:
        matrix = data["intrinsic_matrix"]
        if not isinstance(matrix, list) or len(matrix) != 9:
            raise InputError(
                f"intrinsics {path}: intrinsic_matrix must be a flat list of 9 numbers "
                f"(column-major 3 x 3), got {_describe(matrix)}"
            )
        m = [_number(path, f"intrinsic_matrix[{i}]", v) for i, v in enumerate(matrix)]
        if m[2] != 0 or m[5] != 0 or m[8] != 1:
            raise InputError(
                f"intrinsics {path}: intrinsic_matrix is not a column-major camera matrix "
                f"[fx, 0, 0, 0, fy, 0, cx, cy, 1] (a row-major matrix has cx, cy at "
                f"positions 2 and 5), got {m}"
            )
        fx, fy, cx, cy = m[0], m[4], m[6], m[7]
    else:
        missing = [k for k in ("fx", "fy", "cx", "cy") if k not in data]
        if missing:
            raise InputError(
                f"intrinsics {path} lacks {', '.join(missing)}: expected keys width, height, "
                f"fx, fy, cx, cy, or width, height, intrinsic_matrix (Open3D)"
            )
        fx, fy, cx, cy = (_number(path, k, data[k]) for k in ("fx", "fy", "cx", "cy"))

    for key in ("width", "height"):
        if key not in data:
            raise InputError(f"intrinsics {path} lacks {key}")
    width = _number(path, "width", data["width"])
    height = _number(path, "height", data["height"])
    return _intrinsics(path, width, height, fx, fy, cx, cy)


AUTOLAB_KEYS = ("_fx", "_fy", "_cx", "_cy", "_width", "_height")
"""The keys of a Berkeley AutoLab ``CameraIntrinsics`` file (``.intr``), as
:func:`read_intrinsics` reads them (each without its underscore)."""


def _from_autolab(path: PathLike, data: dict[str, Any]) -> dict[str, Any]:
    """A Berkeley AutoLab intrinsics object as a plain one; refused with skew, which a
    pinhole without it cannot hold."""
    missing = [k for k in AUTOLAB_KEYS if k not in data]
    if missing:
        raise InputError(f"intrinsics {path} lacks {', '.join(missing)} (a Berkeley AutoLab "
                         f".intr file holds {', '.join(AUTOLAB_KEYS)})")
    skew = _number(path, "_skew", data.get("_skew", 0.0))
    if skew != 0:
        raise InputError(f"intrinsics {path}: _skew is {skew:g}; only cameras without skew "
                         f"are supported")
    return {k[1:]: data[k] for k in AUTOLAB_KEYS}


def read_depth_scale(path: PathLike) -> float | None:
    """The ``depth_scale`` (units per metre) an intrinsics JSON file carries, or ``None``
    (none given, or a matrix text file)."""
    data = _intrinsics_json(path)
    if data is None or "depth_scale" not in data:
        return None
    return _depth_scale(_number(path, "depth_scale", data["depth_scale"]),
                        f"intrinsics {path}: depth_scale")


def _intrinsics_json(path: PathLike) -> dict[str, Any] | None:
    """The JSON object of an intrinsics file, or ``None`` when it is not JSON at all but
    numbers (a matrix text file)."""
    text = _read_bytes(path, "intrinsics").decode("utf-8", errors="replace")
    if Path(path).suffix.lower() == ".txt" or _looks_numeric(text):
        return None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"intrinsics {path} is not valid JSON: {exc.msg} "
                         f"(line {exc.lineno})") from None
    if not isinstance(data, dict):
        raise InputError(f"intrinsics {path} must hold a JSON object, got {type(data).__name__}")
    return data


def _looks_numeric(text: str) -> bool:
    words = text.split()
    try:
        [float(w) for w in words]
    except ValueError:
        return False
    return len(words) > 1


def _camera_matrix_text(path: PathLike) -> tuple[float, float, float, float]:
    text = _read_bytes(path, "intrinsics").decode("utf-8", errors="replace")
    try:
        values = [float(w) for w in text.split()]
    except ValueError:
        raise InputError(f"intrinsics {path}: a matrix text file must hold 9 numbers (the "
                         f"3 x 3 camera matrix, row by row)") from None
    if len(values) != 9 or not all(math.isfinite(v) for v in values):
        raise InputError(f"intrinsics {path}: a matrix text file must hold 9 finite numbers "
                         f"(the 3 x 3 camera matrix, row by row), got {len(values)}")
    m = values
    if m[1] != 0 or m[3] != 0 or m[6] != 0 or m[7] != 0 or m[8] != 1:
        raise InputError(f"intrinsics {path} is not a row-major camera matrix "
                         f"[fx 0 cx; 0 fy cy; 0 0 1], got {m}")
    return m[0], m[4], m[2], m[5]


def _intrinsics(path: PathLike, width: float, height: float, fx: float, fy: float, cx: float,
                cy: float) -> CameraIntrinsics:
    if width != int(width) or height != int(height) or width <= 0 or height <= 0:
        raise InputError(
            f"intrinsics {path}: width and height must be positive whole numbers, got "
            f"{width} x {height}"
        )
    if fx <= 0 or fy <= 0:
        raise InputError(f"intrinsics {path}: focal lengths must be positive, got fx={fx}, "
                         f"fy={fy}")
    return CameraIntrinsics(width=int(width), height=int(height), fx=fx, fy=fy, cx=cx, cy=cy)


DEPTH_SCALE_RANGE = (1e-6, 1e12)
"""Units per metre a depth scale may have: beyond, float32 depth overflows or vanishes."""


def _depth_scale(value: float, what: str) -> float:
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{what} must be a positive number of units per metre (1000 for "
                         f"millimetres), got {value:g}")
    low, high = DEPTH_SCALE_RANGE
    if not low <= value <= high:
        raise InputError(f"{what} of {value:g} units per metre is out of range ({low:g} to "
                         f"{high:g}; 1000 for millimetres)")
    return float(value)

def write_intrinsics(path: PathLike, intrinsics: CameraIntrinsics) -> None:
    """Write ``intrinsics`` as plain JSON (``width, height, fx, fy, cx, cy``, pixels)."""
    data = {
        "width": intrinsics.width,
        "height": intrinsics.height,
        "fx": intrinsics.fx,
        "fy": intrinsics.fy,
        "cx": intrinsics.cx,
        "cy": intrinsics.cy,
    }
    _write_bytes(path, (json.dumps(data, indent=2) + "\n").encode())


def _number(path: PathLike, key: str, value: object) -> float:
    # bool is an int in Python, but `true` is no focal length.
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"intrinsics {path}: {key} must be a number, got {_describe(value)}")
    try:
        number = float(value)
    except OverflowError:  # a JSON integer beyond any float
        number = math.inf
    if not math.isfinite(number):
        raise InputError(f"intrinsics {path}: {key} must be finite, got {_describe(value)}")
    return number


def _describe(value: object) -> str:
    text = json.dumps(value) if not isinstance(value, float) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."



# --------------------------------------------------------------------------- images


def read_depth(path: PathLike, intrinsics: CameraIntrinsics | None = None,
               depth_scale: float | None = None, *, tabletop: bool = True) -> np.ndarray:
    """Depth in metres (``H x W`` float32, 0 = missing) from a 16-bit PNG or a float ``.npy``.

    A PNG holds units of 1/``depth_scale`` metres (default 1000: millimetres); a ``.npy``
    holds metres, ``H x W`` or ``H x W x 1``, and NaN and infinite values become 0 (missing).
    With ``intrinsics`` the image size must match the camera's. With ``tabletop`` (the
    default) a median depth outside 0.1 to 4 m is refused, naming the likely depth scale.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".png":
        scale = _depth_scale(DEFAULT_DEPTH_SCALE if depth_scale is None else depth_scale,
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
        _check_size(path, "depth", image.shape, intrinsics)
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
        _check_size(path, "depth", depth.shape, intrinsics)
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
    aspect ratio (within 0.5 %); raises :class:`InputError` naming both sizes otherwise."""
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
    data = np.frombuffer(_read_bytes(path, what), dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise InputError(f"{what} {path} is not an image OpenCV can decode")
    return image


def _write_png(path: PathLike, image: np.ndarray) -> None:
    ok, buffer = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise InputError(f"cannot encode {path} as PNG")
    _write_bytes(path, buffer.tobytes())


def _load_npy(path: PathLike) -> np.ndarray:
    data = _read_bytes(path, "depth")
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
                         f"{_brief(exc)}") from None


def _check_size(
    path: PathLike, what: str, shape: tuple[int, ...], intrinsics: CameraIntrinsics | None
) -> None:
    if len(shape) != 2:
        raise InputError(f"{what} {path} must be an H x W image, got shape {tuple(shape)}")
    if intrinsics is not None and tuple(shape) != intrinsics.shape:
        raise InputError(
            f"{what} {path} is {shape[1]} x {shape[0]} pixels but the intrinsics are "
            f"{intrinsics.width} x {intrinsics.height}"
        )


# --------------------------------------------------------------------------- frame folders


def write_frame(
    directory: PathLike,
    depth_m: np.ndarray,
    intrinsics: CameraIntrinsics,
    rgb: np.ndarray | None = None,
) -> Path:
    """Write a frame folder: ``depth.png`` (16-bit mm), ``intrinsics.json``, ``rgb.png``.

    ``depth_m`` is ``H x W`` metres (0 or NaN = missing), ``rgb`` ``H x W x 3`` uint8 in RGB
    order; both must match the intrinsics' size. Creates the folder; returns its path.
    """
    directory = Path(directory)
    depth = np.asarray(depth_m)
    _check_size(directory / "depth.png", "depth", depth.shape, intrinsics)
    if rgb is not None:
        _check_size(directory / "rgb.png", "rgb", np.asarray(rgb).shape[:-1], intrinsics)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create frame folder {directory}: {exc.strerror}") from None
    write_depth_png(directory / "depth.png", depth)
    write_intrinsics(directory / "intrinsics.json", intrinsics)
    if rgb is not None:
        write_rgb_png(directory / "rgb.png", rgb)
    return directory




INTRINSICS_FILES = ("intrinsics.json", "intrinsics.txt", "intrinsics.intr")
"""The names a frame folder's intrinsics may have (one of them)."""


def read_frame(directory: PathLike, depth_scale: float | None = None) -> Frame:
    """Read a frame folder (see :func:`write_frame`); ``depth.npy`` may replace ``depth.png``
    and ``intrinsics.txt`` (a 3 x 3 matrix) or ``intrinsics.intr`` (AutoLab's)
    ``intrinsics.json``.

    A PNG's depth scale is ``depth_scale`` if given, else the intrinsics' ``depth_scale``
    key, else 1000 (millimetres).
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(f"frame folder {directory} does not exist or is not a folder")
    depth_files = [directory / n for n in ("depth.png", "depth.npy") if (directory / n).exists()]
    intrinsics_files = [directory / n for n in INTRINSICS_FILES if (directory / n).exists()]
    missing = []
    if not depth_files:
        missing.append("depth.png or depth.npy")
    if not intrinsics_files:
        missing.append("intrinsics.json")
    if missing:
        raise InputError(f"frame folder {directory} has no {' and no '.join(missing)}")
    if len(depth_files) > 1:
        raise InputError(f"frame folder {directory} has both depth.png and depth.npy; keep one")
    if len(intrinsics_files) > 1:
        raise InputError(f"frame folder {directory} has "
                         f"{' and '.join(p.name for p in intrinsics_files)}; keep one")
    rgb_path = directory / "rgb.png"
    return read_frame_files(depth_files[0], intrinsics_files[0],
                            rgb_path if rgb_path.exists() else None, depth_scale,
                            source=str(directory))


def read_frame_files(depth: PathLike, intrinsics: PathLike, rgb: PathLike | None = None,
                     depth_scale: float | None = None, source: str | None = None) -> Frame:
    """A frame from loose files: depth image, intrinsics (JSON or 3 x 3 matrix text) and
    optional colour; the depth scale as in :func:`read_frame`."""
    scale = depth_scale if depth_scale is not None else read_depth_scale(intrinsics)
    if _intrinsics_json(intrinsics) is None:
        # A bare matrix: the image size is the depth's.
        depth_m = read_depth(depth, None, scale)
        camera = read_intrinsics(intrinsics, depth_m.shape)
    else:
        camera = read_intrinsics(intrinsics)
        depth_m = read_depth(depth, camera, scale)
    colour = read_rgb(rgb, camera) if rgb is not None else None
    return Frame(depth_m=depth_m, intrinsics=camera, rgb=colour,
                 source=str(depth) if source is None else source)


# --------------------------------------------------------------------------- point clouds

PCD_ENCODINGS = ("ascii", "binary", "binary_compressed")
"""The PCD ``DATA`` encodings :func:`write_cloud` can write (and :func:`read_cloud` reads)."""

MAX_PINHOLE_RESIDUAL_PX = 0.5
"""How far (RMS, pixels) the points of an organised cloud may lie from the pinhole model fitted
to them before the cloud is taken for something else (a resampled or unprojected grid)."""


def require_cloud_support(paths: list[PathLike] | None = None) -> None:
    """Raise :class:`InputError` (one line: which package is missing and the ``pip install``
    that brings it) unless the libraries for reading ``paths`` (all clouds when ``None``)
    are installed: pypcd4 for PCD, plyfile for PLY."""
    suffixes = {Path(p).suffix.lower() for p in paths} if paths is not None else {".pcd", ".ply"}
    if ".pcd" in suffixes:
        _pypcd4()
    if ".ply" in suffixes:
        _plyfile()


def _cloud_library(module: str, what: str) -> Any:
    """The clouds extra's reader for ``what`` (PCD, PLY), or an InputError saying to install it."""
    return optional_module(module, needs=f"{what} clouds need the optional clouds extra",
                           hint=CLOUDS_EXTRA_HINT)


def _pypcd4() -> Any:
    return _cloud_library("pypcd4", "PCD")


def _plyfile() -> Any:
    return _cloud_library("plyfile", "PLY")


def write_cloud(path: PathLike, points: np.ndarray, *, binary: bool = True,
                encoding: str | None = None, rgb: np.ndarray | None = None) -> None:
    """Write a point cloud (metres) as ``.ply`` or ``.pcd``, ``x y z`` as 32-bit floats.

    ``points`` is ``(N, 3)`` (unorganised) or ``(H, W, 3)`` (organised, NaN = no point), and
    ``rgb``, if given, the points' colours as uint8 of the same shape. PCD keeps the
    organisation in ``WIDTH``/``HEIGHT`` and the colour as packed ``rgba`` (as PCL does); PLY
    stores the points in row order with ``obj_info num_cols``/``num_rows`` (as PCL does) and
    ``red green blue``. ``binary`` picks ``binary`` / ``binary_little_endian`` over
    ``ascii``; ``encoding`` names a PCD encoding outright (one of :data:`PCD_ENCODINGS`).
    Needs the ``clouds`` extra.
    """
    points = np.asarray(points)
    if points.ndim not in (2, 3) or points.shape[-1] != 3:
        raise InputError(f"cloud for {path} must be (N, 3) or (H, W, 3), got {points.shape}")
    height, width = points.shape[:2] if points.ndim == 3 else (1, points.shape[0])
    xyz = np.ascontiguousarray(points.reshape(-1, 3), dtype="<f4")
    colour = None
    if rgb is not None:
        rgb = np.asarray(rgb)
        if rgb.shape != points.shape or rgb.dtype != np.uint8:
            raise InputError(f"colour for {path} must be uint8 of the points' shape "
                             f"{points.shape}, got {rgb.dtype} {rgb.shape}")
        colour = rgb.reshape(-1, 3)
    suffix = Path(path).suffix.lower()
    if suffix == ".pcd":
        mode = encoding or ("binary" if binary else "ascii")
        if mode not in PCD_ENCODINGS:
            raise InputError(f"cloud {path}: PCD encoding must be one of "
                             f"{', '.join(PCD_ENCODINGS)}, got {mode!r}")
        data = _pcd_bytes(xyz, colour, width, height, mode)
    elif suffix == ".ply":
        if encoding is not None:
            raise InputError(f"cloud {path}: encoding is for PCD; a PLY is ascii or binary")
        data = _ply_bytes(xyz, colour, (height, width) if points.ndim == 3 else None, binary)
    else:
        raise InputError(f"cloud {path}: unsupported format '{suffix}'; use .ply or .pcd")
    _write_bytes(path, data)


def _pcd_bytes(xyz: np.ndarray, colour: np.ndarray | None, width: int, height: int,
               mode: str) -> bytes:
    pypcd4 = _pypcd4()
    fields, types, arrays = ["x", "y", "z"], [np.float32] * 3, list(xyz.T)
    if colour is not None:
        c = colour.astype(np.uint32)
        fields.append("rgba")
        types.append(np.uint32)
        arrays.append((np.uint32(255) << 24) | (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2])
    cloud = pypcd4.PointCloud.from_points(arrays, fields, types)
    cloud.metadata = cloud.metadata.derive(width=width, height=height)
    buffer = io.BytesIO()
    if mode == "ascii":
        # pypcd4 writes ASCII floats with 10 decimals, which rounds points near the optical
        # axis; its header and 9 significant digits keep every float32 as it was.
        buffer.write(cloud.metadata.compose_header(pypcd4.Encoding.ASCII).encode())
        np.savetxt(buffer, cloud.pc_data, fmt=["%.9g"] * 3 + ["%u"] * (len(fields) - 3))
    else:
        cloud.save(buffer, encoding=pypcd4.Encoding(mode))
    return buffer.getvalue()


def _ply_bytes(xyz: np.ndarray, colour: np.ndarray | None, shape: tuple[int, int] | None,
               binary: bool) -> bytes:
    plyfile = _plyfile()
    columns = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if colour is not None:
        columns += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    table = np.empty(len(xyz), dtype=columns)
    for i, axis in enumerate("xyz"):
        table[axis] = xyz[:, i]
    if colour is not None:
        for i, name in enumerate(("red", "green", "blue")):
            table[name] = colour[:, i]
    obj_info = [f"num_cols {shape[1]}", f"num_rows {shape[0]}"] if shape else []
    ply = plyfile.PlyData([plyfile.PlyElement.describe(table, "vertex")], text=not binary,
                          byte_order="<", comments=["written by skelgrasp, metres"],
                          obj_info=obj_info)
    buffer = io.BytesIO()
    ply.write(buffer)
    return buffer.getvalue()


def read_cloud(path: PathLike) -> np.ndarray:
    """A point cloud (metres, float64) from ``.ply`` or ``.pcd``: its ``x y z`` fields.

    Returns ``(H, W, 3)`` for an organised cloud (a PCD with ``HEIGHT > 1``, a PLY whose
    header gives its grid, see :func:`frame_from_cloud`), ``(N, 3)`` otherwise. Other fields
    (normals, colour) are dropped. Needs the ``clouds`` extra.
    """
    table, shape, _ = _cloud_table(path)
    xyz = _xyz(path, table)
    return xyz.reshape(*shape, 3) if shape is not None else xyz


def frame_from_cloud(path: PathLike) -> Frame:
    """An organised point cloud file (PCD or PLY, metres) as a frame.

    Depth is each point's z (NaN or missing points become 0); the intrinsics are fitted to the
    points, since x/z and y/z of a pinhole camera's cloud are linear in the pixel's column
    and row (least squares of ``u = fx x/z + cx`` and ``v = fy y/z + cy`` over the valid
    points); colour comes from a packed ``rgb``/``rgba`` field or ``red green blue``
    properties. Raises :class:`InputError` when the cloud is not organised, when its points
    do not follow a pinhole camera, or when its depth is implausible for a tabletop.
    """
    table, shape, why = _cloud_table(path)
    if shape is None:
        raise InputError(f"cloud {path} is not organised ({why}); a frame needs one point "
                         f"per pixel: a PCD with HEIGHT > 1, or a PLY whose header gives "
                         f"its width and height")
    height, width = shape
    xyz = _xyz(path, table).reshape(height, width, 3)
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(x) & np.isfinite(y) & valid_depth(z)
    depth = np.where(ok, z, 0.0).astype(np.float32)
    if not ok.any():
        raise InputError(f"cloud {path}: no valid depth (every point is NaN or at z <= 0)")
    check_tabletop_depth(depth, f"cloud {path}", None,
                         fix="a cloud's points must be in metres: divide them by {scale:g}")
    rows, cols = np.nonzero(ok)
    fx, cx = _fit_pinhole(path, x[ok] / z[ok], cols, "x/z", "column")
    fy, cy = _fit_pinhole(path, y[ok] / z[ok], rows, "y/z", "row")
    camera = CameraIntrinsics(width=width, height=height, fx=fx, fy=fy, cx=cx, cy=cy)
    depth = check_depth(depth, camera, f"cloud {path}")
    return Frame(depth_m=depth, intrinsics=camera, rgb=_cloud_rgb(table, shape),
                 source=str(path))


def _fit_pinhole(path: PathLike, ratio: np.ndarray, pixel: np.ndarray, name: str,
                 axis: str) -> tuple[float, float]:
    """``f, c`` of ``pixel = f ratio + c`` by least squares, refusing a poor fit."""
    if np.ptp(pixel) < 1 or np.ptp(ratio) <= 0:
        raise InputError(f"cloud {path}: its valid points span a single {axis}; the camera "
                         f"cannot be recovered from them")
    design = np.stack([ratio, np.ones_like(ratio)], axis=1)
    (f, c), *_ = np.linalg.lstsq(design, pixel.astype(np.float64), rcond=None)
    residual = float(np.sqrt(np.mean((design @ np.array([f, c]) - pixel) ** 2)))
    if not f > 0 or residual > MAX_PINHOLE_RESIDUAL_PX:
        problem = (f"{name} falls as the {axis} grows" if not f > 0 else
                   f"{name} is not linear in the {axis}: the fitted pinhole misses by "
                   f"{residual:.2g} px RMS, more than {MAX_PINHOLE_RESIDUAL_PX:g} px")
        raise InputError(f"cloud {path} is not the organised cloud of a pinhole camera "
                         f"(x right, y down, z forward): {problem}")
    return float(f), float(c)


def _cloud_table(path: PathLike) -> tuple[np.ndarray, tuple[int, int] | None, str]:
    """The cloud's points as a structured array in row order, its grid ``(H, W)`` when it
    is organised, and why not when it is not."""
    suffix = Path(path).suffix.lower()
    if suffix == ".pcd":
        return _read_pcd(path)
    if suffix == ".ply":
        return _read_ply(path)
    raise InputError(f"cloud {path}: unsupported format '{suffix}'; use .ply or .pcd")


def _read_pcd(path: PathLike) -> tuple[np.ndarray, tuple[int, int] | None, str]:
    pypcd4 = _pypcd4()
    data = _read_bytes(path, "cloud")
    try:
        with warnings.catch_warnings():
            # An ascii body without a point: the count check below names the problem.
            warnings.filterwarnings("ignore", message="loadtxt: input contained no data")
            cloud = pypcd4.PointCloud.from_fileobj(io.BytesIO(data))
    except Exception as exc:  # the library raises anything from pydantic to struct errors
        raise InputError(f"cloud {path} is not a PCD file pypcd4 can read: "
                         f"{_brief(exc)}") from None
    meta, table = cloud.metadata, np.atleast_1d(cloud.pc_data)
    if meta.points != meta.width * meta.height:
        raise InputError(f"cloud {path}: PCD header says WIDTH {meta.width} x HEIGHT "
                         f"{meta.height} but POINTS {meta.points}")
    if len(table) != meta.points:
        raise InputError(f"cloud {path} is truncated: the header says {meta.points} points, "
                         f"the data holds {len(table)}")
    if meta.height > 1:
        return table, (meta.height, meta.width), ""
    return table, None, f"PCD HEIGHT is 1: {meta.points} points in a single row"


_PLY_WIDTH = re.compile(r"\b(?:num_cols|width)\b\s*[=:]?\s*(\d+)", re.IGNORECASE)
_PLY_HEIGHT = re.compile(r"\b(?:num_rows|height)\b\s*[=:]?\s*(\d+)", re.IGNORECASE)


def _read_ply(path: PathLike) -> tuple[np.ndarray, tuple[int, int] | None, str]:
    plyfile = _plyfile()
    data = _read_bytes(path, "cloud")
    _check_ply_counts(path, data)
    try:
        with warnings.catch_warnings():
            # plyfile warns on every empty list, e.g. the empty cells of PCL's range_grid.
            warnings.filterwarnings("ignore", message="loadtxt: input contained no data")
            ply = plyfile.PlyData.read(io.BytesIO(data))
    except Exception as exc:  # PlyParseError, but also ValueError and friends on bad bodies
        raise InputError(f"cloud {path} is not a PLY file plyfile can read: "
                         f"{_brief(exc)}") from None
    elements = {element.name: element for element in ply.elements}
    if "vertex" not in elements:
        raise InputError(f"cloud {path} has no vertex element")
    table = np.atleast_1d(elements["vertex"].data)
    grid = _ply_grid(ply, elements)
    if grid is None:
        return table, None, (f"its header gives no width and height (obj_info num_cols and "
                             f"num_rows, a comment 'width W height H', or a camera "
                             f"element's viewportx and viewporty) for its {len(table)} "
                             f"vertices")
    height, width = grid
    if "range_grid" in elements and len(elements["range_grid"].data) == width * height:
        # PCL's way: only the valid points are vertices, and every grid cell lists the
        # vertex it holds (none where there is no point).
        return _scatter_range_grid(path, table, elements["range_grid"].data), grid, ""
    if len(table) != width * height:
        return table, None, (f"its header gives a {width} x {height} grid, but it has "
                             f"{len(table)} vertices, not {width * height}")
    return table, grid, ""


_PLY_END_HEADER = re.compile(rb"^end_header[ \t]*\r?(?:\n|\Z)", re.MULTILINE)


def _check_ply_counts(path: PathLike, data: bytes) -> None:
    """Refuse a header that claims more rows than the data can hold, before plyfile
    allocates them: every property of every row takes at least one byte (a digit and a
    separator in ascii)."""
    end = _PLY_END_HEADER.search(data)
    if end is None:
        return  # plyfile names what is wrong with the header
    header = data[:end.start()].decode("latin-1").splitlines()
    elements: list[tuple[str, int, int]] = []
    for line in header:
        words = line.split()
        if len(words) == 3 and words[0] == "element" and words[2].isdigit():
            elements.append((words[1], int(words[2]), 0))
        elif words[:1] == ["property"] and elements:
            name, count, properties = elements[-1]
            elements[-1] = (name, count, properties + 1)
    body = len(data) - end.end()
    needed = sum(count * max(properties, 1) for _, count, properties in elements)
    if needed > body:
        claims = ", ".join(f"{count} rows of {name}" for name, count, _ in elements)
        raise InputError(f"cloud {path} is truncated: its header claims {claims}, more than "
                         f"its {body} bytes of data can hold")


def _ply_grid(ply: Any, elements: dict[str, Any]) -> tuple[int, int] | None:
    width = height = None
    for line in [*ply.obj_info, *ply.comments]:
        if width is None and (match := _PLY_WIDTH.search(line)):
            width = int(match.group(1))
        if height is None and (match := _PLY_HEIGHT.search(line)):
            height = int(match.group(1))
    camera = elements.get("camera")
    if (width is None or height is None) and camera is not None and len(camera.data):
        names = camera.data.dtype.names or ()
        if "viewportx" in names and "viewporty" in names:
            width, height = int(camera.data["viewportx"][0]), int(camera.data["viewporty"][0])
    if width and height and height > 1:
        return height, width
    return None


def _scatter_range_grid(path: PathLike, table: np.ndarray, cells: np.ndarray) -> np.ndarray:
    lists = cells[cells.dtype.names[0]]
    index = np.array([int(cell[0]) if len(cell) else -1 for cell in lists], dtype=np.int64)
    if index.max(initial=-1) >= len(table):
        raise InputError(f"cloud {path}: its range_grid names vertex {index.max()}, but it "
                         f"has {len(table)}")
    grid = np.zeros(len(index), dtype=table.dtype)
    for name in table.dtype.names:
        if np.issubdtype(table.dtype[name], np.floating):
            grid[name] = np.nan
    grid[index >= 0] = table[index[index >= 0]]
    return grid


def _xyz(path: PathLike, table: np.ndarray) -> np.ndarray:
    names = table.dtype.names or ()
    missing = [axis for axis in "xyz" if axis not in names]
    if missing:
        raise InputError(f"cloud {path} has no {', '.join(missing)} field")
    with np.errstate(invalid="ignore"):  # a signalling NaN is a missing point all the same
        return np.stack([table[axis] for axis in "xyz"], axis=-1).astype(np.float64)


def _cloud_rgb(table: np.ndarray, shape: tuple[int, int]) -> np.ndarray | None:
    """Colour (``H x W x 3`` uint8) from a packed ``rgb``/``rgba`` field (0x00RRGGBB or
    0xAARRGGBB, as a float32's bits or a uint32) or from ``red green blue`` properties."""
    names = table.dtype.names or ()
    for packed in ("rgb", "rgba"):
        if packed in names and table.dtype[packed].itemsize == 4:
            bits = np.ascontiguousarray(table[packed]).view(np.uint32)
            channels = [(bits >> shift) & 0xFF for shift in (16, 8, 0)]
            break
    else:
        for prefix in ("", "diffuse_"):
            keys = [prefix + c for c in ("red", "green", "blue")]
            if all(k in names for k in keys):
                channels = [table[k] for k in keys]
                break
        else:
            return None
    rgb = np.stack([np.asarray(c) for c in channels], axis=-1)
    if not np.issubdtype(rgb.dtype, np.integer):
        return None
    return rgb.astype(np.uint8).reshape(*shape, 3)


def _brief(exc: BaseException) -> str:
    """An exception's message on one line (pydantic's validation errors summarised)."""
    errors = getattr(exc, "errors", None)
    if callable(errors):
        try:
            parts = [f"header {'.'.join(str(x) for x in e['loc']).upper()}: {e['msg']}"
                     for e in errors()]
        except (TypeError, KeyError):
            parts = []
        if parts:
            return "; ".join(parts)
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 200 else text[:197] + "..."


# --------------------------------------------------------------------------- files


def _read_bytes(path: PathLike, what: str) -> bytes:
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(f"{what} file {path} does not exist") from None
    except IsADirectoryError:
        raise InputError(f"{what} file {path} is a folder, not a file") from None
    except OSError as exc:
        raise InputError(f"cannot read {what} file {path}: {exc.strerror}") from None


def _write_bytes(path: PathLike, data: bytes) -> None:
    try:
        Path(path).write_bytes(data)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror}") from None

