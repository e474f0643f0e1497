"""Frame folders (``depth.png``, ``intrinsics.json``, ``rgb.png``) and frames from loose files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skelgrasp.errors import InputError
from skelgrasp.io.files import PathLike
from skelgrasp.io.frame import Frame
from skelgrasp.io.images import (
    check_size,
    read_depth,
    read_rgb,
    write_depth_png,
    write_rgb_png,
)
from skelgrasp.io.intrinsics import (
    intrinsics_json,
    read_depth_scale,
    read_intrinsics,
    write_intrinsics,
)
from skelgrasp.types import CameraIntrinsics


def write_frame(
    directory: PathLike,
    depth_m: np.ndarray,
    intrinsics: CameraIntrinsics,
    rgb: np.ndarray | None = None,
) -> Path:
    """Write a frame folder: ``depth.png`` (16-bit mm), ``intrinsics.json``, ``rgb.png``.

    Parameters
    ----------
    directory
        The folder, created if missing.
    depth_m
        ``(H, W)`` metres, 0 or NaN = missing, of the intrinsics' size.
    intrinsics
        The camera (pixels).
    rgb
        ``(H, W, 3)`` uint8 in RGB order, of the intrinsics' size; None: no ``rgb.png``.

    Returns
    -------
    pathlib.Path
        The folder.
    """
    directory = Path(directory)
    depth = np.asarray(depth_m)
    check_size(directory / "depth.png", "depth", depth.shape, intrinsics)
    if rgb is not None:
        check_size(directory / "rgb.png", "rgb", np.asarray(rgb).shape[:-1], intrinsics)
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

    Returns
    -------
    Frame
        Depth in metres (``(H, W)`` float32, 0 where unknown), the intrinsics, the RGB image
        (``(H, W, 3)`` uint8, scaled to the depth's size) or None, and the folder as its
        source; a missing or ambiguous file is an :class:`InputError`.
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
    """A frame from loose files.

    Parameters
    ----------
    depth
        The depth image (:func:`~skelgrasp.io.images.read_depth`).
    intrinsics
        The camera: JSON, or a 3 x 3 matrix text whose image size is the depth's.
    rgb
        The colour image, scaled to the depth's size when it has its aspect ratio; None:
        none.
    depth_scale
        A depth PNG's units per metre; None: the intrinsics' ``depth_scale``, else 1000
        (millimetres).
    source
        The frame's :attr:`~Frame.source`; None: the depth's path.
    """
    scale = depth_scale if depth_scale is not None else read_depth_scale(intrinsics)
    if intrinsics_json(intrinsics) is None:
        # A bare matrix: the image size is the depth's.
        depth_m = read_depth(depth, None, scale)
        camera = read_intrinsics(intrinsics, depth_m.shape)
    else:
        camera = read_intrinsics(intrinsics)
        depth_m = read_depth(depth, camera, scale)
    colour = read_rgb(rgb, camera) if rgb is not None else None
    return Frame(depth_m=depth_m, intrinsics=camera, rgb=colour,
                 source=str(depth) if source is None else source)
