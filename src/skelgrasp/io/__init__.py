"""Frames and point clouds from and to files, in the formats of the field: the frame readers
and writers, one module per kind of file.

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

Modules: :mod:`~skelgrasp.io.frame` (:class:`Frame`), :mod:`~skelgrasp.io.intrinsics`,
:mod:`~skelgrasp.io.images` (depth and colour), :mod:`~skelgrasp.io.folders` (frame folders
and loose files), :mod:`~skelgrasp.io.clouds` and :mod:`~skelgrasp.io.files` (bytes in and
out). The names below are the package's interface; import them from ``skelgrasp.io``.
"""

from skelgrasp.io.clouds import (
    PCD_ENCODINGS,
    frame_from_cloud,
    read_cloud,
    require_cloud_support,
    write_cloud,
)
from skelgrasp.io.files import PathLike
from skelgrasp.io.folders import INTRINSICS_FILES, read_frame, read_frame_files, write_frame
from skelgrasp.io.frame import DEFAULT_DEPTH_SCALE, Frame
from skelgrasp.io.images import (
    fit_rgb,
    read_depth,
    read_rgb,
    write_depth_png,
    write_rgb_png,
)
from skelgrasp.io.intrinsics import read_depth_scale, read_intrinsics, write_intrinsics

__all__ = [
    "DEFAULT_DEPTH_SCALE",
    "INTRINSICS_FILES",
    "PCD_ENCODINGS",
    "Frame",
    "PathLike",
    "fit_rgb",
    "frame_from_cloud",
    "read_cloud",
    "read_depth",
    "read_depth_scale",
    "read_frame",
    "read_frame_files",
    "read_intrinsics",
    "read_rgb",
    "require_cloud_support",
    "write_cloud",
    "write_depth_png",
    "write_frame",
    "write_intrinsics",
    "write_rgb_png",
]
