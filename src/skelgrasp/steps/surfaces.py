"""A heap's region cut into the surfaces of its objects: at depth steps, folds and necks.

Objects in a full bin touch and overlap, and the view sees one raised region where a person
sees a dozen items. Their surfaces part where the height steps (one lies on another), where
the surface folds (two packages meet at an angle, a box's edge) and where the region narrows
to a neck (two items touch at a corner). The region is cut at the first two, and each piece
is then cut at its necks by its cores: what an erosion leaves of it. Every piece grows back
over the cut cells beside it where the surface runs on (a flank joins the top it falls from,
a step's foot the surface it lies on), so that each object keeps its outline. NumPy,
SciPy and OpenCV on the view's cells, and one compiled pass for the growth.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from scipy import ndimage

from skelgrasp.masks import Box, box_of, part_areas, part_maxima, relabelled
from skelgrasp.morphology import erode_ellipse
from skelgrasp.steps import _surfaces

NORMAL_SIGMA_M = 0.00225
"""The heights are smoothed by a Gaussian this wide before their normals are taken (a
sensor's depth is noisy from cell to cell; a fold is centimetres long)."""

FOLD_SPAN_M = 0.006
"""A fold is measured between normals this far apart (twice the smoothing's reach, so that
the turn shows whole)."""

GROW_BACK_M = 0.01
"""A piece grows back over cut cells up to this far from it."""


def surface_parts(mask: np.ndarray, heights_m: np.ndarray, *, resolution_m: float,
                  step_m: float, fold_rad: float, neck_m: float,
                  within: Box | None = None) -> list[np.ndarray]:
    """The surfaces of the objects in a region of the view, each a mask, highest first:
    :func:`parts_of` the region by its :func:`surface_labels` (the parameters are theirs).

    Parameters
    ----------
    mask : (H, W) bool array
        The region's cells.
    heights_m : (H, W) float array, metres
        Heights above the support (NaN where nothing was seen).
    resolution_m : float, metres
        The cells' size.
    step_m : float, metres
        The least step that cuts (0: none).
    fold_rad : float, radians
        The least turn of the surface's normal that cuts (0: none).
    neck_m : float, metres
        The erosion's radius that finds necks (0: none).
    within : Box, optional
        A box that holds the region.

    Returns
    -------
    list of (H, W) bool arrays
        The surfaces, highest first (:func:`parts_of`).
    """
    labels = surface_labels(mask, heights_m, resolution_m=resolution_m, step_m=step_m,
                            fold_rad=fold_rad, neck_m=neck_m, within=within)
    return parts_of(labels, mask, heights_m)


def surface_labels(mask: np.ndarray, heights_m: np.ndarray, *, resolution_m: float,
                   step_m: float, fold_rad: float, neck_m: float,
                   within: Box | None = None) -> np.ndarray:
    """The cells of a region of the view numbered by the object surface they lie on.

    Parameters
    ----------
    mask
        ``H x W`` bool, the region's cells (a view's object cells: every object at once).
    heights_m
        ``H x W`` float heights above the support, metres (NaN where nothing was seen).
    resolution_m
        The cells' size, metres.
    step_m
        A cell whose 8-neighbour in the region stands more than this higher lies at the foot
        of a step, and is cut (as :func:`skelgrasp.steps.region.step_parts` cuts; 0: no
        steps cut).
    fold_rad
        A cell where the surface's normal turns by more than this over
        :data:`FOLD_SPAN_M` is cut (0: no folds cut).
    neck_m
        Each piece is eroded by a disc of this radius; where the erosion leaves two or more
        cores, the piece is cut between them, each cell to its nearest core (0: no necks
        cut). Limbs narrower than twice this (a bar, an L's arms, a ring) leave no core.
    within
        A box that holds the region (as in :func:`skelgrasp.masks.bounding_rect`).

    Returns
    -------
    ``H x W`` int32: each cell's surface, numbered from 1; 0 outside the region and on the
    cut cells no surface grew back over.
    """
    labels = np.zeros(mask.shape, dtype=np.int32)
    box = box_of(mask, 1, within=within)
    if box is None:
        return labels
    inside = mask[box] & np.isfinite(heights_m[box])
    h = np.where(inside, heights_m[box], np.nan).astype(np.float32)
    cut = np.zeros(inside.shape, dtype=bool)
    if step_m > 0:
        low = np.where(inside, h, -np.inf).astype(np.float32)
        with np.errstate(invalid="ignore"):
            cut |= inside & (cv2.dilate(low, np.ones((3, 3), np.uint8)) - low > step_m)
    if fold_rad > 0:
        cut |= _folds(h, inside, resolution_m=resolution_m, fold_rad=fold_rad)
    pieces = _without_slivers(_labels(inside & ~cut),
                              min_width_cells=_span_cells(resolution_m) / 2)
    if neck_m > 0:
        pieces = _necks_cut(pieces, radius_cells=neck_m / resolution_m)
    labels[box] = _grown_back(pieces, h, inside, reach_cells=GROW_BACK_M / resolution_m,
                              step_m=step_m)
    return labels


def parts_of(labels: np.ndarray, mask: np.ndarray, heights_m: np.ndarray
             ) -> list[np.ndarray]:
    """A region's parts by ``labels`` (:func:`surface_labels`, made for it or for cells that
    hold it), each an ``H x W`` bool mask, ordered by their highest cell (ties: the first in
    row order); ``[mask]`` where it holds one surface or none, ``[]`` for an empty one.

    Parameters
    ----------
    labels : (H, W) int array
        Cells numbered by surface (0: none).
    mask : (H, W) bool array
        The region.
    heights_m : (H, W) float array, metres
        Heights above the support (NaN where nothing was seen).

    Returns
    -------
    list of (H, W) bool arrays
        The parts, highest first.
    """
    box = box_of(mask, 0)
    if box is None:
        return []
    inside = mask[box]
    pieces = np.where(inside, labels[box], 0)
    cells = np.flatnonzero(pieces.ravel())
    numbers = pieces.ravel()[cells]
    if numbers.size == 0 or numbers.min() == numbers.max():
        return [mask]
    heights = np.nan_to_num(heights_m[box].ravel()[cells], nan=-np.inf)
    by_height = numbers[np.lexsort((cells, -heights))]
    firsts = np.unique(by_height, return_index=True)[1]
    parts = []
    for label in by_height[np.sort(firsts)]:
        part = np.zeros(mask.shape, dtype=bool)
        part[box] = pieces == label
        parts.append(part)
    return parts


def _span_cells(resolution_m: float) -> int:
    """:data:`FOLD_SPAN_M` in whole cells, even (a cell lies midway), at least 2."""
    return max(2, 2 * round(FOLD_SPAN_M / resolution_m / 2))


def _folds(h: np.ndarray, inside: np.ndarray, *, resolution_m: float, fold_rad: float
           ) -> np.ndarray:
    """Bool: cells where the smoothed surface's normals :data:`FOLD_SPAN_M` apart, on
    either side of the cell (along a row, a column or a diagonal), differ by more than
    ``fold_rad``."""
    sigma = NORMAL_SIGMA_M / resolution_m
    weight = cv2.GaussianBlur(inside.astype(np.float32), (0, 0), sigma)
    total = cv2.GaussianBlur(np.where(inside, h, 0).astype(np.float32), (0, 0), sigma)
    with np.errstate(invalid="ignore", divide="ignore"):
        smooth = np.where(inside, total / weight, 0).astype(np.float32)
    # Sobel's 3 x 3 kernels sum eight times the step between cells.
    gx = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3) / np.float32(8 * resolution_m)
    gy = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3) / np.float32(8 * resolution_m)
    # Cells beside the region's rim (or the box's edge) see the zeros outside it through
    # the gradient's kernel: their normals are not taken.
    known = cv2.erode(inside.view(np.uint8), np.ones((5, 5), np.uint8),
                      borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return _surfaces.folds(gx, gy, known, np.ascontiguousarray(inside).view(np.uint8),
                           _span_cells(resolution_m) // 2, np.float32(math.cos(fold_rad)))


def _labels(cells: np.ndarray) -> np.ndarray:
    """The 4-connected parts of ``cells``, numbered from 1 (0: none)."""
    return cv2.connectedComponents(cells.view(np.uint8), connectivity=4)[1]


def _without_slivers(pieces: np.ndarray, *, min_width_cells: float) -> np.ndarray:
    """``pieces`` less those no more than ``min_width_cells`` from their rim anywhere (a
    strip between a step's foot and the fold about it, which is the surface beside it, not
    an object): their cells go to the pieces beside them (:func:`_grown_back`)."""
    count = int(pieces.max())
    if count == 0:
        return pieces
    apart = cv2.distanceTransform((pieces > 0).view(np.uint8), cv2.DIST_L2, 3)
    widest = np.zeros(count + 1, dtype=np.float32)
    widest[1:] = part_maxima(pieces, apart, count + 1)
    kept = widest > min_width_cells
    kept[0] = False
    return relabelled(pieces, np.where(kept, np.arange(count + 1), 0))


def _necks_cut(pieces: np.ndarray, *, radius_cells: float) -> np.ndarray:
    """``pieces`` with each cut between its cores (what an erosion by a disc of
    ``radius_cells`` leaves of it, 8-connected), where it has two or more: every cell of
    it goes to its nearest core; a piece with one core or none stays whole."""
    cores = erode_ellipse(pieces > 0, 2 * max(1, round(radius_cells)) + 1)
    # A core lies within one piece (an erosion never joins pieces): number them apart.
    count, core_labels = cv2.connectedComponents(cores, connectivity=8)
    if count <= 1:
        return pieces
    piece_of_core = part_maxima(core_labels, pieces.astype(np.int32), count)
    cores_per_piece = np.bincount(piece_of_core, minlength=int(pieces.max()) + 1)
    split = relabelled(pieces, cores_per_piece >= 2) > 0
    if not split.any():
        return pieces
    # Each cell of a piece with several cores takes its nearest core's number (new numbers
    # after the pieces' own); the lookups are made at those cells alone.
    rows, cols = np.nonzero(split)
    core_at = core_labels[_nearest_cells(core_labels > 0, rows, cols)]
    # The nearest core may lie across a gap, in another piece: such cells stay as they were.
    right = piece_of_core[core_at - 1] == pieces[rows, cols]
    out = pieces.astype(np.int32)
    out[rows[right], cols[right]] = int(pieces.max()) + core_at[right]
    return _renumbered(out, int(pieces.max()) + count)


def _nearest_cells(features: np.ndarray, rows: np.ndarray, cols: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The nearest cell of ``features`` (bool) to each cell at ``rows``, ``cols`` (a
    feature lies in their box), as the Euclidean distance transform picks it; the
    transform runs on their box grown by the farthest of them from a feature in it,
    which holds every feature nearer (the view's box is several times larger)."""
    top, bottom, left, right = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1

    def within(r0: int, r1: int, c0: int, c1: int) -> tuple[np.ndarray, np.ndarray]:
        index = ndimage.distance_transform_edt(~features[r0:r1, c0:c1], return_distances=False,
                                               return_indices=True)
        return index[0][rows - r0, cols - c0] + r0, index[1][rows - r0, cols - c0] + c0

    near_rows, near_cols = within(top, bottom, left, right)
    reach = math.ceil(math.sqrt(float(np.max((near_rows - rows) ** 2 + (near_cols - cols) ** 2))))
    height, width = features.shape
    return within(max(top - reach, 0), min(bottom + reach, height), max(left - reach, 0),
                  min(right + reach, width))


def _grown_back(pieces: np.ndarray, h: np.ndarray, inside: np.ndarray, *,
                reach_cells: float, step_m: float) -> np.ndarray:
    """``pieces`` grown over the region's cut cells (``inside`` and in no piece), a cell a
    round for ``reach_cells`` rounds: each free cell beside pieces joins the one whose
    neighbouring cell's height is nearest its own, if within ``step_m`` of it (the surface
    runs on: a flank joins the top it falls from, a step's foot the surface it lies on).
    One compiled pass a round (:func:`skelgrasp.steps._surfaces.grown_back`)."""
    seen_h = np.where(np.isfinite(h), h, np.inf).astype(np.float32)
    return _surfaces.grown_back(np.ascontiguousarray(pieces, dtype=np.int32), seen_h,
                                np.ascontiguousarray(inside).view(np.uint8),
                                math.ceil(reach_cells), np.float32(step_m))


def _renumbered(labels: np.ndarray, count: int) -> np.ndarray:
    """``labels`` (int32, non-negative, below ``count``) with their numbers made 1, 2, ...
    in their order (0 stays 0): a count of each number in place of a sort of all the
    cells."""
    present = part_areas(labels, count) > 0
    present[0] = True
    return relabelled(labels, np.cumsum(present) - 1)
