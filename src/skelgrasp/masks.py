"""Plain mask helpers: boxes, padding, dilation, connected parts and their tallies.

The view and the steps share these; none of them knows what a mask stands for. Each works on
the mask's bounding box where it can (the masks are mostly a small part of their image), and
the per-label tallies are one compiled pass each (``_masks.pyx``).
"""

from __future__ import annotations

import cv2
import numpy as np

from skelgrasp import _masks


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
    # (Contiguous rows: the kernels' loops run along them in SIMD lanes.)
    return _masks.part_areas(np.ascontiguousarray(labels), count)


def relabelled(labels: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Each cell's label mapped through ``table``: ``table[labels]`` in one compiled pass.

    Parameters
    ----------
    labels
        ``H x W`` int32 labels, each a valid index of ``table`` (not checked).
    table
        ``(n,)`` integers, the new label of each label.

    Returns
    -------
    ``H x W`` int32.
    """
    return _masks.relabelled(np.ascontiguousarray(labels, dtype=np.int32),
                             np.ascontiguousarray(table, dtype=np.int32))


def part_maxima(labels: np.ndarray, values: np.ndarray, count: int) -> np.ndarray:
    """The largest value on each part of a labelling (SciPy's ``ndimage.maximum`` sorts all
    the cells first).

    Parameters
    ----------
    labels
        ``H x W`` int32 labels, 0 for the background.
    values
        ``H x W`` int32 or float32 values (a NaN is never the largest).
    count
        The labels' count, with the background.

    Returns
    -------
    ``(count - 1,)`` of the values' dtype: the largest value of labels 1 to ``count - 1``
    (the dtype's lowest for a label with no cells).
    """
    return _masks.part_maxima(np.ascontiguousarray(labels, dtype=np.int32),
                              np.ascontiguousarray(values), count)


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
    labels, covered, objects, heights_m = (np.ascontiguousarray(a) for a in (
        labels, as_cells(covered), as_cells(objects), heights_m))
    return _masks.part_summary(labels, count, covered, objects, heights_m)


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
    return _masks.part_extents(labels, count, as_cells(wanted))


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
