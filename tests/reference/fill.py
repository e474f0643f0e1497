""":mod:`skelgrasp.view.fill`'s kernels in NumPy and OpenCV, and the fill they make."""

import cv2
import numpy as np

from skelgrasp.masks import padded
from skelgrasp.view.fill import PAIR_TABLE_CELLS
from skelgrasp.view.render import UNSEEN_M


def fill(heights: np.ndarray, area: np.ndarray, shadow_top, *, object_height_m: float,
         reach: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    out, seen, gap, hole = gaps(heights, area)
    filled = gap.copy()
    shadowed = np.zeros_like(filled)
    if not hole.any():
        return out, filled, shadowed
    count, labels = cv2.connectedComponents(hole.view(np.uint8), connectivity=4)
    n_parts, parts = cv2.connectedComponents((seen & (out > object_height_m)).view(np.uint8),
                                             connectivity=8)
    hole_rows, hole_cols, value, asked, rim_top = holes(
        seen, (labels, count), out, (parts, n_parts), np.float32(object_height_m), reach)
    if shadow_top is not None and asked.size:
        rows, cols = hole_rows[asked], hole_cols[asked]
        highest = shadow_top(rows, cols, rim_top)
        shadow = highest > 0
        value[asked[shadow]] = highest[shadow]
        shadowed[rows[shadow], cols[shadow]] = True
    filled_in(out, filled, hole_rows, hole_cols, value)
    return out, filled, shadowed


def gaps(heights: np.ndarray, area: np.ndarray
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    seen = heights > UNSEEN_M / 2
    count = cv2.boxFilter(seen.view(np.uint8), cv2.CV_16U, (3, 3), normalize=False,
                          borderType=cv2.BORDER_CONSTANT)
    gap = ~seen & (count >= 3)
    out = np.where(gap, cv2.dilate(heights, np.ones((3, 3), np.uint8)), heights)
    seen = seen | gap
    return out, seen, gap, ~seen & area


def holes(seen: np.ndarray, hole_labels: tuple[np.ndarray, int], out: np.ndarray,
          part_labels: tuple[np.ndarray, int], object_height: np.float32, reach: np.ndarray,
          table_cells: int = PAIR_TABLE_CELLS
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    (labels, count), (parts, n_parts) = hole_labels, part_labels
    # Each rim cell (seen, beside a hole) takes the largest label around it.
    hole = labels > 0
    rim_rows, rim_cols = np.nonzero(seen & cv2.dilate(hole.view(np.uint8),
                                                      np.ones((3, 3), np.uint8)).view(bool))
    padded_labels = padded(labels).ravel()
    stride = labels.shape[1] + 2
    at = (rim_rows + 1) * stride + rim_cols + 1
    near = np.zeros(len(at), dtype=labels.dtype)
    for step in (-stride - 1, -stride, -stride + 1, -1, 1, stride - 1, stride, stride + 1):
        near = np.maximum(near, np.take(padded_labels, at + step))
    rim_out = out[rim_rows, rim_cols]
    lowest = np.full(count, np.inf, dtype=np.float32)
    np.minimum.at(lowest, near, rim_out)
    lowest[0] = np.inf
    rim_top = np.zeros(count, dtype=np.float32)
    np.maximum.at(rim_top, near, rim_out)
    objects_around = distinct_pairs(near, parts[rim_rows, rim_cols], count, n_parts,
                                    table_cells)
    support_around = np.bincount(near[rim_out <= object_height], minlength=count)
    cavity = (objects_around == 1) & (support_around == 0)
    hole_rows, hole_cols = np.nonzero(hole)
    hole_labels = labels[hole_rows, hole_cols]
    asked = np.flatnonzero(~cavity[hole_labels] & reach[hole_rows, hole_cols])
    return (hole_rows, hole_cols, lowest[hole_labels], asked,
            rim_top[hole_labels[asked]].astype(float))


def distinct_pairs(holes: np.ndarray, parts: np.ndarray, n_holes: int, n_parts: int,
                   table_cells: int) -> np.ndarray:
    """Per hole label, how many distinct part labels above 0 occur beside it, marked in a
    table or found among the unique pairs."""
    codes = holes.astype(np.int64) * n_parts + parts
    if n_holes * n_parts <= table_cells:
        table = np.zeros(n_holes * n_parts, dtype=bool)
        table[codes] = True
        return np.count_nonzero(table.reshape(n_holes, n_parts)[:, 1:], axis=1)
    pairs = np.unique(codes)
    pairs = pairs[pairs % n_parts > 0]
    return np.bincount(pairs // n_parts, minlength=n_holes)


def filled_in(out: np.ndarray, filled: np.ndarray, rows: np.ndarray, cols: np.ndarray,
              value: np.ndarray) -> None:
    fill = np.isfinite(value)
    out[rows[fill], cols[fill]] = value[fill]
    filled[rows[fill], cols[fill]] = True
