"""The highest thing under an oriented box of the top-down view: what a pad, a finger's
path or the palm would meet (:mod:`skelgrasp.steps.fingers` checks the gripper with it).
"""

from __future__ import annotations

import numpy as np

from skelgrasp import compiled
from skelgrasp.steps.sampling import evenly


def bordered(heights_m: np.ndarray, hidden: np.ndarray | None = None) -> np.ndarray:
    """``heights_m`` (``H x W``) as :func:`box_max` looks them up: ``(H + 2) x (W + 2)``,
    -inf on a border of one cell around them and where they are NaN (or ``hidden``), so
    that a sample outside the image and one on nothing seen answer alike in one lookup."""
    height, width = heights_m.shape
    out = np.full((height + 2, width + 2), -np.inf, dtype=heights_m.dtype)
    unseen = ~np.isfinite(heights_m) if hidden is None else ~np.isfinite(heights_m) | hidden
    out[1:-1, 1:-1] = np.where(unseen, -np.inf, heights_m)
    return out


def bordered_pair(heights_m: np.ndarray, hidden: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`bordered` of ``heights_m`` with nothing hidden and with ``hidden``, in one
    pass where the loops are compiled."""
    if compiled.enabled():
        return _bordered_pair_loop(heights_m, hidden)
    return bordered(heights_m), bordered(heights_m, hidden)


@compiled.kernel
def _bordered_pair_loop(heights_m: np.ndarray, hidden: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`bordered_pair` in one pass, every cell written once
    (:mod:`skelgrasp.compiled`)."""
    height, width = heights_m.shape
    seen = np.empty((height + 2, width + 2), dtype=heights_m.dtype)
    shown = np.empty((height + 2, width + 2), dtype=heights_m.dtype)
    nothing = heights_m.dtype.type(-np.inf)
    for out in (seen, shown):
        out[0, :] = out[-1, :] = out[:, 0] = out[:, -1] = nothing
    for row in range(height):
        for col in range(width):
            value = heights_m[row, col]
            known = np.isfinite(value)
            seen[row + 1, col + 1] = value if known else nothing
            shown[row + 1, col + 1] = value if known and not hidden[row, col] else nothing
    return seen, shown


def box_max(bordered_m: np.ndarray, centres_px: np.ndarray, angles_rad: np.ndarray, *,
            along_px: tuple[float | np.ndarray, float | np.ndarray], across_px: float,
            step_px: float, mirrored: bool = False) -> np.ndarray:
    """Highest height (metres) inside an oriented box around each candidate, in heights
    made by :func:`bordered` (its pixels are the image's, less the border).

    The box spans ``along_px`` (from, to; one value for all candidates or one each) along
    each candidate's closing axis and ``+-across_px`` across it, sampled at most ``step_px``
    apart, both ends included; ``mirrored`` adds its mirror image through the centre (the
    two pads). Outside the image counts as nothing there (-inf); a box with no height seen
    is -inf.
    """
    n = len(centres_px)
    if n == 0:
        return np.zeros(0)
    lo, hi = (_per_candidate(value, n) for value in along_px)
    count = max(2, int(np.ceil(np.max(hi - lo) / step_px)) + 1)
    across = evenly(-across_px, across_px, max(2, int(np.ceil(2 * across_px / step_px)) + 1))
    if compiled.enabled():
        return _box_max_loop(bordered_m, np.ascontiguousarray(centres_px[:, 0]),
                             np.ascontiguousarray(centres_px[:, 1]), np.cos(angles_rad),
                             np.sin(angles_rad), lo, hi, evenly(0.0, 1.0, count), across,
                             mirrored)
    along = lo[:, None] + evenly(0.0, 1.0, count)[None, :] * (hi - lo)[:, None]
    if mirrored:
        along = np.concatenate([along, -along], axis=1)
    c, s = np.cos(angles_rad)[:, None, None], np.sin(angles_rad)[:, None, None]
    a, b = along[:, :, None], across[None, None, :]
    x = np.rint(centres_px[:, 0, None, None] + a * c - b * s)
    y = np.rint(centres_px[:, 1, None, None] + a * s + b * c)
    # A sample outside the image lands on the border.
    height, width = bordered_m.shape[0] - 2, bordered_m.shape[1] - 2
    flat = ((np.clip(y, -1, height) + 1) * (width + 2) + np.clip(x, -1, width) + 1)
    values = np.take(bordered_m.ravel(), flat.astype(np.intp))
    return values.reshape(n, -1).max(axis=1)


def _per_candidate(value: float | np.ndarray, n: int) -> np.ndarray:
    """``value`` as ``(n,)`` floats: one for all candidates, or one each."""
    value = np.asarray(value, dtype=float)
    return value if value.ndim else np.full(n, float(value))


@compiled.kernel
def _box_max_loop(bordered_m: np.ndarray, x0: np.ndarray, y0: np.ndarray, c: np.ndarray,
                  s: np.ndarray, lo: np.ndarray, hi: np.ndarray, t: np.ndarray,
                  across: np.ndarray, mirrored: bool) -> np.ndarray:
    """:func:`box_max`'s samples one by one (:mod:`skelgrasp.compiled`), each position and
    lookup computed as the NumPy code does: candidate ``i`` at ``(x0, y0)``, its axis
    ``(c, s)``, its box from ``lo`` to ``hi`` at the shares ``t`` and ``across``."""
    height, width = bordered_m.shape[0] - 2, bordered_m.shape[1] - 2
    out = np.empty(x0.shape[0], dtype=bordered_m.dtype)
    for i in range(x0.shape[0]):
        best = -np.inf
        for mirror in range(2 if mirrored else 1):
            sign = -1.0 if mirror else 1.0
            for k in range(t.shape[0]):
                a = sign * (lo[i] + t[k] * (hi[i] - lo[i]))
                for j in range(across.shape[0]):
                    x = np.rint(x0[i] + a * c[i] - across[j] * s[i])
                    y = np.rint(y0[i] + a * s[i] + across[j] * c[i])
                    value = bordered_m[int(min(max(y, -1.0), height)) + 1,
                                       int(min(max(x, -1.0), width)) + 1]
                    best = max(best, value)
        out[i] = best
    return out
