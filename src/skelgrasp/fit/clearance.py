"""What the gripper meets in the top-down view (:class:`Footing`), and the highest thing
under an oriented box of it: what a pad, a finger's path or the palm would meet
(:mod:`skelgrasp.fit.fingers` checks the gripper with it).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from skelgrasp.fit import _clearance
from skelgrasp.masks import part_maxima
from skelgrasp.steps.sampling import evenly
from skelgrasp.types import TopDownView


@dataclass(frozen=True, eq=False)
class Footing:
    """What the fingers meet in a top-down view."""

    heights_m: np.ndarray
    """``H x W`` heights above the support, NaN where unknown."""
    shadowed: np.ndarray
    """``H x W`` bool: the cells filled as occlusion shadows (:mod:`skelgrasp.fit.fingers`):
    nothing there for a pad's sweep, which pushes what it meets."""
    sparse: np.ndarray | None = None
    """``H x W`` bool: the cells between a sparse surface's samples
    (:mod:`skelgrasp.view.sparse`), or None for none."""

    @cached_property
    def unseen(self) -> np.ndarray:
        """``H x W`` bool: where a contact is not seen, the shadows and :attr:`sparse`."""
        return self.shadowed if self.sparse is None else self.shadowed | self.sparse


def footing_of(view: TopDownView, *, dropout_obstacle_m: float) -> Footing:
    """What the fingers meet in ``view``: its heights, with its dropouts reaching more than
    ``dropout_obstacle_m`` (metres; 0: none) from their rim as obstacles
    (:func:`dropouts_guarded`), and its shadows.

    Returns
    -------
    Footing
        The heights (metres), the shadowed cells and those where a contact is unseen.
    """
    heights = view.height_m
    if dropout_obstacle_m > 0:
        heights = dropouts_guarded(heights, view.filled & ~view.shadowed,
                                   wide_cells=dropout_obstacle_m / view.resolution_m)
    return Footing(heights_m=heights, shadowed=view.shadowed, sparse=view.sparse)


def dropouts_guarded(heights_m: np.ndarray, dropouts: np.ndarray, *, wide_cells: float
                     ) -> np.ndarray:
    """``heights_m`` with each dropout reaching more than ``wide_cells`` from its rim raised
    to the highest seen height of its rim (``dropout_obstacle_m``): an object that returned
    no depth is an obstacle to the fingers; a narrow band beside a depth edge is not.

    Parameters
    ----------
    heights_m : (H, W) float array, metres
        The view's heights above the support (NaN where unknown).
    dropouts : (H, W) bool array
        The view's filled cells that no shadow explains.
    wide_cells : float, cells
        How far from its rim a dropout must reach to be an obstacle.

    Returns
    -------
    (H, W) float array, metres
        The heights the fingers meet (``heights_m`` itself where no dropout is that wide).
    """
    count, labels = cv2.connectedComponents(dropouts.view(np.uint8), connectivity=4)
    if count <= 1:
        return heights_m
    inside = cv2.distanceTransform(dropouts.view(np.uint8), cv2.DIST_L2, 3)
    wide = np.zeros(count, dtype=bool)
    wide[1:] = part_maxima(labels, inside, count) > wide_cells
    if not wide.any():
        return heights_m
    # Each wide dropout's rim: the seen cells 8-beside it (a cell beside two counts for both).
    seen = ~dropouts & np.isfinite(heights_m)
    top = np.full(count, -np.inf, dtype=heights_m.dtype)
    height, width = labels.shape
    for dy, dx in ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)):
        rim = (slice(max(dy, 0), height + min(dy, 0)), slice(max(dx, 0), width + min(dx, 0)))
        hole = (slice(max(-dy, 0), height + min(-dy, 0)), slice(max(-dx, 0), width + min(-dx, 0)))
        beside = seen[rim] & wide[labels[hole]]
        np.maximum.at(top, labels[hole][beside], heights_m[rim][beside])
    raised = wide[labels] & np.isfinite(top[labels])
    guarded = heights_m.copy()
    guarded[raised] = np.fmax(heights_m[raised], top[labels[raised]])
    return guarded


def box_max(heights_m: np.ndarray, centres_px: np.ndarray, angles_rad: np.ndarray, *,
            along_px: tuple[float | np.ndarray, float | np.ndarray], across_px: float,
            step_px: float, mirrored: bool = False, hidden: np.ndarray | None = None
            ) -> np.ndarray:
    """Highest height (metres) inside an oriented box around each candidate, in the
    ``H x W`` ``heights_m`` (NaN unknown, -inf nothing there).

    The box spans ``along_px`` (from, to; one value for all candidates or one each) along
    each candidate's closing axis and ``+-across_px`` across it, sampled at most ``step_px``
    apart, both ends included; ``mirrored`` adds its mirror image through the centre (the
    two pads). Outside the image, unknown and ``hidden`` (``H x W`` bool) cells count as
    nothing there (-inf); a box with no height seen is -inf.

    Parameters
    ----------
    heights_m : (H, W) float array, metres
        Heights above the support (NaN unknown, -inf nothing there).
    centres_px : (n, 2) float array, pixels
        The candidates' centres ``(x, y)``.
    angles_rad : (n,) float array, radians
        Their closing axes' angles.
    along_px : (from, to), pixels
        Where the box spans along the closing axis: floats, or ``(n,)`` float arrays.
    across_px : float, pixels
        The box's half-width across the closing axis.
    step_px : float, pixels
        The largest gap between samples.
    mirrored : bool
        Add the box's mirror image through the centre.
    hidden : (H, W) bool array, optional
        Cells that count as nothing there.

    Returns
    -------
    (n,) float array, metres
        Each box's highest height; -inf where it saw none.
    """
    n = len(centres_px)
    lo, hi = (_per_candidate(value, n) for value in along_px)
    return boxes_max(heights_m, (np.ascontiguousarray(centres_px[:, 0]),
                                 np.ascontiguousarray(centres_px[:, 1]), np.cos(angles_rad),
                                 np.sin(angles_rad)), (lo, hi), across_px=across_px,
                     step_px=step_px, mirrored=mirrored, hidden=hidden)


Axes = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""``(x0, y0, c, s)``, each ``(n,)`` float64: candidates' centres (view pixels) and the
cosines and sines of their closing angles."""


def boxes_max(heights_m: np.ndarray, axes: Axes, span_px: tuple[np.ndarray, np.ndarray], *,
              across_px: float, step_px: float, mirrored: bool = False,
              hidden: np.ndarray | None = None) -> np.ndarray:
    """:func:`box_max` of ``n`` candidates given as arrays: centres and closing ``axes``
    (:data:`Axes`) and boxes from ``lo`` to ``hi`` along them (``span_px``, each ``(n,)``
    float64 pixels), for callers that have them at hand.

    Parameters
    ----------
    heights_m, across_px, step_px, mirrored, hidden
        As :func:`box_max` takes them.
    axes : Axes
        The centres (pixels) and their closing axes' cosines and sines, each ``(n,)``.
    span_px : ((n,), (n,)) float64 arrays, pixels
        Each box's ``lo`` and ``hi`` along its axis.

    Returns
    -------
    (n,) float array, metres
        As :func:`box_max`: each box's highest height, -inf where it saw none.
    """
    x0, y0, c, s = axes
    lo, hi = span_px
    if len(x0) == 0:
        return np.zeros(0)
    count = max(2, int(np.ceil(np.max(hi - lo) / step_px)) + 1)
    across = evenly(-across_px, across_px, max(2, int(np.ceil(2 * across_px / step_px)) + 1))
    # (The unknown and hidden cells are tested at each sample: no bordered copy of the
    # view's heights to make, which costs more than the samples' tests.)
    return _clearance.box_max(
        _floats(heights_m), _NONE_HIDDEN if hidden is None else hidden.view(np.uint8),
        np.stack(axes, dtype=np.float64), np.stack(span_px, dtype=np.float64),
        evenly(0.0, 1.0, count), across, mirrored)


def _per_candidate(value: float | np.ndarray, n: int) -> np.ndarray:
    """``value`` as ``(n,)`` floats: one for all candidates, or one each."""
    value = np.asarray(value, dtype=float)
    return value if value.ndim else np.full(n, float(value))


_NONE_HIDDEN = np.zeros((0, 0), dtype=np.uint8)
"""No hidden cells, as :func:`~skelgrasp.fit._clearance.box_max` takes them."""
_NONE_HIDDEN.flags.writeable = False


def _floats(values: np.ndarray) -> np.ndarray:
    """``values`` as the kernels take them: float32 stays, anything else is float64."""
    return values if values.dtype in (np.float32, np.float64) else values.astype(np.float64)
