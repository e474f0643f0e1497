"""Frames and point clouds from and to files, in the formats of the field.

* **Intrinsics**: JSON, either plain ``{"width", "height", "fx", "fy", "cx", "cy"}`` (pixels)
  or Open3D's ``PinholeCameraIntrinsic`` ``{"width", "height", "intrinsic_matrix"}`` with the
  3 x 3 matrix stored as 9 numbers in column-major order.
* **Depth**: a 16-bit single-channel PNG in millimetres (0 = missing), the convention of the
  Kinect, TUM RGB-D and most RGB-D data sets, or a 2-D float ``.npy`` in metres.
* **RGB**: any 8-bit image OpenCV reads (PNG, JPEG, ...), returned in RGB order.
* **Frame folder**: ``depth.png`` or ``depth.npy``, ``intrinsics.json``, optional ``rgb.png``.
* **Point clouds**: PLY (``ascii``, ``binary_little_endian``; reading also
  ``binary_big_endian``) and PCD (``ascii``, ``binary``) with float ``x y z`` in metres.

Every problem with a file raises :class:`~skelgrasp.errors.InputError` whose message names
the file and the problem.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from skelgrasp.cloud import check_depth
from skelgrasp.errors import InputError
from skelgrasp.types import CameraIntrinsics

PathLike = str | os.PathLike[str]

_METRES_IN_PNG_MM = 20.0
"""A depth PNG whose median is below this many millimetres holds metres: no Kinect-like
sensor measures nearer than 2 cm."""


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


def read_intrinsics(path: PathLike) -> CameraIntrinsics:
    """Camera intrinsics (pixels) from a plain or an Open3D JSON file."""
    text = _read_bytes(path, "intrinsics").decode("utf-8", errors="replace")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"intrinsics {path} is not valid JSON: {exc.msg} "
                         f"(line {exc.lineno})") from None
    if not isinstance(data, dict):
        raise InputError(f"intrinsics {path} must hold a JSON object, got {type(data).__name__}")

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
    if width != int(width) or height != int(height) or width <= 0 or height <= 0:
        raise InputError(
            f"intrinsics {path}: width and height must be positive whole numbers, got "
            f"{width} x {height}"
        )
    if fx <= 0 or fy <= 0:
        raise InputError(f"intrinsics {path}: focal lengths must be positive, got fx={fx}, "
                         f"fy={fy}")
    return CameraIntrinsics(width=int(width), height=int(height), fx=fx, fy=fy, cx=cx, cy=cy)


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
    if not math.isfinite(value):
        raise InputError(f"intrinsics {path}: {key} must be finite, got {value}")
    return float(value)


def _describe(value: object) -> str:
    text = json.dumps(value) if not isinstance(value, float) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# --------------------------------------------------------------------------- images


def read_depth(path: PathLike, intrinsics: CameraIntrinsics | None = None) -> np.ndarray:
    """Depth in metres (``H x W`` float32, 0 = missing) from a 16-bit mm PNG or a float ``.npy``.

    NaN and infinite values of a ``.npy`` become 0 (missing). With ``intrinsics`` the image
    size must match the camera's.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".png":
        image = _decode_image(path, "depth")
        if image.ndim == 3 and image.shape[2] > 1:
            raise InputError(f"depth {path} has {image.shape[2]} channels; depth PNG must be "
                             f"single-channel 16-bit millimetres")
        image = image.reshape(image.shape[:2])
        if image.dtype == np.uint8:
            raise InputError(f"depth {path} is 8-bit; depth PNG must be 16-bit millimetres")
        if image.dtype != np.uint16:
            raise InputError(f"depth {path} has pixel type {image.dtype}; depth PNG must be "
                             f"16-bit millimetres")
        depth = check_depth(image.astype(np.float32) / np.float32(1000.0), intrinsics,
                            f"depth {path}")
        median_mm = float(np.median(image[image > 0]))
        if median_mm < _METRES_IN_PNG_MM:
            raise InputError(
                f"depth {path} has a median of {median_mm:g} mm; it looks like metres stored "
                f"in a PNG, expected millimetres"
            )
    elif suffix == ".npy":
        array = _load_npy(path)
        if array.ndim != 2:
            raise InputError(f"depth {path} has shape {array.shape}; depth .npy must be 2-D "
                             f"H x W")
        if not np.issubdtype(array.dtype, np.floating):
            raise InputError(f"depth {path} has dtype {array.dtype}; depth .npy must be float "
                             f"metres (store millimetres as a 16-bit PNG)")
        depth = np.where(np.isfinite(array), array, 0).astype(np.float32)
        if np.any(depth < 0):
            raise InputError(f"depth {path} has negative values; depth must be >= 0 metres "
                             f"(0 = missing)")
        depth = check_depth(depth, intrinsics, f"depth {path}")
    else:
        raise InputError(f"depth {path}: unsupported format '{suffix}'; use .png (16-bit "
                         f"millimetres) or .npy (float metres)")
    return depth


def read_rgb(path: PathLike, intrinsics: CameraIntrinsics | None = None) -> np.ndarray:
    """An 8-bit colour image as ``H x W x 3`` uint8 in RGB order.

    A grey image is repeated into three channels and an alpha channel is dropped. With
    ``intrinsics`` the image size must match the camera's.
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
    _check_size(path, "rgb", rgb.shape[:2], intrinsics)
    return rgb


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
    _read_bytes(path, "depth")  # for the same missing-file message as the other readers
    try:
        return np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(f"depth {path} is not a readable .npy array: {exc}") from None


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


def read_frame(directory: PathLike) -> Frame:
    """Read a frame folder (see :func:`write_frame`); ``depth.npy`` may replace ``depth.png``."""
    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(f"frame folder {directory} does not exist or is not a folder")
    depth_files = [directory / n for n in ("depth.png", "depth.npy") if (directory / n).exists()]
    missing = []
    if not depth_files:
        missing.append("depth.png or depth.npy")
    if not (directory / "intrinsics.json").exists():
        missing.append("intrinsics.json")
    if missing:
        raise InputError(f"frame folder {directory} has no {' and no '.join(missing)}")
    if len(depth_files) > 1:
        raise InputError(f"frame folder {directory} has both depth.png and depth.npy; keep one")
    intrinsics = read_intrinsics(directory / "intrinsics.json")
    depth = read_depth(depth_files[0], intrinsics)
    rgb_path = directory / "rgb.png"
    rgb = read_rgb(rgb_path, intrinsics) if rgb_path.exists() else None
    return Frame(depth_m=depth, intrinsics=intrinsics, rgb=rgb, source=str(directory))


# --------------------------------------------------------------------------- point clouds

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_PLY_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
_PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4",
              ("I", 8): "i8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8"}


def write_cloud(path: PathLike, points: np.ndarray, *, binary: bool = True) -> None:
    """Write a point cloud (metres) as ``.ply`` or ``.pcd``, ``x y z`` as 32-bit floats.

    ``points`` is ``(N, 3)`` (unorganised) or ``(H, W, 3)`` (organised, NaN = no point). PCD
    keeps the organisation (``WIDTH W``, ``HEIGHT H``); PLY stores the ``H * W`` points in row
    order. ``binary`` picks ``binary_little_endian`` / ``binary`` over ``ascii``.
    """
    points = np.asarray(points)
    if points.ndim not in (2, 3) or points.shape[-1] != 3:
        raise InputError(f"cloud for {path} must be (N, 3) or (H, W, 3), got {points.shape}")
    height, width = points.shape[:2] if points.ndim == 3 else (1, points.shape[0])
    xyz = np.ascontiguousarray(points.reshape(-1, 3), dtype="<f4")
    suffix = Path(path).suffix.lower()
    if suffix == ".ply":
        header = (
            f"ply\nformat {'binary_little_endian' if binary else 'ascii'} 1.0\n"
            f"comment written by skelgrasp, metres\nelement vertex {len(xyz)}\n"
            "property float x\nproperty float y\nproperty float z\nend_header\n"
        )
    elif suffix == ".pcd":
        header = (
            "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\n"
            "SIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
            f"WIDTH {width}\nHEIGHT {height}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(xyz)}\n"
            f"DATA {'binary' if binary else 'ascii'}\n"
        )
    else:
        raise InputError(f"cloud {path}: unsupported format '{suffix}'; use .ply or .pcd")
    if binary:
        body = xyz.tobytes()
    else:
        # 9 significant digits round-trip every float32 exactly.
        body = "".join(f"{x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in xyz.tolist()).encode()
    _write_bytes(path, header.encode("ascii") + body)


def read_cloud(path: PathLike) -> np.ndarray:
    """A point cloud (metres, float64) from ``.ply`` or ``.pcd``: its ``x y z`` fields.

    Returns ``(H, W, 3)`` for an organised PCD (``HEIGHT > 1``), ``(N, 3)`` otherwise. Other
    fields (normals, colour) are read past and dropped.
    """
    suffix = Path(path).suffix.lower()
    data = _read_bytes(path, "cloud")
    if suffix == ".ply":
        return _read_ply(path, data)
    if suffix == ".pcd":
        return _read_pcd(path, data)
    raise InputError(f"cloud {path}: unsupported format '{suffix}'; use .ply or .pcd")


def _header_lines(path: PathLike, data: bytes, last: str) -> tuple[list[str], int]:
    """The header's lines up to the one starting with ``last``, and where the body begins."""
    lines, pos = [], 0
    while True:
        end = data.find(b"\n", pos)
        if end < 0:
            raise InputError(f"cloud {path}: header has no '{last}' line")
        line = data[pos:end].decode("ascii", errors="replace").strip()
        pos = end + 1
        lines.append(line)
        if line.split(" ", 1)[0] == last:
            return lines, pos


def _read_ply(path: PathLike, data: bytes) -> np.ndarray:
    if not data.startswith(b"ply"):
        raise InputError(f"cloud {path} is not a PLY file (no 'ply' magic)")
    lines, body = _header_lines(path, data, "end_header")
    fmt, count, fields, element = None, None, [], None
    for line in lines:
        words = line.split()
        if not words:
            continue
        if words[0] == "format":
            if len(words) < 2 or words[1] not in _PLY_FORMATS:
                raise InputError(f"cloud {path}: unsupported PLY format line '{line}'")
            fmt = words[1]
        elif words[0] == "element":
            if element is None and (len(words) != 3 or words[1] != "vertex"):
                raise InputError(f"cloud {path}: the first PLY element must be 'vertex', "
                                 f"got '{line}'")
            element = words[1]
            if element == "vertex":
                count = _int_field(path, words[2])
        elif words[0] == "property" and element == "vertex":
            if len(words) != 3 or words[1] not in _PLY_TYPES:
                raise InputError(f"cloud {path}: unsupported vertex property '{line}'")
            fields.append((words[2], _PLY_TYPES[words[1]]))
    if fmt is None or count is None:
        raise InputError(f"cloud {path}: PLY header lacks a format or a vertex element")
    order = _PLY_FORMATS[fmt]
    dtype = np.dtype([(name, (order or "<") + code) for name, code in fields])
    table = _table(path, data[body:], dtype, count, ascii_body=order is None)
    return _xyz(path, table, dtype).reshape(-1, 3)


def _read_pcd(path: PathLike, data: bytes) -> np.ndarray:
    lines, body = _header_lines(path, data, "DATA")
    header: dict[str, list[str]] = {}
    for line in lines:
        words = line.split()
        if words and not words[0].startswith("#"):
            header[words[0].upper()] = words[1:]
    for key in ("FIELDS", "SIZE", "TYPE", "WIDTH", "HEIGHT", "DATA"):
        if key not in header:
            raise InputError(f"cloud {path}: PCD header lacks {key}")
    names, sizes, types = header["FIELDS"], header["SIZE"], header["TYPE"]
    counts = header.get("COUNT", ["1"] * len(names))
    if not len(names) == len(sizes) == len(types) == len(counts):
        raise InputError(f"cloud {path}: PCD FIELDS, SIZE, TYPE and COUNT differ in length")
    fields = []
    for name, size, kind, n in zip(names, sizes, types, counts, strict=True):
        code = _PCD_TYPES.get((kind.upper(), _int_field(path, size)))
        if code is None:
            raise InputError(f"cloud {path}: unsupported PCD field type {kind}{size}")
        fields.append((name, "<" + code, (_int_field(path, n),)))
    dtype = np.dtype(fields)
    width, height = _int_field(path, header["WIDTH"][0]), _int_field(path, header["HEIGHT"][0])
    mode = header["DATA"][0].lower() if header["DATA"] else ""
    if mode not in ("ascii", "binary"):
        raise InputError(f"cloud {path}: PCD DATA {mode or '(none)'} is not supported; "
                         f"use ascii or binary")
    table = _table(path, data[body:], dtype, width * height, ascii_body=mode == "ascii")
    xyz = _xyz(path, table, dtype)
    return xyz.reshape(height, width, 3) if height > 1 else xyz.reshape(-1, 3)


def _table(path: PathLike, body: bytes, dtype: np.dtype, count: int, *, ascii_body: bool
           ) -> np.ndarray:
    """``count`` records of ``dtype`` from the body, as a structured array."""
    if not ascii_body:
        if len(body) < count * dtype.itemsize:
            raise InputError(f"cloud {path} is truncated: {count} points need "
                             f"{count * dtype.itemsize} bytes, found {len(body)}")
        return np.frombuffer(body, dtype=dtype, count=count)
    per_point = sum(int(np.prod(dtype[name].shape or (1,))) for name in dtype.names)
    lines = body.decode("ascii", errors="replace").splitlines()
    rows = [line.split() for line in lines if line.strip()][:count]
    if len(rows) < count or any(len(r) != per_point for r in rows):
        raise InputError(f"cloud {path}: expected {count} ASCII points of {per_point} values")
    try:
        values = np.array(rows, dtype=np.float64)
    except ValueError:
        raise InputError(f"cloud {path}: ASCII points contain non-numbers") from None
    # Through the declared types, so that a float32 field reads back as the float32 it was.
    table = np.empty(count, dtype=dtype)
    column = 0
    for name in dtype.names:
        width = int(np.prod(dtype[name].shape or (1,)))
        table[name] = values[:, column:column + width].reshape(table[name].shape)
        column += width
    return table


def _xyz(path: PathLike, table: np.ndarray, dtype: np.dtype) -> np.ndarray:
    missing = [axis for axis in "xyz" if axis not in (dtype.names or ())]
    if missing:
        raise InputError(f"cloud {path} has no {', '.join(missing)} field")
    return np.stack([table[axis].reshape(len(table)) for axis in "xyz"], axis=-1).astype(
        np.float64)


def _int_field(path: PathLike, text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise InputError(f"cloud {path}: header value '{text}' is not a whole number") from None
    if value < 0:
        raise InputError(f"cloud {path}: header value {value} is negative")
    return value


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
