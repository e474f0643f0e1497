"""Binary closing by an elliptic structuring element, as OpenCV's ``morphologyEx`` gives it.

OpenCV dilates and erodes by an ellipse cell by cell over all its cells (121 for the 13
across that a tilted camera's sparse samples ask for), several times the cost of the
rectangles it runs separably. An ellipse is a stack of centred runs, one per row: with the
mask's rows packed 64 cells to a word, a run of half-width ``w`` is ``w`` shifts of each
word, and the ellipse the runs of its rows over the rows around. Where the loops are
compiled (:mod:`skelgrasp.compiled`) the closing goes so, the same cells as OpenCV's
(``tests/compiled_cases.py`` compares them); otherwise OpenCV closes.
"""

from __future__ import annotations

import sys
from functools import lru_cache

import cv2
import numpy as np

from skelgrasp import compiled

WORD_BITS = 64

PACKED_FROM = 7
"""Ellipses this many cells across and more close packed (smaller ones cost OpenCV less
than packing the mask)."""


@lru_cache(maxsize=32)
def ellipse(size: int) -> np.ndarray:
    """OpenCV's elliptic structuring element ``size`` cells across (made once per size,
    read-only)."""
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    kernel.flags.writeable = False
    return kernel


@lru_cache(maxsize=32)
def _runs(size: int) -> np.ndarray | None:
    """The half-widths of :func:`ellipse` ``size``'s row runs (-1 for an empty row), or None
    where a row is not one run centred on the middle column or a run is as wide as a word
    (then OpenCV closes)."""
    kernel = ellipse(size)
    half = np.full(size, -1, dtype=np.int64)
    for row in range(size):
        cells = np.flatnonzero(kernel[row])
        if cells.size == 0:
            continue
        width = size // 2 - int(cells[0])
        if cells.size != 2 * width + 1 or cells[-1] != size // 2 + width or width >= WORD_BITS:
            return None
        half[row] = width
    half.flags.writeable = False
    return half


def close_ellipse(mask: np.ndarray, size: int) -> np.ndarray:
    """``mask`` (2-D bool or 0/1 uint8) closed by :func:`ellipse` ``size``, as
    ``cv2.morphologyEx(mask, cv2.MORPH_CLOSE, ellipse(size))`` gives it with its default
    border (nothing dilates in from beyond the edge, nothing erodes from there): uint8
    0/1."""
    cells = mask.view(np.uint8)
    half = _runs(size)
    # (The packed words are the mask's bytes read as little-endian 64-bit integers.)
    if (not compiled.enabled() or half is None or size < PACKED_FROM or cells.size == 0
            or sys.byteorder != "little"):
        return cv2.morphologyEx(cells, cv2.MORPH_CLOSE, ellipse(size))
    rows, cols = cells.shape
    words = (cols + WORD_BITS - 1) // WORD_BITS
    packed = np.zeros((rows, words * WORD_BITS // 8), dtype=np.uint8)
    packed[:, :(cols + 7) // 8] = np.packbits(cells, axis=1, bitorder="little")
    closed = _runs_loop(_runs_loop(packed.view(np.uint64), cols, half, False), cols, half,
                        True)
    return np.unpackbits(closed.view(np.uint8), axis=1, count=cols, bitorder="little")


@compiled.kernel
def _runs_loop(packed: np.ndarray, cols: int, half: np.ndarray, erode: bool) -> np.ndarray:
    """One dilation (or, with ``erode``, erosion) of the ``rows x words`` packed mask (cell
    ``c`` of a row is bit ``c % 64`` of word ``c // 64``; ``cols`` cells a row) by the
    ellipse of row runs ``half`` (:mod:`skelgrasp.compiled`). Beyond the mask's edge is
    empty for a dilation and full for an erosion, as OpenCV's default border."""
    rows, words = packed.shape
    reach = half.size // 2
    widest = 0
    for width in half:
        widest = max(widest, width)
    full, empty = ~np.uint64(0), np.uint64(0)
    beyond = full if erode else empty
    used = cols - (words - 1) * WORD_BITS  # cells in a row's last word
    tail = full if used == WORD_BITS else (np.uint64(1) << np.uint64(used)) - np.uint64(1)
    # Per row and half-width, the row's runs: each bit the OR (AND) of its run's bits.
    runs = np.empty((widest + 1, rows, words), dtype=np.uint64)
    row = np.empty(words, dtype=np.uint64)
    for r in range(rows):
        for k in range(words):
            row[k] = packed[r, k]
        row[words - 1] = (row[words - 1] & tail) | (beyond & ~tail)
        for k in range(words):
            runs[0, r, k] = row[k]
        for width in range(1, widest + 1):
            up, down = np.uint64(width), np.uint64(WORD_BITS - width)
            for k in range(words):
                before = row[k - 1] if k > 0 else beyond
                after = row[k + 1] if k + 1 < words else beyond
                left = (row[k] << up) | (before >> down)  # each bit's neighbour `width` left
                right = (row[k] >> up) | (after << down)
                if erode:
                    runs[width, r, k] = runs[width - 1, r, k] & left & right
                else:
                    runs[width, r, k] = runs[width - 1, r, k] | left | right
    out = np.empty((rows, words), dtype=np.uint64)
    for r in range(rows):
        for k in range(words):
            out[r, k] = beyond
        for j in range(half.size):
            other = r + j - reach
            # (Rows beyond the edge change neither an OR of empty nor an AND of full.)
            if half[j] < 0 or other < 0 or other >= rows:
                continue
            for k in range(words):
                if erode:
                    out[r, k] &= runs[half[j], other, k]
                else:
                    out[r, k] |= runs[half[j], other, k]
    return out
