""":mod:`skelgrasp.fit.jaws`' kernel in NumPy: the fitted centres looked up at once."""

import numpy as np


def jaws_on_object(verdict: np.ndarray, centres: np.ndarray, mask: np.ndarray, off: int
                   ) -> np.ndarray:
    fitted = np.flatnonzero(np.isfinite(centres).all(axis=1))
    at = np.rint(centres[fitted]).astype(np.intp)
    height, width = mask.shape
    inside = (at[:, 0] >= 0) & (at[:, 0] < width) & (at[:, 1] >= 0) & (at[:, 1] < height)
    on = np.zeros(len(at), dtype=bool)
    on[inside] = mask[at[inside, 1], at[inside, 0]]
    out = verdict.copy()
    out[fitted[~on]] = off
    return out
