"""What the gripper meets in the top-down view (:class:`Footing`), and the highest thing
under an oriented box of it: what a pad, a finger's path or the palm would meet
(:mod:`skelgrasp.fit.fingers` checks the gripper with it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skelgrasp import compiled
from skelgrasp.steps.sampling import evenly


@dataclass(frozen=True, eq=False)
class Footing:
    """What the fingers meet in a top-down view."""

    heights_m: np.ndarray
    """``H x W`` heights above the support, NaN where unknown."""
    shadowed: np.ndarray
    """``H x W`` bool: the cells filled as occlusion shadows (:mod:`skelgrasp.fit.fingers`):
    nothing there for a pad's sweep, which pushes what it meets."""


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
    float64 pixels), for callers that have them at hand."""
    x0, y0, c, s = axes
    lo, hi = span_px
    if len(x0) == 0:
        return np.zeros(0)
    count = max(2, int(np.ceil(np.max(hi - lo) / step_px)) + 1)
    across = evenly(-across_px, across_px, max(2, int(np.ceil(2 * across_px / step_px)) + 1))
    if compiled.enabled():
        # (The unknown and hidden cells are tested at each sample: no bordered copy of
        # the view's heights to make, which costs more than the samples' tests.)
        return _box_max_loop((heights_m, np.zeros((0, 0), np.bool_) if hidden is None
                              else hidden), axes, span_px, evenly(0.0, 1.0, count),
                             across, mirrored)
    along = lo[:, None] + evenly(0.0, 1.0, count)[None, :] * (hi - lo)[:, None]
    if mirrored:
        along = np.concatenate([along, -along], axis=1)
    a, b = along[:, :, None], across[None, None, :]
    x = np.rint(x0[:, None, None] + a * c[:, None, None] - b * s[:, None, None])
    y = np.rint(y0[:, None, None] + a * s[:, None, None] + b * c[:, None, None])
    height, width = heights_m.shape
    inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
    at = (np.clip(y, 0, height - 1).astype(np.intp), np.clip(x, 0, width - 1).astype(np.intp))
    seen = heights_m[at]
    known = inside & ~np.isnan(seen)
    if hidden is not None:
        known &= ~hidden[at]
    values = np.where(known, seen, -np.inf).astype(heights_m.dtype)
    return values.reshape(len(x0), -1).max(axis=1)


def _per_candidate(value: float | np.ndarray, n: int) -> np.ndarray:
    """``value`` as ``(n,)`` floats: one for all candidates, or one each."""
    value = np.asarray(value, dtype=float)
    return value if value.ndim else np.full(n, float(value))


@compiled.kernel
def _box_max_loop(grid: tuple[np.ndarray, np.ndarray], axes: Axes,
                  span_px: tuple[np.ndarray, np.ndarray], t: np.ndarray, across: np.ndarray,
                  mirrored: bool) -> np.ndarray:
    """:func:`box_max`'s samples one by one (:mod:`skelgrasp.compiled`), each position
    computed as the NumPy code does: candidate ``i`` at ``(x0, y0)``, its axis ``(c, s)``,
    its box from ``lo`` to ``hi`` at the shares ``t`` and ``across``; ``grid`` is the
    heights and the hidden cells (empty for none).

    A sample counts where it is higher than the highest so far: one comparison that NaN
    fails, not a test for NaN first (whose branch, on a view with gaps, costs more than the
    rest of the sample). The maximum is the same in any order.
    """
    heights_m, hidden = grid
    x0, y0, c, s = axes
    lo, hi = span_px
    height, width = heights_m.shape
    masked = hidden.size > 0
    out = np.empty(x0.shape[0], dtype=heights_m.dtype)
    shift_x, shift_y = np.empty(across.shape[0]), np.empty(across.shape[0])
    for i in range(x0.shape[0]):
        for j in range(across.shape[0]):
            shift_x[j], shift_y[j] = across[j] * s[i], across[j] * c[i]
        best = -np.inf
        for mirror in range(2 if mirrored else 1):
            sign = -1.0 if mirror else 1.0
            for k in range(t.shape[0]):
                a = sign * (lo[i] + t[k] * (hi[i] - lo[i]))
                x_along, y_along = x0[i] + a * c[i], y0[i] + a * s[i]
                # (Two loops: without shadows, the comparison is a select, not a branch.)
                if masked:
                    for j in range(across.shape[0]):
                        x = np.rint(x_along - shift_x[j])
                        y = np.rint(y_along + shift_y[j])
                        if 0 <= x < width and 0 <= y < height:
                            row, col = int(y), int(x)
                            value = heights_m[row, col]
                            if value > best and not hidden[row, col]:
                                best = value
                else:
                    for j in range(across.shape[0]):
                        x = np.rint(x_along - shift_x[j])
                        y = np.rint(y_along + shift_y[j])
                        if 0 <= x < width and 0 <= y < height:
                            value = heights_m[int(y), int(x)]
                            if value > best:
                                best = value
        out[i] = best
    return out
