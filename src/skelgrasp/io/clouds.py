"""Point clouds from and to PCD and PLY files (the optional ``clouds`` extra), and an
organised cloud as a frame."""

from __future__ import annotations

import io
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from skelgrasp.cloud import check_depth, check_tabletop_depth, valid_depth
from skelgrasp.errors import InputError, optional_module
from skelgrasp.io.files import PathLike, brief, read_bytes, write_bytes
from skelgrasp.io.frame import Frame
from skelgrasp.types import CameraIntrinsics

CLOUDS_EXTRA_HINT = "pip install 'skelgrasp[clouds]'"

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

    PCD keeps the organisation in ``WIDTH``/``HEIGHT`` and the colour as packed ``rgba`` (as
    PCL does); PLY stores the points in row order with ``obj_info num_cols``/``num_rows`` (as
    PCL does) and ``red green blue``. Needs the ``clouds`` extra.

    Parameters
    ----------
    path
        A ``.pcd`` or ``.ply`` file.
    points
        ``(N, 3)`` (unorganised) or ``(H, W, 3)`` (organised, NaN = no point), metres.
    binary
        ``binary`` (PCD) or ``binary_little_endian`` (PLY) rather than ``ascii``.
    encoding
        A PCD encoding outright (one of :data:`PCD_ENCODINGS`); None: as ``binary`` says.
    rgb
        The points' colours, uint8 of ``points``' shape; None: none.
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
    write_bytes(path, data)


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
    data = read_bytes(path, "cloud")
    try:
        with warnings.catch_warnings():
            # An ascii body without a point: the count check below names the problem.
            warnings.filterwarnings("ignore", message="loadtxt: input contained no data")
            cloud = pypcd4.PointCloud.from_fileobj(io.BytesIO(data))
    except Exception as exc:  # the library raises anything from pydantic to struct errors
        raise InputError(f"cloud {path} is not a PCD file pypcd4 can read: "
                         f"{brief(exc)}") from None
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
    data = read_bytes(path, "cloud")
    _check_ply_counts(path, data)
    try:
        with warnings.catch_warnings():
            # plyfile warns on every empty list, e.g. the empty cells of PCL's range_grid.
            warnings.filterwarnings("ignore", message="loadtxt: input contained no data")
            ply = plyfile.PlyData.read(io.BytesIO(data))
    except Exception as exc:  # PlyParseError, but also ValueError and friends on bad bodies
        raise InputError(f"cloud {path} is not a PLY file plyfile can read: "
                         f"{brief(exc)}") from None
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
