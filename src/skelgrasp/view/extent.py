"""Where the view lies on the support: around the objects, with a margin, and at most so
large (:func:`extent`), on whole render cells (:func:`view_grid`)."""

from __future__ import annotations

import math

import numpy as np

from skelgrasp.masks import as_cells
from skelgrasp.types import VIRTUAL_HEIGHT_M, CameraIntrinsics
from skelgrasp.view import _extent


def extent(lx: np.ndarray, ly: np.ndarray, flags: np.ndarray, max_size_m: float,
            margin_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The view's corners on the support.

    The objects' box with the margin, or, when that exceeds ``max_size_m``, the
    ``max_size_m`` square holding most object samples (first in row order on a tie), shrunk
    to the objects in it. (Coordinates as two arrays: NumPy reduces the columns of an
    ``(n, 2)`` array several times slower.)

    Parameters
    ----------
    lx, ly
        ``h x w`` float32 support coordinates of the samples, metres.
    flags
        ``h x w`` bool, the object samples (at least one).
    max_size_m
        The view's largest side, metres.
    margin_m
        How far around the objects the view reaches, metres.

    Returns
    -------
    ``(2,)`` float64 least and ``(2,)`` float64 most support ``(x, y)``, metres.
    """
    # (Contiguous rows: the bounds' loop runs along them in SIMD lanes.)
    lx, ly, cells = (np.ascontiguousarray(a) for a in (lx, ly, as_cells(flags)))
    least_x, least_y, most_x, most_y = _extent.bounds(lx, ly, cells)
    least = np.array([least_x, least_y])
    low, high = least - margin_m, np.array([most_x, most_y]) + margin_m
    if (high - low).max() <= max_size_m:
        return low, high
    cell = max_size_m / 20
    # The grid's size from the bounds: the last cell is the most's (floor keeps the order).
    grid = (int(math.floor((most_y - least_y) / cell)) + 1,
            int(math.floor((most_x - least_x) / cell)) + 1)
    square = _extent.densest(lx, ly, cells, least_x, least_y, cell, grid,
                             int((max_size_m - 2 * margin_m) / cell))
    low = np.array(square[:2]) - margin_m
    high = np.array(square[2:]) + margin_m
    return low, np.minimum(high, low + max_size_m)


def view_grid(low: np.ndarray, high: np.ndarray, *, resolution_m: float, block: int
              ) -> tuple[CameraIntrinsics, tuple[int, int]]:
    """The view's camera over the corners ``low`` and ``high``, on whole render cells.

    Parameters
    ----------
    low, high
        ``(2,)`` float64, the view's least and most support ``(x, y)`` (metres,
        :func:`extent`).
    resolution_m
        Size of a view cell on the support (metres).
    block
        View cells per side of a render cell.

    Returns
    -------
    camera
        The virtual camera (:data:`skelgrasp.types.VIRTUAL_HEIGHT_M` above the support,
        looking down its normal) whose pixels are the view's cells; its width and height are
        multiples of ``block``.
    coarse
        The render cells, ``(rows, columns)``.
    """
    coarse_w = int(math.ceil((high[0] - low[0]) / (resolution_m * block))) + 1
    coarse_h = int(math.ceil((high[1] - low[1]) / (resolution_m * block))) + 1
    focal = VIRTUAL_HEIGHT_M / resolution_m
    camera = CameraIntrinsics(width=coarse_w * block, height=coarse_h * block, fx=focal,
                              fy=focal, cx=-low[0] / resolution_m, cy=high[1] / resolution_m)
    return camera, (coarse_h, coarse_w)
