"""Step 1a: boundary points of the point cloud (paper eqs. 1-4)."""

from __future__ import annotations

import math

import cv2
import numpy as np


def window_cells(radius_m: float, z_min: float, focal_px: float, stride: int) -> int:
    """Half-size, in grid cells, of the image window that holds every 3D neighbour.

    A point within ``radius_m`` of a point seen at depth ``z >= z_min`` has depth at least
    ``z_min - radius_m`` and so projects at most ``radius_m f / (z_min - radius_m)`` pixels
    away: searching that window on the organised grid finds the same neighbourhoods as a
    k-d tree radius search.
    """
    nearest = max(z_min - radius_m, 0.25 * z_min)
    return max(1, math.ceil(radius_m * focal_px / (nearest * stride)))


def judged(points: np.ndarray, pixels: np.ndarray, image_shape: tuple[int, int],
           radius_m: float, focal_px: float) -> np.ndarray:
    """``h x w`` bool: points whose neighbourhood sphere lies wholly inside the image.

    A sphere cut by the image border looks one-sided like a real edge; such points cannot
    be judged and are never boundary points (the same rule in every implementation).
    """
    z = points[..., 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        reach = radius_m * focal_px / np.maximum(z - radius_m, 1e-6)
    x, y = pixels[..., 0], pixels[..., 1]
    height, width = image_shape
    inside = (x - reach >= 0) & (x + reach <= width - 1) & (y - reach >= 0)
    inside &= y + reach <= height - 1
    return inside & np.isfinite(z)


def boundary_score(points: np.ndarray, cells: int, radius_m: float = 0.02,
                   min_neighbors: int = 5, candidates: np.ndarray | None = None) -> np.ndarray:
    """The boundary score s(p) of every point of an organised cloud (paper eqs. 1-4).

    ``points`` is ``h x w x 3`` (metres, NaN = missing). For each point p with the
    neighbours n_j inside the sphere of radius ``radius_m`` (searched in the grid window of
    half-size ``cells``), d_j = (n_j - p)/|n_j - p|, R = sum_j d_j and
    s(p) = mean_j (R/|R| . d_j) = |R|/k. Interior points score near 0, points on an edge
    near 2/pi. Points with fewer than ``min_neighbors`` neighbours score 0. When
    ``candidates`` (``h x w`` bool) is given, only those points are scored, the others 0.
    Returns ``h x w`` float64.
    """
    h, w, _ = points.shape
    score = np.zeros((h, w))
    rows, cols = np.nonzero(np.isfinite(points[..., 2]) if candidates is None else candidates)
    if rows.size == 0:
        return score
    dy, dx = np.mgrid[-cells:cells + 1, -cells:cells + 1]
    keep = (dy * dy + dx * dx <= cells * cells) & ((dy != 0) | (dx != 0))
    dy, dx = dy[keep], dx[keep]
    padded = np.full((h + 2 * cells, w + 2 * cells, 3), np.nan)
    padded[cells:cells + h, cells:cells + w] = points
    p = points[rows, cols]
    resultant = np.zeros((rows.size, 3))
    count = np.zeros(rows.size)
    # One offset at a time keeps memory at O(points) instead of O(points x window).
    for oy, ox in zip(dy, dx, strict=True):
        d = padded[rows + cells + oy, cols + cells + ox] - p
        dist = np.sqrt(np.einsum("ij,ij->i", d, d))
        with np.errstate(invalid="ignore"):
            inside = dist <= radius_m
        resultant[inside] += d[inside] / dist[inside, None]
        count += inside
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.linalg.norm(resultant, axis=1) / count
    score[rows, cols] = np.where(count >= min_neighbors, s, 0.0)
    return score


def discontinuities(points: np.ndarray, cells: int, radius_m: float) -> np.ndarray:
    """``h x w`` bool: points with missing depth or a depth step in their grid window.

    Elsewhere the neighbourhood is a full, symmetric patch of one smooth surface and the
    score of eq. 4 is close to 0, so the boundary step scores only these points.
    The depth range over the window must exceed a quarter of the sphere radius.
    """
    z = points[..., 2].astype(np.float32)
    filled = np.where(np.isfinite(z), z, np.float32(0.0))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * cells + 1, 2 * cells + 1))
    high = cv2.dilate(filled, kernel, borderType=cv2.BORDER_REPLICATE)
    low = cv2.erode(filled, kernel, borderType=cv2.BORDER_REPLICATE)
    return np.isfinite(z) & (high - low > 0.25 * radius_m)


def boundary_points(points: np.ndarray, pixels: np.ndarray, image_shape: tuple[int, int],
                    focal_px: float, stride: int, radius_m: float = 0.02,
                    threshold: float = 0.35, min_neighbors: int = 5
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Boundary points of an organised cloud: s(p) > t_h (paper eq. 4 and Parameters i).

    ``points``/``pixels`` come from :func:`skelgrasp.cloud.organised_cloud` with grid step
    ``stride`` pixels, ``focal_px`` is the camera's focal length. Returns the score
    (``h x w`` float) and the boundary mask (``h x w`` bool).
    """
    z = points[..., 2]
    if not np.isfinite(z).any():
        empty = np.zeros(z.shape)
        return empty, empty.astype(bool)
    cells = window_cells(radius_m, float(np.nanmin(z)), focal_px, stride)
    candidates = discontinuities(points, cells, radius_m)
    candidates &= judged(points, pixels, image_shape, radius_m, focal_px)
    score = boundary_score(points, cells, radius_m, min_neighbors, candidates)
    return score, score > threshold
