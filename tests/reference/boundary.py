""":mod:`skelgrasp.steps.boundary`'s kernels in NumPy: the windows, the judged points, the
scores' resultants over whole tables of neighbours, the prefilter's planes and verdict and
the candidates' groups."""

import cv2
import numpy as np

from skelgrasp.morphology import ellipse
from skelgrasp.steps.boundary import _window_disc


def window_cells(points: np.ndarray, *, radius_m: float, focal_px: float, stride: int
                 ) -> np.ndarray:
    """NumPy's version of :func:`skelgrasp.steps.boundary.window_cells`."""
    z = points[..., 2]
    ok = np.isfinite(z)
    safe_z = np.where(ok, z, 1.0)
    tan2 = (np.where(ok, points[..., 0], 0.0) ** 2 + np.where(ok, points[..., 1], 0.0) ** 2
            ) / safe_z**2
    nearest = np.maximum(safe_z - radius_m, 0.25 * safe_z)
    reach = radius_m * focal_px * np.sqrt(1.0 + tan2) / (nearest * stride)
    return np.where(ok, np.maximum(np.ceil(reach), 1), 0).astype(np.int64)


def judged(points: np.ndarray, pixels: np.ndarray, *, image_shape: tuple[int, int],
           radius_m: float, focal_px: float) -> np.ndarray:
    """NumPy's version of :func:`skelgrasp.steps.boundary.judged`."""
    height, width = image_shape
    z = points[..., 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        reach = radius_m * focal_px / np.maximum(z - radius_m, 1e-6)
    x, y = pixels[..., 0], pixels[..., 1]
    inside = (x - reach >= 0) & (x + reach <= width - 1) & (y - reach >= 0)
    inside &= y + reach <= height - 1
    return inside & np.isfinite(z)


def boundary_score(points: np.ndarray, *, cells: int, radius_m: float = 0.02,
                   min_neighbors: int = 5, candidates: np.ndarray | None = None) -> np.ndarray:
    """NumPy's version of :func:`skelgrasp.steps.boundary.boundary_score`."""
    h, w, _ = points.shape
    score = np.zeros((h, w))
    rows, cols = np.nonzero(np.isfinite(points[..., 2]) if candidates is None else candidates)
    if rows.size == 0:
        return score
    score[rows, cols] = scores(planes(points, cells), rows, cols, cells=cells, pad=cells,
                                radius_m=radius_m, min_neighbors=min_neighbors)
    return score


def planes(points: np.ndarray, pad: int) -> tuple[list[np.ndarray], int]:
    """The cloud's coordinates as flat float32 planes with a border ``pad`` points wide,
    and their width.

    Missing points sit far away instead of at NaN: never inside a sphere, no NaN checks.
    One flat array per coordinate: gathers and arithmetic on contiguous planes are cheaper
    than on interleaved x, y, z."""
    h, w, _ = points.shape
    planes = []
    for axis in range(3):
        plane = np.full((h + 2 * pad, w + 2 * pad), 1e3, dtype=np.float32)
        plane[pad:pad + h, pad:pad + w] = np.where(np.isfinite(points[..., axis]),
                                                   points[..., axis], 1e3)
        planes.append(plane.ravel())
    return planes, w + 2 * pad


def scores(planes: tuple[list[np.ndarray], int], rows: np.ndarray, cols: np.ndarray, *,
            cells: int, pad: int, radius_m: float, min_neighbors: int) -> np.ndarray:
    """:func:`boundary_score` of the points at ``rows``, ``cols``, in windows of half-size
    ``cells``, on the cloud's :func:`planes` (bordered by ``pad``, at least ``cells``)."""
    planes, width = planes
    disc_rows, disc_cols = _window_disc(cells)
    offsets = disc_rows * width + disc_cols
    base = (rows + pad) * width + cols + pad
    r2 = np.float32(radius_m * radius_m)
    resultant, count = resultants(*planes, base, offsets, r2)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.linalg.norm(resultant, axis=1) / count
    return np.where(count >= min_neighbors, s, 0.0)


def resultants(x: np.ndarray, y: np.ndarray, z: np.ndarray, base: np.ndarray,
                offsets: np.ndarray, r2: np.float32) -> tuple[np.ndarray, np.ndarray]:
    """Per point (at ``base`` in the flat coordinate planes ``x``, ``y``, ``z``): the sum R
    of the unit vectors to its neighbours (at the window's ``offsets`` from it, within
    ``sqrt(r2)``; float32, added one by one in window order) and their count."""
    resultant = np.zeros((base.size, 3))
    count = np.zeros(base.size)
    # Blocks of points bound the (window x points) tables to a few MB.
    block = max(1, 2**17 // offsets.size)
    for start in range(0, base.size, block):
        # The window along the first axis: summed over it, NumPy adds each offset's term
        # to the running sums in turn (as the kernel does; along the last axis it
        # would pair them up), several times faster than along a short last axis.
        index = offsets[:, None] + base[None, start:start + block]
        d = [np.take(plane, index) - np.take(plane, base[start:start + block])[None, :]
             for plane in (x, y, z)]
        dist2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        inside = (dist2 <= r2) & (dist2 > 0)
        inverse = np.zeros(dist2.shape, dtype=np.float32)
        np.divide(1.0, np.sqrt(dist2), out=inverse, where=inside)
        for axis in range(3):
            resultant[start:start + block, axis] = np.add.reduce(inverse * d[axis], axis=0)
        count[start:start + block] = inside.sum(axis=0)
    return resultant, count


def discontinuities(points: np.ndarray, *, cells: int, radius_m: float) -> np.ndarray:
    """The prefilter as whole-array passes (:func:`skelgrasp.steps.boundary.discontinuities`)."""
    valid, filled, weight_in = depth_planes(points)
    kernel = ellipse(2 * cells + 1)
    weight = cv2.blur(weight_in, (3, 3), borderType=cv2.BORDER_REPLICATE)
    sums = cv2.blur(filled, (3, 3), borderType=cv2.BORDER_REPLICATE)
    # Missing cells must not widen the range: they are set to a neighbour's level.
    high_in, low_in = levels(sums, weight)
    high = cv2.dilate(high_in, kernel, borderType=cv2.BORDER_REPLICATE)
    low = cv2.erode(low_in, kernel, borderType=cv2.BORDER_REPLICATE)
    missing = cv2.dilate((~valid).view(np.uint8), kernel, borderType=cv2.BORDER_REPLICATE)
    # (The step in float32, as NumPy compares a float32 array with a Python float.)
    return stepped(valid, high, low, missing, np.float32(0.25 * radius_m))


def depth_planes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`discontinuities`' depth planes (float32) of the ``h x w x 3`` points: where
    depth is, the depth there (0 elsewhere), and 1 there (0 elsewhere)."""
    z = points[..., 2].astype(np.float32)
    valid = np.isfinite(z)
    return valid, np.where(valid, z, np.float32(0.0)), valid.astype(np.float32)


def levels(sums: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`discontinuities`' smoothed depth (the 3 x 3 ``sums`` over their ``weight``,
    float32) where any was seen, and 0 or inf elsewhere: the inputs of the range's highest
    and lowest."""
    with np.errstate(invalid="ignore", divide="ignore"):
        smooth = sums / weight
    return (np.where(weight > 0, smooth, np.float32(0.0)),
            np.where(weight > 0, smooth, np.float32(np.inf)))


def stepped(valid: np.ndarray, high: np.ndarray, low: np.ndarray, missing: np.ndarray,
             step: np.float32) -> np.ndarray:
    """:func:`discontinuities`' verdict: depth here, and a range over ``step`` or missing
    depth (``missing``, uint8) in the window."""
    return valid & ((high - low > step) | missing.astype(bool))


def size_groups(cells: np.ndarray, candidates: np.ndarray
                 ) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """The ``candidates`` grouped by their window size in ``cells``, smallest first: each
    size with its points' rows and columns in row order."""
    return [(int(size), *np.nonzero(candidates & (cells == size)))
            for size in np.unique(cells[candidates])]
