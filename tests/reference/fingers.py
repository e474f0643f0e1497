""":mod:`skelgrasp.fit.fingers`' kernels in NumPy: the pre-shape, the depths, the verdicts
and the palm's test, over whole arrays (NumPy's precision rules give each operation's)."""

import numpy as np


def preshape(centres: np.ndarray, axes: np.ndarray, part: np.ndarray, sizes: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    c, s = axes
    part_from_px, part_to_px = part
    px_per_m, max_opening_m, preshape_m, free_m, margin_px, pad_px = sizes
    middle = 0.5 * (part_from_px + part_to_px)
    half_px = 0.5 * (part_to_px - part_from_px)
    x, y = centres[:, 0] + middle * c, centres[:, 1] + middle * s
    width_m = 2 * half_px / px_per_m
    opening_m = np.minimum(max_opening_m, width_m + preshape_m)
    rim_px = half_px + margin_px
    inner_px = 0.5 * opening_m * px_per_m
    return (np.stack([x, y, width_m, opening_m, rim_px, inner_px,
                      np.maximum(inner_px, rim_px), inner_px + pad_px]),
            ~(width_m <= free_m))


def depths(under: np.ndarray, top_m: np.ndarray, low: np.ndarray, top: np.ndarray,
           rise_both: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pads, path, palm = under
    floor_m, clearance_m, finger_length_m = (under.dtype.type(v) for v in low)
    clearance_top, aim_m, min_grip_depth_m, tiny = (top_m.dtype.type(v) for v in top)
    # What is lower than an object is the support, already kept clear of by the margin.
    fingers = np.maximum(pads, path)
    fingers = np.where(fingers >= floor_m, fingers, under.dtype.type(0.0))
    under_fingers = fingers + clearance_m
    under_palm = palm + clearance_m - finger_length_m
    tips = np.maximum(clearance_m, np.maximum(under_fingers, under_palm))
    tips = np.maximum(tips, top_m - aim_m)
    depth = top_m - tips
    needed = np.maximum(np.minimum(min_grip_depth_m, top_m - clearance_top),
                        top_m.dtype.type(0.0))
    short = ~(depth >= needed - tiny)
    share = np.minimum(np.maximum(depth / np.maximum(aim_m, tiny), 0.0), 1.0)
    rise = np.minimum(depth.dtype.type(rise_both), 0.5 * depth)
    return (np.stack([tips, depth, share, rise]).astype(np.float64), short,
            np.stack([under_fingers, under_palm]))


def verdicts(contacts: np.ndarray, short: np.ndarray, held: np.ndarray, too_wide: np.ndarray,
             cone_rad: float, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    angle, tilt = contacts
    short, too_wide = short.astype(bool), too_wide.astype(bool)
    under_fingers, under_palm = held
    verdict = np.full(len(angle), codes[0], dtype=np.int64)
    verdict[~(angle <= cone_rad)] = codes[1]
    verdict[~(tilt <= cone_rad)] = codes[2]
    verdict[short & (under_fingers >= under_palm)] = codes[3]
    verdict[short & (under_fingers < under_palm)] = codes[4]
    verdict[too_wide] = codes[5]
    return verdict, np.where(angle <= cone_rad, tilt, angle)


def palm_free(heights: np.ndarray, centres: np.ndarray, reach_px: float,
              below: np.floating) -> bool:
    centres = centres[np.isfinite(centres).all(axis=1)]
    if len(centres) == 0:
        return True
    low = np.floor(centres.min(axis=0) - reach_px - 1).astype(int)
    high = np.ceil(centres.max(axis=0) + reach_px + 2).astype(int)
    height, width = heights.shape
    near = heights[max(low[1], 0):min(high[1], height), max(low[0], 0):min(high[0], width)]
    return not bool((near >= below).any())
