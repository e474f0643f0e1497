""":mod:`skelgrasp.view.support`'s kernels in NumPy."""

import numpy as np


def hypotheses(sample: np.ndarray, triples: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a, b, c = (sample[triples[:, k]] for k in range(3))
    u, v = b - a, c - a
    normals = np.stack([u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1],
                        u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
                        u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]], axis=1)
    norms = np.sqrt(normals[:, 0] ** 2 + normals[:, 1] ** 2 + normals[:, 2] ** 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        normals = normals / norms[:, None]
    offsets = -(normals[:, 0] * a[:, 0] + normals[:, 1] * a[:, 1] + normals[:, 2] * a[:, 2])
    flip = np.where(offsets < 0, -1.0, 1.0)
    return normals * flip[:, None], offsets * flip, norms > 1e-9


def counts(planes: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
           tolerance: np.float32, behind: np.float32) -> tuple[np.ndarray, np.ndarray]:
    heights = (planes[0, :, None] * normals[:, 0] + planes[1, :, None] * normals[:, 1]
               + planes[2, :, None] * normals[:, 2] + offsets)
    far = (heights < -tolerance) & (heights >= -tolerance - behind)
    return (np.count_nonzero(np.abs(heights) <= tolerance, axis=0),
            np.count_nonzero(far, axis=0))


def within(points: np.ndarray, products: np.ndarray, offset: float, tolerance: float
           ) -> np.ndarray:
    return points[np.abs(products + offset) <= tolerance]


def centred(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    return points - centre
