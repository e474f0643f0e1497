"""Plain mask helpers: boxes, padding, dilation, connected parts and their tallies.

The view and the steps share these; none of them knows what a mask stands for. Each works on
the mask's bounding box where it can (the masks are mostly a small part of their image), and
the per-label tallies run as one compiled pass where numba is installed
(:mod:`skelgrasp.compiled`).
"""

from __future__ import annotations

import cv2
import numpy as np

from skelgrasp import compiled


def as_cells(mask: np.ndarray) -> np.ndarray:
    """A mask as OpenCV's 0/1 cells.

    Parameters
    ----------
    mask
        ``H x W`` mask, bool or any other dtype.

    Returns
    -------
    ``H x W`` uint8, 1 where ``mask`` is set: a bool mask read in place (no copy), any other
    one's nonzero cells as 1.
    """
    return np.asarray(mask, dtype=bool).view(np.uint8)


Box = tuple[slice, slice]
"""Rows and columns of a part of an image (from :func:`box_of`: both with a start)."""


def bounding_rect(mask: np.ndarray, *, within: Box | None = None
                  ) -> tuple[int, int, int, int]:
    """OpenCV's bounding rectangle of the mask's set cells.

    Parameters
    ----------
    mask
        ``H x W`` bool.
    within
        A box known to hold all the set cells, the only part scanned (a fraction of the cost
        where the mask covers a sliver of the view).

    Returns
    -------
    ``(x, y, w, h)`` cells (all 0 for an empty mask).
    """
    if within is None:
        return cv2.boundingRect(as_cells(mask))
    x, y, w, h = cv2.boundingRect(as_cells(mask[within]))
    return (x + within[1].start, y + within[0].start, w, h) if w else (0, 0, 0, 0)


def box_of(mask: np.ndarray, pad: int, *, even: bool = False, within: Box | None = None
           ) -> Box | None:
    """The mask's bounding box grown by ``pad`` cells (clipped to the mask).

    Parameters
    ----------
    mask
        ``H x W`` bool.
    pad
        Cells added on every side.
    even
        The box starts on an even row and column. OpenCV labels parts in the order its
        2 x 2 block scan meets them, so on such a box a labelling numbers the parts as on the
        whole image.
    within
        As in :func:`bounding_rect`.

    Returns
    -------
    The box's rows and columns (:data:`Box`), or None for an empty mask.
    """
    x, y, w, h = bounding_rect(mask, within=within)
    if w == 0:
        return None
    top, left = max(y - pad, 0), max(x - pad, 0)
    if even:
        top, left = top - top % 2, left - left % 2
    return (slice(top, min(y + h + pad, mask.shape[0])),
            slice(left, min(x + w + pad, mask.shape[1])))


def dilated(mask: np.ndarray, kernel: np.ndarray, *, within: Box | None = None
            ) -> np.ndarray:
    """The mask dilated by ``kernel``, computed on the mask's box grown by half the kernel.

    The dilation reaches no farther, and the image's edge is the same edge: a fraction of the
    cost where the mask is a small part.

    Parameters
    ----------
    mask
        ``H x W`` bool.
    kernel
        A structuring element of odd size (uint8, centred).
    within
        As in :func:`bounding_rect`.

    Returns
    -------
    ``H x W`` bool.
    """
    out = np.zeros(mask.shape, dtype=bool)
    box = box_of(mask, max(kernel.shape) // 2, within=within)
    if box is not None:
        out[box] = cv2.dilate(mask[box].view(np.uint8), kernel).view(bool)
    return out


def padded(image: np.ndarray, width: int = 1, value: float = 0) -> np.ndarray:
    """A 2-D image with a border of ``value``: ``np.pad`` with a constant, through OpenCV (a
    tenth of its cost on the small images of the steps).

    Parameters
    ----------
    image
        ``H x W``, bool, uint8, int32 or float.
    width
        The border's width, cells.
    value
        The border's value.

    Returns
    -------
    ``(H + 2 width) x (W + 2 width)``, the image's dtype.
    """
    if image.dtype == bool:
        return padded(image.view(np.uint8), width, value).view(bool)
    return cv2.copyMakeBorder(image, width, width, width, width, cv2.BORDER_CONSTANT,
                              value=value)


def largest_part(mask: np.ndarray, *, within: Box | None = None) -> np.ndarray:
    """The largest 8-connected part of the mask (ties: the lowest label, numbered as on the
    whole image).

    Parameters
    ----------
    mask
        ``H x W`` bool.
    within
        As in :func:`bounding_rect`.

    Returns
    -------
    ``H x W`` bool (the mask itself where it has at most one part).
    """
    box = box_of(mask, 0, even=True, within=within)
    if box is None:
        return mask
    count, labels = cv2.connectedComponents(as_cells(mask[box]), connectivity=8)
    if count <= 2:
        return mask
    keep = 1 + int(np.argmax(part_areas(labels, count)[1:]))
    out = np.zeros(mask.shape, dtype=bool)
    out[box] = labels == keep
    return out


def part_areas(labels: np.ndarray, count: int) -> np.ndarray:
    """Cells per label of a labelling.

    OpenCV's ``connectedComponentsWithStats`` costs several times the labelling itself; a
    count is all most callers need.

    Parameters
    ----------
    labels
        ``H x W`` int32 labels from ``cv2.connectedComponents``.
    count
        The labels' count, with the background.

    Returns
    -------
    ``(count,)`` int64 cells per label (more where ``labels`` holds larger ones).
    """
    if compiled.enabled():
        return _part_areas_loop(labels, count)
    return np.bincount(labels.ravel(), minlength=count)


@compiled.kernel
def _part_areas_loop(labels: np.ndarray, count: int) -> np.ndarray:
    """:func:`part_areas` in one pass over the labels (:mod:`skelgrasp.compiled`; NumPy's
    bincount first copies them to 64 bits). The background, most of an image, is counted
    in a register: one count in memory for a run of a label waits for the one before."""
    areas = np.zeros(max(count, labels.max() + 1 if labels.size else 0), dtype=np.int64)
    background = 0
    for label in labels.ravel():
        if label == 0:
            background += 1
        else:
            areas[label] += 1
    areas[0] += background
    return areas


def part_summary(labels: np.ndarray, count: int, covered: np.ndarray, objects: np.ndarray,
                 heights_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per label of a labelling, its cells, those of them covered, and its highest object
    height.

    Parameters
    ----------
    labels
        ``H x W`` int32 labels (``cv2.connectedComponents``).
    count
        The labels' count, with the background.
    covered, objects
        ``H x W`` bool.
    heights_m
        ``H x W`` float32 metres, finite where ``objects``.

    Returns
    -------
    ``(count,)`` int64 cells, ``(count,)`` int64 cells ``covered``, and ``(count,)`` float32
    the highest of ``heights_m`` over the label's ``objects`` cells (metres; -inf for none).
    """
    if compiled.enabled():
        return _part_summary_loop(labels, count, covered, objects, heights_m)
    top = np.full(count, -np.inf, dtype=np.float32)
    # Finite heights: maximum.at is fmax.at's equal at a fraction of its cost.
    np.maximum.at(top, labels[objects], heights_m[objects])
    return part_areas(labels, count), np.bincount(labels[covered], minlength=count), top


@compiled.kernel
def _part_summary_loop(labels: np.ndarray, count: int, covered: np.ndarray,
                       objects: np.ndarray, heights_m: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`part_summary` in one pass over the labels (:mod:`skelgrasp.compiled`)."""
    areas = np.zeros(count, dtype=np.int64)
    seen = np.zeros(count, dtype=np.int64)
    top = np.full(count, -np.inf, dtype=np.float32)
    for r in range(labels.shape[0]):
        for c in range(labels.shape[1]):
            label = labels[r, c]
            areas[label] += 1
            if covered[r, c]:
                seen[label] += 1
            if objects[r, c] and heights_m[r, c] > top[label]:
                top[label] = heights_m[r, c]
    return areas, seen, top


def part_extents(labels: np.ndarray, count: int, wanted: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Per label of a labelling, the rows and the columns its cells span.

    Parameters
    ----------
    labels
        ``H x W`` int32 labels (``cv2.connectedComponents``).
    count
        The labels' count, with the background.
    wanted
        ``(count,)`` bool, the labels to measure.

    Returns
    -------
    ``(count,)`` int64 rows and ``(count,)`` int64 columns, cells (0 for a label not wanted
    or without cells).
    """
    if compiled.enabled():
        return _part_extents_loop(labels, count, wanted)
    cols, rows = cv2.findNonZero(np.take(wanted, labels).view(np.uint8)).reshape(-1, 2).T
    which = labels[rows, cols]
    extent = []
    for coords in (rows, cols):
        low = np.full(count, np.iinfo(np.int64).max)
        high = np.full(count, -1)
        np.minimum.at(low, which, coords)
        np.maximum.at(high, which, coords)
        extent.append(np.maximum(high - low + 1, 0))
    return extent[0], extent[1]


@compiled.kernel
def _part_extents_loop(labels: np.ndarray, count: int, wanted: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`part_extents` in one pass over the labels (:mod:`skelgrasp.compiled`; the
    NumPy code makes a list of the wanted cells first)."""
    top = np.full(count, labels.shape[0], dtype=np.int64)
    bottom = np.full(count, -1, dtype=np.int64)
    left = np.full(count, labels.shape[1], dtype=np.int64)
    right = np.full(count, -1, dtype=np.int64)
    for r in range(labels.shape[0]):
        for c in range(labels.shape[1]):
            label = labels[r, c]
            if wanted[label]:
                top[label] = min(top[label], r)
                bottom[label] = max(bottom[label], r)
                left[label] = min(left[label], c)
                right[label] = max(right[label], c)
    return np.maximum(bottom - top + 1, 0), np.maximum(right - left + 1, 0)


def filled_from(mask: np.ndarray, seed: tuple[int, int]) -> np.ndarray:
    """The cells of the mask 4-connected to its cell ``seed``: a flood fill, which costs a
    fraction of labelling every part.

    Parameters
    ----------
    mask
        ``H x W`` bool.
    seed
        ``(row, column)`` of a set cell.

    Returns
    -------
    ``H x W`` bool.
    """
    flood = np.zeros((mask.shape[0] + 2, mask.shape[1] + 2), dtype=np.uint8)
    cv2.floodFill(mask.view(np.uint8), flood, (seed[1], seed[0]), 1, 0, 0,
                  flags=4 | (1 << 8) | cv2.FLOODFILL_MASK_ONLY)
    return flood[1:-1, 1:-1].view(bool)
