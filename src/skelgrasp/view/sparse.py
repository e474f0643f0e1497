"""Sparse surfaces: objects that returned depth at a few scattered pixels.

A structured-light or stereo sensor loses most of a dark or shiny surface (black plastic, a
blister pack's foil): the pattern is absorbed or reflected away, and the surface returns
depth at one pixel in five or ten, scattered over it. Those pixels are the object's own
depth; the rest of it is missing. Two rules keep such an object, both within
``sparse_surface_m`` (:class:`~skelgrasp.config.DetectorConfig`) of its samples:

1. **Its samples are not specks** (:func:`sparse_samples`). The support frame drops a
   raised camera sample with no raised neighbour as depth noise. A sample among missing
   depth, with enough raised samples of about its height around it, is a sparse surface's
   and stays. Noise lifts lone samples among the support's own seen samples, so the rule
   leaves it as it was.
2. **The dropouts between its samples are the object** (:func:`sparse_fill`). In the view,
   a hole near enough object cells of such samples takes their mean height, and is object
   and workspace: the gaps between samples, two cells wide at most, are filled so already
   (:mod:`skelgrasp.view.fill`); this is the same rule for the wider gaps of a sparse
   surface. Holes beside a dense object's rim (a depth edge's band, a shadow) are left to
   the fill's own rules: its samples have their neighbours' depth around them. (Sparse is
   judged in the camera's image, not in the view, where a surface seen at a slant has its
   samples far apart too.)

What stays true of missing depth: no object is made of it alone (the rules need the samples
inside it), and a finger's contact on a cell filled so is not seen (the fingers take it at
the friction cone's edge, as in a shadow, :mod:`skelgrasp.fit.fingers`).
"""

from __future__ import annotations

import cv2
import numpy as np

SPARSE_MIN_SAMPLES = 5
"""Raised samples (or object cells) a sparse surface needs within ``sparse_surface_m``: fewer
are noise, or an object too small to grasp."""
SPARSE_SPREAD_M = 0.015
"""The most their heights may spread (a standard deviation, metres): one surface, or a box's
top and its side seen at a tilt, not a rim's samples and the floor's."""
SPARSE_MISSING_SHARE = 0.5
"""Around a sparse surface's sample at least this share of the camera samples has no
depth."""


def sparse_samples(z: np.ndarray, h: np.ndarray, above: np.ndarray, specks: np.ndarray,
                   spacing_m: float, *, radius_m: float) -> np.ndarray:
    """The raised samples that are a sparse surface's.

    Parameters
    ----------
    z : (h, w) float32 array, metres
        The camera samples' depth (NaN where missing).
    h : (h, w) float32 array, metres
        Their heights above the support.
    above : (h, w) bool array
        The samples above the frame's object height, specks included.
    specks : (h, w) bool array
        Those of them the speck filter drops: a frame without one among missing depth has
        no sparse surface (and costs no more than that test).
    spacing_m : float, metres per metre of depth
        The samples' spacing on a surface one metre from the camera.
    radius_m : float, metres
        How far a sparse surface's samples may lie apart (``sparse_surface_m``; 0: none).

    Returns
    -------
    (h, w) bool array
        The ``above`` samples with at least :data:`SPARSE_MISSING_SHARE` of the samples
        within ``radius_m`` (a square window, at the raised samples' median depth)
        missing, at least :data:`SPARSE_MIN_SAMPLES` above, and those's heights spread at
        most :data:`SPARSE_SPREAD_M`.
    """
    if radius_m <= 0 or not specks.any():
        return np.zeros_like(above)
    missing = ~np.isfinite(z)
    r = max(1, int(round(radius_m / (float(np.median(z[above])) * spacing_m))))
    size = (2 * r + 1, 2 * r + 1)
    gaps = _window_sum(missing, size) >= SPARSE_MISSING_SHARE * size[0] * size[1]
    if not (specks & gaps).any():
        return np.zeros_like(above)
    count, _, spread = _window_stats(above, h, size)
    return above & gaps & (count >= SPARSE_MIN_SAMPLES) & (spread <= SPARSE_SPREAD_M)


def sparse_fill(heights: np.ndarray, sources: np.ndarray, hole: np.ndarray, *,
                radius_cells: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``hole`` cells that a sparse surface covers, and their heights.

    Parameters
    ----------
    heights : (rows, cols) float32 array, metres
        The render cells' heights (read where ``sources``).
    sources : (rows, cols) bool array
        The cells of object samples of sparse surfaces (:func:`sparse_samples`).
    hole : (rows, cols) bool array
        The holes the fill would fill otherwise.
    radius_cells : float, render cells
        ``sparse_surface_m`` in cells.

    Returns
    -------
    rows, cols : (k,) int arrays
        The hole cells with at least :data:`SPARSE_MIN_SAMPLES` source cells within
        ``radius_cells`` (a square window), whose heights spread at most
        :data:`SPARSE_SPREAD_M`.
    values : (k,) float32 array, metres
        Their heights: the source cells' mean there.
    """
    r = int(round(radius_cells))
    if r < 1 or not sources.any():
        none = np.zeros(0, dtype=np.int64)
        return none, none, np.zeros(0, dtype=np.float32)
    count, mean, spread = _window_stats(sources, heights, (2 * r + 1, 2 * r + 1))
    rows, cols = np.nonzero(hole & (count >= SPARSE_MIN_SAMPLES) & (spread <= SPARSE_SPREAD_M))
    return rows, cols, mean[rows, cols]


def _window_sum(values: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """The sum of ``values`` (a mask counts its cells) over each cell's window of ``size``,
    none beyond the edge, as float32."""
    return cv2.boxFilter(values.astype(np.float32, copy=False), cv2.CV_32F, size,
                         normalize=False, borderType=cv2.BORDER_CONSTANT)


def _window_stats(mask: np.ndarray, values: np.ndarray, size: tuple[int, int]
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """In each cell's window of ``size``: how many of ``mask``'s cells, their ``values``'
    mean and standard deviation (float32; 0 where none)."""
    picked = np.where(mask, values, 0).astype(np.float32)
    count = _window_sum(mask, size)
    some = np.maximum(count, 1)
    mean = _window_sum(picked, size) / some
    spread = np.sqrt(np.maximum(_window_sum(picked * picked, size) / some - mean ** 2, 0))
    return count, mean, spread
