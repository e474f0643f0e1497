"""Where objects may be: the user's workspace, as a pixel polygon, a mask image or a box.

The default workspace (none given) is the support's own area: the convex hull of the points
that lie on the support, shrunk by a margin, so tote walls and rims (which stand at the
floor's edge) and whatever lies beyond the table are not objects. A user who knows the cell
states it instead (``--workspace``, ``[workspace]`` in the TOML):

* ``polygon_px``: a polygon in the camera image, ``[[x, y], ...]`` pixels;
* ``mask``: an image of the camera's size, non-zero inside the workspace;
* ``box_m``: ``[x_min, y_min, z_min, x_max, y_max, z_max]`` metres in the support frame
  (see :mod:`skelgrasp.types`); a cell counts when its ``(x, y)`` lies in the box and its
  height in ``[z_min, z_max]``.

Several may be given; the workspace is then their intersection.

The default workspace's hull (:func:`convex_hull`), which points lie in it (:func:`in_hull`)
and which view cells it covers (:func:`hull_cells`) are here too.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from skelgrasp.errors import InputError
from skelgrasp.masks import as_cells
from skelgrasp.morphology import ellipse
from skelgrasp.types import CameraIntrinsics
from skelgrasp.view import _workspace


@dataclass(frozen=True, eq=False)
class Workspace:
    """A user-stated workspace; see the module docstring for the three forms."""

    polygon_px: np.ndarray | None = None
    """``(n, 2)`` float ``(x, y)`` camera pixels, ``n >= 3``."""
    mask: np.ndarray | None = None
    """``H x W`` bool, the camera image's size."""
    box_m: tuple[float, float, float, float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.polygon_px is None and self.mask is None and self.box_m is None:
            raise InputError("workspace: give a polygon, a mask or a box")
        if self.polygon_px is not None:
            poly = np.asarray(self.polygon_px, dtype=float)
            if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3 or \
                    not np.isfinite(poly).all():
                raise InputError(f"workspace: polygon_px must be 3 or more [x, y] pixels, "
                                 f"got shape {poly.shape}")
        if self.box_m is not None:
            box = tuple(self.box_m)
            if len(box) != 6 or not all(np.isfinite(box)):
                raise InputError("workspace: box_m must be 6 numbers [x_min, y_min, z_min, "
                                 "x_max, y_max, z_max]")
            if not (box[0] < box[3] and box[1] < box[4] and box[2] < box[5]):
                raise InputError(f"workspace: box_m {list(box)} is empty (each min must be "
                                 "below its max)")

    def image_mask(self, shape: tuple[int, int]) -> np.ndarray | None:
        """The camera pixels inside the pixel polygon and the mask.

        Parameters
        ----------
        shape
            The camera image's ``(H, W)``, pixels.

        Returns
        -------
        ``H x W`` bool, or None when the workspace is a box only.
        """
        if self.polygon_px is None and self.mask is None:
            return None
        inside = np.ones(shape, dtype=bool)
        if self.mask is not None:
            if self.mask.shape != shape:
                raise InputError(f"workspace: the mask is {self.mask.shape[1]} x "
                                 f"{self.mask.shape[0]} pixels but the depth is "
                                 f"{shape[1]} x {shape[0]}")
            inside &= self.mask
        if self.polygon_px is not None:
            poly = np.zeros(shape, dtype=np.uint8)
            points = np.rint(np.asarray(self.polygon_px)).astype(np.int32)
            cv2.fillPoly(poly, [points.reshape(-1, 1, 2)], 1)
            inside &= poly.astype(bool)
        return inside

    def in_box(self, points_support: np.ndarray) -> np.ndarray:
        """Which support-frame points lie inside the box.

        Parameters
        ----------
        points_support
            ``(..., 3)`` support-frame points, metres (NaN: not inside).

        Returns
        -------
        ``(...)`` bool (all True without a box).
        """
        p = np.asarray(points_support)
        if self.box_m is None:
            return np.ones(p.shape[:-1], dtype=bool)
        x0, y0, z0, x1, y1, z1 = self.box_m
        with np.errstate(invalid="ignore"):
            return ((p[..., 0] >= x0) & (p[..., 0] <= x1) & (p[..., 1] >= y0)
                    & (p[..., 1] <= y1) & (p[..., 2] >= z0) & (p[..., 2] <= z1))


def read_mask(path: str | Path) -> np.ndarray:
    """A workspace mask image: any image OpenCV reads, non-zero inside.

    Parameters
    ----------
    path
        The image file.

    Returns
    -------
    ``H x W`` bool.
    """
    # Checked first: OpenCV prints a warning of its own for a missing file.
    if not Path(path).is_file():
        raise InputError(f"workspace mask not found: {path}")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise InputError(f"workspace mask {path} is not an image OpenCV can read")
    if image.ndim == 3:
        image = image.max(axis=2)
    return image > 0


def workspace_from_table(table: dict[str, Any], source: str, base: Path | None = None
                         ) -> Workspace:
    """A :class:`Workspace` from a ``[workspace]`` TOML table.

    Parameters
    ----------
    table
        ``polygon_px`` (camera pixels), ``mask`` (an image path) and ``box_m`` (metres,
        support frame), any of them.
    source
        What errors name (the TOML file).
    base
        The directory a relative mask path is taken from.

    Returns
    -------
    The workspace.
    """
    unknown = sorted(set(table) - {"polygon_px", "mask", "box_m"})
    if unknown:
        raise InputError(f"{source}: unknown [workspace] key(s) {', '.join(unknown)}; known: "
                         "polygon_px, mask, box_m")
    mask = None
    if "mask" in table:
        path = Path(str(table["mask"]))
        mask = read_mask(path if path.is_absolute() or base is None else base / path)
    try:
        polygon = (np.asarray(table["polygon_px"], dtype=float) if "polygon_px" in table
                   else None)
        box = tuple(float(v) for v in table["box_m"]) if "box_m" in table else None
    except (TypeError, ValueError):
        raise InputError(f"{source}: [workspace] polygon_px and box_m must be numbers"
                         ) from None
    try:
        return Workspace(polygon_px=polygon, mask=mask, box_m=box)
    except InputError as err:
        raise InputError(f"{source}: {err}") from None


def parse_workspace(spec: str) -> Workspace:
    """The ``--workspace`` argument.

    Parameters
    ----------
    spec
        An image file (a mask), ``box:X0,Y0,Z0,X1,Y1,Z1`` (metres, support frame) or
        ``x,y,x,y,x,y,...`` (a polygon in camera pixels).

    Returns
    -------
    The workspace.
    """
    text = spec.strip()
    if text.startswith("box:"):
        try:
            box = tuple(float(v) for v in text[4:].split(","))
        except ValueError:
            raise InputError(f"--workspace {spec!r}: box needs 6 numbers") from None
        return Workspace(box_m=box)  # type: ignore[arg-type]
    try:
        values = [float(v) for v in text.replace(";", ",").split(",")]
    except ValueError:
        return Workspace(mask=read_mask(text))
    if len(values) < 6 or len(values) % 2:
        raise InputError(f"--workspace {spec!r}: a polygon needs an even count of 6 or more "
                         "numbers x,y,x,y,...")
    return Workspace(polygon_px=np.asarray(values).reshape(-1, 2))


def convex_hull(x: np.ndarray, y: np.ndarray, flags: np.ndarray) -> np.ndarray | None:
    """OpenCV's convex hull of the flagged points.

    It is taken of the points not strictly inside the octagon of their extremes along x, y and
    the diagonals (Akl and Toussaint's filter): the same hull, of a few per cent of the
    points.

    Parameters
    ----------
    x, y
        ``h x w`` float32 support coordinates, metres.
    flags
        ``h x w`` bool, the points to take.

    Returns
    -------
    ``(k, 2)`` float64 hull corners, metres; None for fewer than 3 points.
    """
    xy = _workspace.gathered(x, y, as_cells(flags))
    if len(xy) < 3:
        return None
    xy = np.ascontiguousarray(xy[_workspace.outside_octagon(xy)])
    return cv2.convexHull(xy).reshape(-1, 2).astype(np.float64)


def in_hull(x: np.ndarray, y: np.ndarray, hull: np.ndarray, margin_m: float, cell_m: float
             ) -> np.ndarray:
    """Which support points lie inside the convex ``hull`` by ``margin_m``, looked up in a raster
    of the shrunk hull.

    Parameters
    ----------
    x, y
        float32 support coordinates, metres (NaN for none), any 2-D shape.
    hull
        ``(k, 2)`` float64 convex hull corners, metres (:func:`convex_hull`).
    margin_m
        How far inside (metres).
    cell_m
        The raster's cell (metres).

    Returns
    -------
    Bool, the shape of ``x``.
    """
    low = hull.min(axis=0)
    size = np.ceil((hull.max(axis=0) - low) / cell_m).astype(int) + 1
    raster = np.zeros((size[1] + 2, size[0] + 2), dtype=np.uint8)
    polygon = np.rint((hull - low) / cell_m + 1).astype(np.int32).reshape(-1, 1, 2)
    cv2.fillConvexPoly(raster, polygon, 1)
    radius = int(round(margin_m / cell_m))
    if radius > 0:
        raster = cv2.erode(raster, ellipse(2 * radius + 1), borderValue=0)
    # One lookup per point; beyond the raster (and NaN) is outside.
    scale = np.float32(1.0 / cell_m)
    return _workspace.in_raster(raster, np.ascontiguousarray(x), np.ascontiguousarray(y),
                                np.float32(low[0]), np.float32(low[1]), scale)


def hull_cells(hull: np.ndarray | None, camera: CameraIntrinsics, cell_m: float,
                shape: tuple[int, int], block: int) -> np.ndarray:
    """The render cells over the support's convex hull, where holes are shadows to fill.

    Parameters
    ----------
    hull
        ``(k, 2)`` float64 hull corners (metres), or None where the user stated the workspace
        and no hull was taken: every cell then.
    camera
        The view's virtual camera.
    cell_m
        A render cell's size on the support (metres).
    shape
        The render cells, ``(rows, columns)``.
    block
        View cells per side of a render cell.

    Returns
    -------
    ``rows x columns`` bool.
    """
    if hull is None:
        return np.ones(shape, dtype=bool)
    u = (camera.cx / block) + hull[:, 0] / cell_m
    v = (camera.cy / block) - hull[:, 1] / cell_m
    polygon = np.rint(np.stack([u, v], axis=1)).astype(np.int32).reshape(-1, 1, 2)
    mask = np.zeros(shape, dtype=np.uint8)
    cv2.fillConvexPoly(mask, polygon, 1)
    return mask.view(bool)
