""":mod:`skelgrasp.steps.selection`'s kernels in NumPy: the samples' code, every sample of
every rectangle at once (as ``(across, rectangle, along)`` slabs) and the verdicts."""

import numpy as np

from skelgrasp.cloud import valid_depth


def sample_code(mask: np.ndarray, zone: np.ndarray, depth: np.ndarray) -> np.ndarray:
    return (mask.astype(np.uint8) | (zone.astype(np.uint8) << 1)
            | (valid_depth(depth).astype(np.uint8) << 2))


def row_nanmedian(values: np.ndarray) -> np.ndarray:
    """Median of each row ignoring NaN (NaN for an all-NaN row)."""
    ordered = np.sort(values, axis=1)  # NaN sorts last
    count = np.isfinite(values).sum(axis=1)
    low = np.take_along_axis(ordered, np.maximum((count - 1) // 2, 0)[:, None], axis=1)[:, 0]
    high = np.take_along_axis(ordered, np.maximum(count // 2, 0)[:, None], axis=1)[:, 0]
    return np.where(count > 0, 0.5 * (low + high), np.nan)


def summary(rects: np.ndarray, t_len: np.ndarray, t_wid: np.ndarray, code: np.ndarray,
            depth: np.ndarray, th: np.floating, min_valid: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``_selection.summary``: the rectangles ``rects`` (x, y, cos, sin, length, breadth
    rows, float32) sampled at the shares ``t_len`` and ``t_wid``."""
    x0, y0, c, s, lengths, widths = rects
    height, width = depth.shape
    n_len, n_wid = len(t_len), len(t_wid)
    c, s = c[None, :, None], s[None, :, None]
    along = t_len[None, None, :] * lengths[None, :, None]
    across = t_wid[:, None, None] * widths[None, :, None]
    xi = np.rint(x0[None, :, None] + along * c - across * s).astype(np.int32)
    yi = np.rint(y0[None, :, None] + along * s + across * c).astype(np.int32)
    inside = (xi >= 0) & (xi < width) & (yi >= 0) & (yi < height)
    flat = np.clip(yi, 0, height - 1) * width + np.clip(xi, 0, width - 1)
    sample = np.take(code.ravel(), flat) * inside
    z = np.take(depth.ravel(), flat)
    in_mask = (sample & 1).astype(bool)
    has_z = (sample & 4).astype(bool)

    # The object part: the run of positions around the centre that touch the zone.
    on = (sample & 2).any(axis=0)
    mid = n_len // 2
    index = np.arange(n_len)
    left_gap = np.where(~on[:, :mid], index[:mid], -1).max(axis=1)
    right_gap = np.where(~on[:, mid + 1:], index[mid + 1:], n_len).min(axis=1)
    line = n_wid // 2
    part = (index[None, :] > left_gap[:, None]) & (index[None, :] < right_gap[:, None])
    top = np.where(part & in_mask[line] & has_z[line], z[line], np.nan)
    reference = row_nanmedian(top)

    with np.errstate(invalid="ignore"):
        close = has_z & ~(z - reference[None, :, None] > th)
    blocked = (~part & close.any(axis=0)).any(axis=1)
    seen = has_z.sum(axis=0)

    def share_seen(side: np.ndarray) -> np.ndarray:
        return (seen * side).sum(axis=1) >= min_valid * n_wid * np.maximum(side.sum(axis=1), 1)

    left = index[None, :] <= left_gap[:, None]
    right = index[None, :] >= right_gap[:, None]
    missing = ~(share_seen(left) & share_seen(right))
    outside = ~inside.all(axis=(0, 2))
    on_object = part & in_mask.any(axis=0)
    first = np.where(on_object, index, n_len).min(axis=1)
    last = np.where(on_object, index, -1).max(axis=1)
    ints = np.stack([left_gap, right_gap, np.where(first < n_len, first, -1), last,
                     on_object.sum(axis=1)]).astype(np.int64)
    flags = np.stack([in_mask[line, :, mid], blocked, missing])
    return ints, flags, outside, reference


def verdicts(ints: np.ndarray, flags: np.ndarray, outside: np.ndarray, reference: np.ndarray,
             step: np.ndarray, n_len: int, failures: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``_selection.verdicts``, each failure over the earlier ones in whole arrays."""
    left_gap, right_gap, first, last, count = ints
    centre_in, blocked, missing = flags.astype(bool)
    too_wide = (left_gap < 0) | (right_gap >= n_len)
    centre_on = centre_in & np.isfinite(reference)
    verdict = np.zeros(len(left_gap), dtype=np.int64)
    for failure, condition in zip(failures, (missing, blocked, too_wide, ~centre_on,
                                             outside.astype(bool)), strict=True):
        verdict = np.where(condition, failure, verdict)
    mid = n_len // 2
    half_step = 0.5 * step
    return (verdict, np.where(centre_on, count * step, 0.0),
            np.where(centre_on, (first - mid) * step - half_step, np.nan),
            np.where(centre_on, (last - mid) * step + half_step, np.nan))
