""":mod:`skelgrasp.view.extent`'s kernels in NumPy and OpenCV, and the extent they make."""

import math

import cv2
import numpy as np


def extent(lx: np.ndarray, ly: np.ndarray, flags: np.ndarray, max_size_m: float,
           margin_m: float) -> tuple[np.ndarray, np.ndarray]:
    least_x, least_y, most_x, most_y = bounds(lx, ly, flags)
    least = np.array([least_x, least_y])
    low, high = least - margin_m, np.array([most_x, most_y]) + margin_m
    if (high - low).max() <= max_size_m:
        return low, high
    cell = max_size_m / 20
    grid = (int(math.floor((most_y - least_y) / cell)) + 1,
            int(math.floor((most_x - least_x) / cell)) + 1)
    square = densest(lx, ly, flags, least_x, least_y, cell, grid,
                     int((max_size_m - 2 * margin_m) / cell))
    low = np.array(square[:2]) - margin_m
    high = np.array(square[2:]) + margin_m
    return low, np.minimum(high, low + max_size_m)


def densest(lx: np.ndarray, ly: np.ndarray, flags: np.ndarray, least_x: float,
            least_y: float, cell: float, grid: tuple[int, int], side: int
            ) -> tuple[float, float, float, float]:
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
    return float(cx.min()), float(cy.min()), float(cx.max()), float(cy.max())


def bounds(x: np.ndarray, y: np.ndarray, flags: np.ndarray) -> tuple[float, float, float, float]:
    fx, fy = x[flags].astype(np.float64), y[flags].astype(np.float64)
    return float(fx.min()), float(fy.min()), float(fx.max()), float(fy.max())
