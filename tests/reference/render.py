""":mod:`skelgrasp.view.render`'s kernels in NumPy."""

import numpy as np

from skelgrasp.types import VIRTUAL_HEIGHT_M
from skelgrasp.view.render import UNSEEN_M, Flags, Points, RenderGrid


def repeat(array: np.ndarray, block: int) -> np.ndarray:
    return np.repeat(np.repeat(array, block, axis=0), block, axis=1)


def layers(heights: np.ndarray, filled: np.ndarray, shadowed: np.ndarray, block: int,
           over: np.float32) -> tuple[np.ndarray, ...]:
    top, filled, shadowed = (repeat(a, block) for a in (heights, filled, shadowed))
    seen = top > UNSEEN_M / 2
    return (np.where(seen, VIRTUAL_HEIGHT_M - top, 0.0).astype(np.float32),
            np.where(seen, top, np.nan).astype(np.float32), seen & (top > over), filled,
            shadowed)


def render(points: Points, flags: Flags, grid: RenderGrid, over: np.float32
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The samples projected in float32, offset in float64; the cells' highest samples by
    ``maximum.at`` (a sample is an object's or blocking, not both)."""
    lx, ly, h = points
    ok, on_object, blocking, in_space = flags
    cx, cy, focal, block, coarse_h, coarse_w = grid
    sampled = np.flatnonzero(ok)
    seen_h = h.ravel()[sampled]
    distance = np.float32(VIRTUAL_HEIGHT_M) - seen_h
    with np.errstate(all="ignore"):
        u = np.rint(cx + focal * lx.ravel()[sampled] / distance)
        v = np.rint(cy - focal * ly.ravel()[sampled] / distance)
    view_h, view_w = coarse_h * block, coarse_w * block
    inside = (u >= 0) & (u < view_w) & (v >= 0) & (v < view_h)
    sampled, seen_h = sampled[inside], seen_h[inside]
    u, v = u[inside].astype(np.int64), v[inside].astype(np.int64)
    objects = on_object.ravel()[sampled]
    coarse = (coarse_h, coarse_w)
    flat = (v // block) * coarse_w + u // block
    heights = np.full(coarse_h * coarse_w, UNSEEN_M, dtype=np.float32)
    np.maximum.at(heights, flat, seen_h)
    object_top = np.full(coarse_h * coarse_w, UNSEEN_M, dtype=np.float32)
    np.maximum.at(object_top, flat[objects], seen_h[objects])
    blocks = blocking.ravel()[sampled]
    blocker_top = np.full(coarse_h * coarse_w, UNSEEN_M, dtype=np.float32)
    np.maximum.at(blocker_top, flat[blocks], seen_h[blocks])
    on_top = (object_top > UNSEEN_M) & (object_top + over >= blocker_top)
    return (heights.reshape(coarse), on_top.reshape(coarse),
            _cells(flat, in_space.ravel()[sampled], coarse),
            _cells(v * view_w + u, objects, (view_h, view_w)))


def _cells(flat: np.ndarray, flags: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    out = np.zeros(shape[0] * shape[1], dtype=bool)
    out[flat[flags]] = True
    return out.reshape(shape)
