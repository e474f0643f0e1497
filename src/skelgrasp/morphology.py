"""Binary dilation and closing by elliptic structuring elements, as OpenCV's ``dilate``
and ``morphologyEx`` give them with their default border.

OpenCV dilates and erodes by an ellipse cell by cell over all its cells (121 for the 13
across that a tilted camera's sparse samples ask for), several times the cost of the
rectangles it runs separably. An ellipse is a stack of centred runs, one per row: with the
mask's rows packed 64 cells to a word, a run of half-width ``w`` is ``w`` shifts of each
word, and the ellipse the runs of its rows over the rows around. Where the loops are
compiled (:mod:`skelgrasp.compiled`) the large ellipses go so, the same cells as OpenCV's
(``tests/compiled_cases.py`` compares them); otherwise, and for rectangles, OpenCV does.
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


def _runs(kernel: np.ndarray) -> np.ndarray | None:
    """The half-widths of a structuring element's row runs (-1 for an empty row), or None
    where a row is not one run centred on the middle column, a run is as wide as a word,
    or the element is not square with an odd side (then OpenCV does the work)."""
    return _runs_of(kernel.shape, np.ascontiguousarray(kernel, dtype=np.uint8).tobytes())


@lru_cache(maxsize=64)
def _runs_of(shape: tuple[int, ...], cells: bytes) -> np.ndarray | None:
    """:func:`_runs` of the element of ``shape`` with these 0/1 ``cells`` (made once per
    element)."""
    if len(shape) != 2 or shape[0] != shape[1] or shape[0] % 2 == 0:
        return None
    size = shape[0]
    kernel = np.frombuffer(cells, dtype=np.uint8).reshape(shape)
    half = np.full(size, -1, dtype=np.int64)
    for row in range(size):
        on = np.flatnonzero(kernel[row])
        if on.size == 0:
            continue
        width = size // 2 - int(on[0])
        if on.size != 2 * width + 1 or on[-1] != size // 2 + width or width >= WORD_BITS:
            return None
        half[row] = width
    half.flags.writeable = False
    return half


def dilate(mask: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """``mask`` (2-D bool or 0/1 uint8) dilated by ``kernel``, as ``cv2.dilate`` gives it
    with its default border (nothing dilates in from beyond the edge): uint8 0/1."""
    return _morphology(mask, kernel, (False,), cv2.MORPH_DILATE)


def close_ellipse(mask: np.ndarray, size: int) -> np.ndarray:
    """``mask`` (2-D bool or 0/1 uint8) closed by :func:`ellipse` ``size``, as
    ``cv2.morphologyEx(mask, cv2.MORPH_CLOSE, ellipse(size))`` gives it with its default
    border (nothing dilates in from beyond the edge, nothing erodes from there): uint8
    0/1."""
    return _morphology(mask, ellipse(size), (False, True), cv2.MORPH_CLOSE)


def _morphology(mask: np.ndarray, kernel: np.ndarray, passes: tuple[bool, ...],
                operation: int) -> np.ndarray:
    """``passes`` of dilation (False) and erosion (True) by ``kernel`` on packed rows, or
    OpenCV's ``operation`` where they would not pay or do not apply."""
    cells = mask.view(np.uint8)
    half = _runs(kernel)
    # (The packed words are the mask's bytes read as little-endian 64-bit integers. OpenCV
    # runs a rectangle separably, faster than its rows' runs packed.)
    if (not compiled.enabled() or half is None or kernel.shape[0] < PACKED_FROM
            or (half == half[0]).all() or cells.size == 0 or sys.byteorder != "little"):
        return cv2.morphologyEx(cells, operation, kernel)
    rows, cols = cells.shape
    words = (cols + WORD_BITS - 1) // WORD_BITS
    packed = np.zeros((rows, words * WORD_BITS // 8), dtype=np.uint8)
    packed[:, :(cols + 7) // 8] = np.packbits(cells, axis=1, bitorder="little")
    out = packed.view(np.uint64)
    for erosion in passes:
        out = _runs_loop(out, cols, half, erosion)
    return np.unpackbits(out.view(np.uint8), axis=1, count=cols, bitorder="little")


@compiled.kernel
def _runs_loop(packed: np.ndarray, cols: int, half: np.ndarray, erosion: bool) -> np.ndarray:
    """One dilation (or, with ``erosion``, erosion) of the ``rows x words`` packed mask (cell
    ``c`` of a row is bit ``c % 64`` of word ``c // 64``; ``cols`` cells a row) by the
    ellipse of row runs ``half`` (:mod:`skelgrasp.compiled`). Beyond the mask's edge is
    empty for a dilation and full for an erosion, as OpenCV's default border."""
    rows, words = packed.shape
    reach = half.size // 2
    widest = 0
    for width in half:
        widest = max(widest, width)
    full, empty = ~np.uint64(0), np.uint64(0)
    beyond = full if erosion else empty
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
                if erosion:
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
                if erosion:
                    out[r, k] &= runs[half[j], other, k]
                else:
                    out[r, k] |= runs[half[j], other, k]
    return out
