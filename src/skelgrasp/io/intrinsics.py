"""Camera intrinsics (pixels) from and to files: plain, Open3D and AutoLab JSON, matrix text."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from skelgrasp.errors import InputError
from skelgrasp.io.files import PathLike, read_bytes, write_bytes
from skelgrasp.types import CameraIntrinsics


def read_intrinsics(path: PathLike, image_shape: tuple[int, int] | None = None
                    ) -> CameraIntrinsics:
    """Camera intrinsics (pixels) from a plain or an Open3D JSON file, or from a text file
    holding the 3 x 3 camera matrix.

    A matrix file has no image size: ``image_shape`` (``(height, width)``, the depth's) gives
    it. A JSON file's own size wins over ``image_shape``.

    Returns
    -------
    CameraIntrinsics
        ``fx``, ``fy``, ``cx``, ``cy`` in pixels and the image's width and height; a file that
        is none of the accepted forms is an :class:`InputError`.
    """
    data = intrinsics_json(path)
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
    (none given, or a matrix text file).

    Returns
    -------
    float or None
        Raw depth units per metre (1000: millimetres), checked within
        :data:`DEPTH_SCALE_RANGE`.
    """
    data = intrinsics_json(path)
    if data is None or "depth_scale" not in data:
        return None
    return check_depth_scale(_number(path, "depth_scale", data["depth_scale"]),
                        f"intrinsics {path}: depth_scale")


def intrinsics_json(path: PathLike) -> dict[str, Any] | None:
    """The JSON object of an intrinsics file, or ``None`` when it is not JSON at all but
    numbers (a matrix text file).

    Returns
    -------
    dict or None
        The file's JSON object; None for a matrix text file (``.txt`` or bare numbers).
    """
    text = read_bytes(path, "intrinsics").decode("utf-8", errors="replace")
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
    text = read_bytes(path, "intrinsics").decode("utf-8", errors="replace")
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


def check_depth_scale(value: float, what: str) -> float:
    """``value`` (units per metre) as a float, refused outside :data:`DEPTH_SCALE_RANGE`."""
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
    write_bytes(path, (json.dumps(data, indent=2) + "\n").encode())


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
