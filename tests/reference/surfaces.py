""":mod:`skelgrasp.steps.surfaces`' kernels in NumPy."""


import numpy as np


def grown_back(pieces: np.ndarray, seen_h: np.ndarray, inside: np.ndarray, rounds: int,
               step: np.float32) -> np.ndarray:
    """``pieces`` grown over the cut cells, ``rounds`` rounds of whole-array passes, one
    per neighbour direction."""
    out = pieces.copy()
    rows, cols = seen_h.shape
    for _ in range(rounds):
        free = inside & (out == 0)
        if not free.any():
            break
        nearest = np.full(seen_h.shape, np.inf, dtype=np.float32)
        best = np.zeros_like(out)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dy == dx == 0:
                    continue
                # The neighbour at (r + dy, c + dx) of each cell (r, c).
                there = (slice(max(dy, 0), rows + min(dy, 0)),
                         slice(max(dx, 0), cols + min(dx, 0)))
                here = (slice(max(-dy, 0), rows + min(-dy, 0)),
                        slice(max(-dx, 0), cols + min(-dx, 0)))
                label = out[there]
                with np.errstate(invalid="ignore"):
                    apart = np.where(label > 0, np.abs(seen_h[there] - seen_h[here]), np.inf)
                closer = apart < nearest[here]
                nearest[here] = np.where(closer, apart, nearest[here])
                best[here] = np.where(closer, label, best[here])
        take = free & (nearest <= step)
        if not take.any():
            break
        out[take] = best[take]
    return out


def folds(gx: np.ndarray, gy: np.ndarray, known: np.ndarray, inside: np.ndarray, half: int,
          cos_fold: np.float32) -> np.ndarray:
    normal = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    fold = np.zeros(gx.shape, dtype=bool)
    rows, cols = gx.shape
    for dy, dx in ((0, half), (half, 0), (half, half), (half, -half)):
        # Cell (r, c) between (r - dy, c - dx) and (r + dy, c + dx), both known.
        centre = (slice(dy, rows - dy), slice(abs(dx), cols - abs(dx)))
        before = (slice(0, rows - 2 * dy), slice(abs(dx) - dx, cols - abs(dx) - dx))
        after = (slice(2 * dy, rows), slice(abs(dx) + dx, cols - abs(dx) + dx))
        both = known[before] & known[after]
        cosine = np.einsum("ijk,ijk->ij", normal[before], normal[after])
        fold[centre] |= both & (cosine < cos_fold)
    return fold & inside
