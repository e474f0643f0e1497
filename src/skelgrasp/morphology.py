"""Binary closing and erosion by an elliptic structuring element, as OpenCV gives them.

OpenCV dilates and erodes by an ellipse cell by cell over all its cells (121 for the 13
across that a tilted camera's sparse samples ask for), several times the cost of the
rectangles it runs separably. An ellipse is a stack of centred runs, one per row: with the
mask's rows packed 64 cells to a word, a run of half-width ``w`` is ``w`` shifts of each
word, and the ellipse the runs of its rows over the rows around. The closing and the
erosion go so (``_morphology.pyx``), the same cells as OpenCV's (``tests/test_kernels.py``
compares them), for ellipses from :data:`PACKED_FROM` across; OpenCV takes the smaller
ones.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from functools import lru_cache

import cv2
import numpy as np

from skelgrasp import _morphology

WORD_BITS = 64

PACKED_FROM = 7
"""Ellipses this many cells across and more close packed (smaller ones cost OpenCV less
than packing the mask)."""


@lru_cache(maxsize=32)
def ellipse(size: int) -> np.ndarray:
    """OpenCV's elliptic structuring element ``size`` cells across (made once per size,
    read-only).

    Returns
    -------
    (size, size) uint8 array
        0/1, read-only: shared by every caller.
    """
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
    0/1.

    Returns
    -------
    (H, W) uint8 array
        0/1, the closed mask.
    """
    return _packed(mask, size, _morphology.close_packed, cv2.MORPH_CLOSE)


def erode_ellipse(mask: np.ndarray, size: int) -> np.ndarray:
    """``mask`` (2-D bool or 0/1 uint8) eroded by :func:`ellipse` ``size``, as
    ``cv2.erode(mask, ellipse(size))`` gives it with its default border (nothing erodes
    from beyond the edge): uint8 0/1.

    Returns
    -------
    (H, W) uint8 array
        0/1, the eroded mask.
    """
    return _packed(mask, size, _morphology.erode_packed, cv2.MORPH_ERODE)


def _packed(mask: np.ndarray, size: int, kernel: Callable[..., np.ndarray], operation: int
            ) -> np.ndarray:
    """``mask`` through the packed ``kernel``, or OpenCV's ``operation`` by the same
    ellipse where packing does not pay or does not apply."""
    cells = mask.view(np.uint8)
    half = _runs(size)
    # (The packed words are the mask's bytes read as little-endian 64-bit integers.)
    if half is None or size < PACKED_FROM or cells.size == 0 or sys.byteorder != "little":
        return cv2.morphologyEx(cells, operation, ellipse(size))
    rows, cols = cells.shape
    words = (cols + WORD_BITS - 1) // WORD_BITS
    packed = np.zeros((rows, words * WORD_BITS // 8), dtype=np.uint8)
    packed[:, :(cols + 7) // 8] = np.packbits(cells, axis=1, bitorder="little")
    out = kernel(packed.view(np.uint64), cols, half)
    return np.unpackbits(out.view(np.uint8), axis=1, count=cols, bitorder="little")

