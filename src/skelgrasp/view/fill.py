"""Fill: the view's cells that no camera sample fell in.

Gaps of a cell or two between samples take their highest seen neighbour. Holes inside the
support's area are shadows (filled with the top of what could hide there,
:mod:`skelgrasp.view.shadows`), dropouts (the rim's lowest height: the support beside an
object) or an object's cavity (its rim's lowest height too). Holes outside the support's area
stay unknown.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from skelgrasp import compiled
from skelgrasp.masks import padded
from skelgrasp.view.render import UNSEEN_M


def fill(heights: np.ndarray, area: np.ndarray,
          shadow_top: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None, *,
          object_height_m: float, reach: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fill sampling gaps with their highest seen neighbour; then holes inside ``area``.

    A hole cell in an occlusion shadow may hide anything up to the line of sight: it is filled
    with the highest of its heights (every :data:`.shadows.SHADOW_STEP_M` up to the highest
    seen) at which the camera's view is blocked (``shadow_top``), plus a step. Behind an
    object that is a ramp from its top down to the support. (Filling shadows with the support
    instead lands fingers on hidden neighbours and on the far side of round objects: in the
    simulator, tilted 30 degrees, clutter success fell from 91 to 84 %.) A hole the camera
    sees down to the support is a dropout, and a hole ringed by one object alone is its
    cavity: both take their rim's lowest height.

    Parameters
    ----------
    heights
        ``rows x cols`` float32 render cells, metres above the support
        (:data:`.render.UNSEEN_M` where unseen).
    area
        ``rows x cols`` bool, the render cells over the support's area: holes elsewhere stay
        unseen.
    shadow_top
        The top of the hidden space at render cells (rows, columns, the highest level to try;
        :meth:`.shadows.Sightlines.top`), or None to fill shadows like dropouts.
    object_height_m
        The frame's object height, metres.
    reach
        ``rows x cols`` bool, the render cells within a gripper's reach of an object: shadows
        beyond it (where no finger or palm can come) are filled like dropouts.

    Returns
    -------
    The ``rows x cols`` float32 heights (metres), the cells filled either way, and those filled
    as shadows (bool).
    """
    out, seen, gap, hole = (_gaps_loop if compiled.enabled() else _gaps)(heights, area)
    filled = gap.copy()
    shadowed = np.zeros_like(filled)
    if not hole.any():
        return out, filled, shadowed
    count, labels = cv2.connectedComponents(hole.view(np.uint8), connectivity=4)
    n_parts, parts = cv2.connectedComponents((seen & (out > object_height_m)).view(np.uint8),
                                             connectivity=8)
    hole_rows, hole_cols, value, asked, rim_top = (
        _holes_compiled if compiled.enabled() else _holes)(
        seen, (labels, count), out, (parts, n_parts), np.float32(object_height_m), reach)
    if shadow_top is not None and asked.size:
        # Every height from the support up to the hole's highest rim, in steps: a cell may
        # be hidden by a near object low down and by a taller one behind it higher up.
        rows, cols = hole_rows[asked], hole_cols[asked]
        highest = shadow_top(rows, cols, rim_top)
        shadow = highest > 0
        value[asked[shadow]] = highest[shadow]
        shadowed[rows[shadow], cols[shadow]] = True
    (_filled_in_loop if compiled.enabled() else _filled_in)(out, filled, hole_rows, hole_cols,
                                                            value)
    return out, filled, shadowed


def _filled_in(out: np.ndarray, filled: np.ndarray, rows: np.ndarray, cols: np.ndarray,
               value: np.ndarray) -> None:
    """The cells at ``rows``, ``cols`` whose ``value`` is finite take it in ``out`` and are
    flagged in ``filled`` (both in place)."""
    fill = np.isfinite(value)
    out[rows[fill], cols[fill]] = value[fill]
    filled[rows[fill], cols[fill]] = True


@compiled.kernel
def _filled_in_loop(out: np.ndarray, filled: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                    value: np.ndarray) -> None:
    """:func:`_filled_in` one cell at a time (:mod:`skelgrasp.compiled`)."""
    for k in range(value.size):
        if np.isfinite(value[k]):
            out[rows[k], cols[k]] = value[k]
            filled[rows[k], cols[k]] = True


def _gaps(heights: np.ndarray, area: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`fill`'s sampling gaps (unseen cells with at least 3 seen of their 3 x 3)
    filled with their highest seen neighbour: the heights, the cells seen or filled so, the
    gap cells, and the holes left inside ``area``."""
    seen = heights > UNSEEN_M / 2
    # (Counted in 16-bit integers: exact, as the float sums of 0 and 1 were, and quicker.)
    count = cv2.boxFilter(seen.view(np.uint8), cv2.CV_16U, (3, 3), normalize=False,
                          borderType=cv2.BORDER_CONSTANT)
    gap = ~seen & (count >= 3)
    out = np.where(gap, cv2.dilate(heights, np.ones((3, 3), np.uint8)), heights)
    seen = seen | gap
    return out, seen, gap, ~seen & area


@compiled.kernel
def _gaps_loop(heights: np.ndarray, area: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_gaps` in two passes (:mod:`skelgrasp.compiled`): per row, each cell's seen
    count and highest height over its row's three, over shifted views of the row; then
    per cell, those of the rows above and below (none beyond the edge) with its own. Loops
    the compiler vectorises."""
    rows, cols = heights.shape
    unseen = np.float32(UNSEEN_M / 2)
    count = np.empty((rows, cols), dtype=np.uint8)
    top = np.empty((rows, cols), dtype=np.float32)
    for r in range(rows):
        row, row_count, row_top = heights[r], count[r], top[r]
        for c in range(cols):
            row_count[c], row_top[c] = np.uint8(row[c] > unseen), row[c]
        left, right = row[:cols - 1], row[1:]
        inner_count, inner_top = row_count[1:], row_top[1:]
        for c in range(cols - 1):
            inner_count[c] += np.uint8(left[c] > unseen)
            inner_top[c] = max(inner_top[c], left[c])
        for c in range(cols - 1):
            row_count[c] += np.uint8(right[c] > unseen)
            row_top[c] = max(row_top[c], right[c])
    out = np.empty((rows, cols), dtype=np.float32)
    seen_out = np.empty((rows, cols), dtype=np.bool_)
    gap = np.empty((rows, cols), dtype=np.bool_)
    hole = np.empty((rows, cols), dtype=np.bool_)
    no_count = np.zeros(cols, dtype=np.uint8)
    no_top = np.full(cols, -np.inf, dtype=np.float32)
    for r in range(rows):
        up_count, up_top = (count[r - 1], top[r - 1]) if r > 0 else (no_count, no_top)
        down_count, down_top = ((count[r + 1], top[r + 1]) if r + 1 < rows
                                else (no_count, no_top))
        mid_count, mid_top, row, row_area = count[r], top[r], heights[r], area[r]
        row_out, row_seen, row_gap, row_hole = out[r], seen_out[r], gap[r], hole[r]
        for c in range(cols):
            seen = row[c] > unseen
            filled = (~seen) & (mid_count[c] + up_count[c] + down_count[c] >= 3)
            highest = max(mid_top[c], max(up_top[c], down_top[c]))
            row_out[c] = highest if filled else row[c]
            row_gap[c] = filled
            row_seen[c] = seen | filled
            row_hole[c] = (~(seen | filled)) & row_area[c]
    return out, seen_out, gap, hole


Labelling = tuple[np.ndarray, int]
"""Labels from ``cv2.connectedComponents`` (int32) and their count, with the background."""


def _holes(seen: np.ndarray, hole_labels: Labelling, out: np.ndarray,
           part_labels: Labelling, object_height: np.float32, reach: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`fill`'s holes (``hole_labels``, 4-connected) as index lists in row order:
    their cells' rows and columns, the lowest height on each cell's hole's rim (float32; inf
    for none), and of the cells ``reach`` holds outside a cavity, the indices and the highest
    rim height (float64): what may hide in a shadow.

    ``part_labels`` labels the raised cells above ``object_height``: a hole ringed by one part
    alone and no support is its cavity."""
    (labels, count), (parts, n_parts) = hole_labels, part_labels
    # Each rim cell (seen, beside a hole) takes the label of a hole it touches: the largest
    # label around it. Rims and holes are a small share of the cells: from here on only
    # their cells are handled, as index lists (in row order, as boolean indexing gives).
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
    # A hole ringed by one object alone and no support is its cavity (a mug's inside, seen
    # past its near rim): left to the finger as a hollow the object holds open.
    objects_around = _distinct_pairs(near, parts[rim_rows, rim_cols], count, n_parts)
    support_around = np.bincount(near[rim_out <= object_height], minlength=count)
    cavity = (objects_around == 1) & (support_around == 0)
    hole_rows, hole_cols = np.nonzero(hole)
    hole_labels = labels[hole_rows, hole_cols]
    asked = np.flatnonzero(~cavity[hole_labels] & reach[hole_rows, hole_cols])
    return (hole_rows, hole_cols, lowest[hole_labels], asked,
            rim_top[hole_labels[asked]].astype(float))


def _holes_compiled(seen: np.ndarray, hole_labels: Labelling, out: np.ndarray,
                    part_labels: Labelling, object_height: np.float32, reach: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_holes` through the compiled loops (:mod:`skelgrasp.compiled`): the largest
    label around each cell, then the holes and their rims."""
    return _holes_loop(seen, hole_labels, _largest_around_loop(hole_labels[0]), out,
                       part_labels, object_height, reach)


@compiled.kernel
def _largest_around_loop(labels: np.ndarray) -> np.ndarray:
    """The largest label in each cell's 3 x 3 window, in a row pass and a column pass
    (:mod:`skelgrasp.compiled`)."""
    rows, cols = labels.shape
    # (Both passes run over shifted views of whole rows: loops the compiler vectorises. At
    # the top and the bottom the row itself stands in for the missing one, which a maximum
    # does not notice.)
    across = np.empty((rows, cols), dtype=labels.dtype)
    for r in range(rows):
        row, out_row = labels[r], across[r]
        for c in range(cols):
            out_row[c] = row[c]
        left, right, inner = row[:cols - 1], row[1:], out_row[1:]
        for c in range(cols - 1):
            inner[c] = max(inner[c], left[c])
        for c in range(cols - 1):
            out_row[c] = max(out_row[c], right[c])
    near = np.empty((rows, cols), dtype=labels.dtype)
    for r in range(rows):
        up, mid, down = across[max(r - 1, 0)], across[r], across[min(r + 1, rows - 1)]
        out_row = near[r]
        for c in range(cols):
            out_row[c] = max(max(up[c], mid[c]), down[c])
    return near


@compiled.kernel
def _holes_loop(seen: np.ndarray, hole_labels: Labelling, near: np.ndarray, out: np.ndarray,
                part_labels: Labelling, object_height: np.float32, reach: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_holes` in passes over the cells (:mod:`skelgrasp.compiled`), given the
    largest label around each cell (``near``, :func:`_largest_around_loop`): the rim cells
    (seen, a hole beside them) in one scan with the hole cells (what is taken of the rim
    does not depend on its order), the distinct parts around each hole marked in a table
    (or sorted, as in :func:`_distinct_pairs`)."""
    (labels, count), (parts, n_parts) = hole_labels, part_labels
    rows, cols = labels.shape
    n_hole = n_rim = 0
    for r in range(rows):  # (counted without branches: a loop the compiler vectorises)
        row_labels, row_seen, row_near = labels[r], seen[r], near[r]
        for c in range(cols):
            in_hole = row_labels[c] > 0
            n_hole += in_hole
            n_rim += (~in_hole) & row_seen[c] & (row_near[c] > 0)
    hole_rows = np.empty(n_hole, dtype=np.int64)
    hole_cols = np.empty(n_hole, dtype=np.int64)
    lowest = np.full(count, np.inf, dtype=np.float32)
    rim_top = np.zeros(count, dtype=np.float32)
    support_around = np.zeros(count, dtype=np.int64)
    codes = np.empty(n_rim, dtype=np.int64)
    k = i = 0
    for r in range(rows):
        for c in range(cols):
            if labels[r, c] > 0:
                hole_rows[k], hole_cols[k] = r, c
                k += 1
            elif seen[r, c] and near[r, c] > 0:
                label = near[r, c]
                height = out[r, c]
                lowest[label] = min(lowest[label], height)
                rim_top[label] = max(rim_top[label], height)
                if height <= object_height:
                    support_around[label] += 1
                codes[i] = label * n_parts + parts[r, c]
                i += 1
    lowest[0] = np.inf
    objects_around = np.zeros(count, dtype=np.int64)
    if count * n_parts <= PAIR_TABLE_CELLS:
        table = np.zeros(count * n_parts, dtype=np.bool_)
        for code in codes:
            if code % n_parts > 0 and not table[code]:
                table[code] = True
                objects_around[code // n_parts] += 1
    else:
        codes = np.sort(codes)
        for i in range(n_rim):
            if (i == 0 or codes[i] != codes[i - 1]) and codes[i] % n_parts > 0:
                objects_around[codes[i] // n_parts] += 1
    value = np.empty(n_hole, dtype=np.float32)
    asked = np.empty(n_hole, dtype=np.int64)
    asked_top = np.empty(n_hole, dtype=np.float64)
    n_asked = 0
    for k in range(n_hole):
        r, c = hole_rows[k], hole_cols[k]
        label = labels[r, c]
        value[k] = lowest[label]
        if not (objects_around[label] == 1 and support_around[label] == 0) and reach[r, c]:
            asked[n_asked] = k
            asked_top[n_asked] = rim_top[label]
            n_asked += 1
    return hole_rows, hole_cols, value, asked[:n_asked], asked_top[:n_asked]


PAIR_TABLE_CELLS = 4_000_000
"""Up to this many (hole, part) combinations, distinct pairs are marked in a table, which is
several times faster than sorting them."""


def _distinct_pairs(holes: np.ndarray, parts: np.ndarray, n_holes: int, n_parts: int
                    ) -> np.ndarray:
    """Per hole label (``n_holes``), how many distinct part labels above 0 (of ``n_parts``)
    occur beside it: ``holes[i]`` and ``parts[i]`` are the labels of one rim cell."""
    codes = holes.astype(np.int64) * n_parts + parts
    if n_holes * n_parts <= PAIR_TABLE_CELLS:
        table = np.zeros(n_holes * n_parts, dtype=bool)
        table[codes] = True
        return np.count_nonzero(table.reshape(n_holes, n_parts)[:, 1:], axis=1)
    pairs = np.unique(codes)
    pairs = pairs[pairs % n_parts > 0]
    return np.bincount(pairs // n_parts, minlength=n_holes)
