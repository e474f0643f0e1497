"""Where the view lies on the support: around the objects, with a margin, and at most so
large (:func:`extent`), on whole render cells (:func:`view_grid`)."""

from __future__ import annotations

import math

import cv2
import numpy as np

from skelgrasp import compiled
from skelgrasp.types import VIRTUAL_HEIGHT_M, CameraIntrinsics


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
    least_x, least_y, most_x, most_y = (_bounds_loop if compiled.enabled() else _bounds)(
        lx, ly, flags)
    least = np.array([least_x, least_y])
    low, high = least - margin_m, np.array([most_x, most_y]) + margin_m
    if (high - low).max() <= max_size_m:
        return low, high
    cell = max_size_m / 20
    # The grid's size from the bounds: the last cell is the most's (floor keeps the order).
    grid = (int(math.floor((most_y - least_y) / cell)) + 1,
            int(math.floor((most_x - least_x) / cell)) + 1)
    square = (_densest_loop if compiled.enabled() else _densest)(
        lx, ly, flags, least_x, least_y, cell, grid, int((max_size_m - 2 * margin_m) / cell))
    low = np.array(square[:2]) - margin_m
    high = np.array(square[2:]) + margin_m
    return low, np.minimum(high, low + max_size_m)


def _densest(lx: np.ndarray, ly: np.ndarray, flags: np.ndarray, least_x: float,
             least_y: float, cell: float, grid: tuple[int, int], side: int
             ) -> tuple[float, float, float, float]:
    """:func:`extent`'s densest square: on a ``grid`` (rows, columns) of ``cell`` from
    the flagged samples' least ``x`` and ``y``, the ``side`` cells square holding most of
    them (first in row order on a tie); the least and most ``x`` and ``y`` of those in it
    (float64)."""
    x, y = lx[flags].astype(np.float64), ly[flags].astype(np.float64)
    i = np.floor((x - least_x) / cell).astype(np.int64)
    j = np.floor((y - least_y) / cell).astype(np.int64)
    counts = np.bincount(j * grid[1] + i, minlength=grid[0] * grid[1])
    counts = counts.reshape(grid).astype(np.float64)
    sums = cv2.integral(cv2.copyMakeBorder(counts, 0, side, 0, side, cv2.BORDER_CONSTANT))
    window = (sums[side:, side:] - sums[:-side, side:] - sums[side:, :-side]
              + sums[:-side, :-side])[:grid[0], :grid[1]]
    row, col = np.unravel_index(int(np.argmax(window)), window.shape)
    start_x, start_y = least_x + col * cell, least_y + row * cell
    end_x, end_y = start_x + side * cell, start_y + side * cell
    chosen = (x >= start_x) & (x < end_x) & (y >= start_y) & (y < end_y)
    cx, cy = x[chosen], y[chosen]
    return cx.min(), cy.min(), cx.max(), cy.max()


@compiled.kernel
def _densest_loop(lx: np.ndarray, ly: np.ndarray, flags: np.ndarray, least_x: float,
                  least_y: float, cell: float, grid: tuple[int, int], side: int
                  ) -> tuple[float, float, float, float]:
    """:func:`_densest` with the counts' prefix sums in integers (:mod:`skelgrasp.compiled`;
    OpenCV's integral of the same whole numbers gives the same windows)."""
    rows, cols = flags.shape
    n_j, n_i = grid
    sums = np.zeros((n_j + side + 1, n_i + side + 1), dtype=np.int64)
    for r in range(rows):
        for c in range(cols):
            if flags[r, c]:
                i = int(np.floor((np.float64(lx[r, c]) - least_x) / cell))
                j = int(np.floor((np.float64(ly[r, c]) - least_y) / cell))
                sums[j + 1, i + 1] += 1
    for j in range(1, sums.shape[0]):
        for i in range(1, sums.shape[1]):
            sums[j, i] += sums[j - 1, i] + sums[j, i - 1] - sums[j - 1, i - 1]
    best, row, col = -1, 0, 0
    for j in range(n_j):
        for i in range(n_i):
            inside = (sums[j + side, i + side] - sums[j, i + side] - sums[j + side, i]
                      + sums[j, i])
            if inside > best:
                best, row, col = inside, j, i
    start_x, start_y = least_x + col * cell, least_y + row * cell
    end_x, end_y = start_x + side * cell, start_y + side * cell
    low_x = low_y = np.inf
    high_x = high_y = -np.inf
    for r in range(rows):
        for c in range(cols):
            x, y = np.float64(lx[r, c]), np.float64(ly[r, c])
            if flags[r, c] and start_x <= x < end_x and start_y <= y < end_y:
                low_x, high_x = min(low_x, x), max(high_x, x)
                low_y, high_y = min(low_y, y), max(high_y, y)
    return low_x, low_y, high_x, high_y


def _bounds(x: np.ndarray, y: np.ndarray, flags: np.ndarray
            ) -> tuple[float, float, float, float]:
    """The least and most flagged ``x`` and ``y`` (float32, no NaN where flagged; at least
    one), in float64."""
    fx, fy = x[flags].astype(np.float64), y[flags].astype(np.float64)
    return fx.min(), fy.min(), fx.max(), fy.max()


@compiled.kernel
def _bounds_loop(x: np.ndarray, y: np.ndarray, flags: np.ndarray
                 ) -> tuple[float, float, float, float]:
    """:func:`_bounds` one sample at a time (:mod:`skelgrasp.compiled`)."""
    least_x = least_y = np.inf
    most_x = most_y = -np.inf
    for r in range(flags.shape[0]):
        for c in range(flags.shape[1]):
            if flags[r, c]:
                least_x, most_x = min(least_x, x[r, c]), max(most_x, x[r, c])
                least_y, most_y = min(least_y, y[r, c]), max(most_y, y[r, c])
    return least_x, least_y, most_x, most_y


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
