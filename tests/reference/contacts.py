""":mod:`skelgrasp.fit.contacts`' kernels in NumPy: every line's samples at once, each
row's crossing from the first sample at its level, and the arithmetic around the
trigonometry in whole arrays."""

import math

import numpy as np


def crossing(profile: np.ndarray, level: np.ndarray) -> np.ndarray:
    """Where each row first reaches its ``level``, in samples, interpolated linearly from the
    sample before; NaN where it never does."""
    above = profile >= level[:, None]
    first = np.argmax(above, axis=1)
    rows = np.arange(len(profile))
    at = profile[rows, first]
    before = profile[rows, np.maximum(first - 1, 0)]
    with np.errstate(invalid="ignore", divide="ignore"):
        fraction = np.where((first > 0) & np.isfinite(before) & (at > before),
                            (at - level) / (at - before), 0.0)
    return np.where(above.any(axis=1), first - np.minimum(np.maximum(fraction, 0.0), 1.0),
                    np.nan)


def at_crossing(flags: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Each row's flag at the sample where its :func:`crossing` ``at`` reaches the level
    (the first sample at or past it; the first sample where there is none)."""
    sample = np.minimum(np.maximum(np.ceil(np.where(np.isnan(at), 0.0, at)).astype(np.intp),
                                   0), flags.shape[1] - 1)
    return flags[np.arange(len(flags)), sample]


def crossings(heights: np.ndarray, shadowed: np.ndarray, lines: np.ndarray, t: np.ndarray,
              offsets: np.ndarray, levels: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    x0, y0, c, s, half_px = lines
    tips, risen = levels
    height, width = heights.shape
    # The closing axis and the lines beside it in one lookup, (lines, n, count).
    along = t[None, :] * half_px[:, None]
    x = np.rint((x0[:, None] + along * c[:, None])[None] - offsets[:, None, None]
                * s[None, :, None]).astype(np.intp)
    y = np.rint((y0[:, None] + along * s[:, None])[None] + offsets[:, None, None]
                * c[None, :, None]).astype(np.intp)
    inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
    at = (np.clip(y, 0, height - 1), np.clip(x, 0, width - 1))
    seen = heights[at]
    profiles = np.where(inside & np.isfinite(seen), seen, -np.inf)
    flags = inside & shadowed.astype(bool)[at]
    profiles = np.concatenate([profiles, profiles[:, :, ::-1]], axis=1)
    flags = np.concatenate([flags, flags[:, :, ::-1]], axis=1)
    low = crossing(profiles[0], tips)
    side_flags = flags[1:].reshape(-1, len(t))
    beside = crossing(profiles[1:].reshape(-1, len(t)), np.tile(tips, len(offsets) - 1))
    beside = np.where(at_crossing(side_flags, beside), np.nan, beside)
    return (low, crossing(profiles[0], risen), beside.reshape(len(offsets) - 1, len(tips)),
            np.isfinite(low) & at_crossing(flags[0], low))


def runs(low: np.ndarray, high: np.ndarray, beside: np.ndarray, safe_half: np.ndarray,
         count: int, px_per_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    cell = 2 * safe_half / (count - 1)  # pixels between samples
    cell = np.concatenate([cell, cell])
    run_m = (high - low) * cell / px_per_m
    if len(beside) == 0:
        return run_m, np.full(len(low), np.nan), np.zeros(len(low), dtype=bool)
    left, right = beside
    slope = np.where(np.isfinite(left) & np.isfinite(right), np.abs(left - right) / 2,
                     np.abs(np.where(np.isfinite(left), left, right) - low))
    return run_m, slope * cell, np.isfinite(slope)


def cosines(cos_tilt: np.ndarray, cos_turn: np.ndarray, turned: np.ndarray) -> np.ndarray:
    return np.minimum(np.maximum(cos_tilt * np.where(turned.astype(bool), cos_turn, 1.0),
                                 -1.0), 1.0)


def worse(angle: np.ndarray, tilt: np.ndarray, in_shadow: np.ndarray, unseen_rad: float
          ) -> tuple[np.ndarray, np.ndarray]:
    n = len(angle) // 2
    shadow = in_shadow.astype(bool)
    angle = np.where(shadow, unseen_rad, np.where(np.isfinite(angle), angle, 0.5 * math.pi))
    tilt = np.where(shadow, unseen_rad, np.where(np.isfinite(tilt), tilt, 0.5 * math.pi))
    zero = np.zeros(n)
    return (np.maximum(np.maximum(zero, angle[:n]), angle[n:]),
            np.maximum(np.maximum(zero, tilt[:n]), tilt[n:]))
