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
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from skelgrasp.errors import InputError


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
        """``H x W`` bool of the camera pixels inside the pixel polygon and the mask, or None
        when the workspace is a box only."""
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
        """``(...)`` bool: support-frame points inside the box (all True without a box)."""
        p = np.asarray(points_support)
        if self.box_m is None:
            return np.ones(p.shape[:-1], dtype=bool)
        x0, y0, z0, x1, y1, z1 = self.box_m
        with np.errstate(invalid="ignore"):
            return ((p[..., 0] >= x0) & (p[..., 0] <= x1) & (p[..., 1] >= y0)
                    & (p[..., 1] <= y1) & (p[..., 2] >= z0) & (p[..., 2] <= z1))


def read_mask(path: str | Path) -> np.ndarray:
    """A workspace mask image: any image OpenCV reads, non-zero inside."""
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
    """A :class:`Workspace` from a ``[workspace]`` TOML table (``polygon_px``, ``mask``,
    ``box_m``); a relative mask path is taken from ``base``. Errors name ``source``."""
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
    """The ``--workspace`` argument: an image file (a mask), ``box:X0,Y0,Z0,X1,Y1,Z1``
    (metres, support frame) or ``x,y,x,y,x,y,...`` (a polygon in camera pixels)."""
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
