"""Kinect-v1-like noise for clean depth images (rendered or simulated), pure NumPy.

The model, applied in this order to a depth image in metres (0 or NaN = missing):

1. **Lateral noise** (Nguyen, Izadi, Lovell 2012, "Modeling Kinect Sensor Noise for Improved
   3D Reconstruction and Tracking", 3DIMPVT): each pixel takes the depth of a neighbour
   displaced by a Gaussian offset of ``lateral_sigma_px`` pixels (rounded to whole pixels), so
   depth edges become ragged by about ``sigma_L = 0.8 px`` as measured there; flat surfaces
   are unchanged.
2. **Range limits**: depths outside ``[min_range_m, max_range_m]`` are not measured.
3. **Edge dropouts**: a pixel whose ``edge_window x edge_window`` neighbourhood spans a depth
   jump larger than ``edge_jump_m`` is dropped with probability ``edge_dropout_prob``. This
   stands in for the structured-light sensor's missing pixels along depth discontinuities
   (projector shadow, grazing surfaces); a one-sided shadow band is not modelled.
4. **Axial noise**: Gaussian along the optical axis with the measured
   ``sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2`` metres (Nguyen et al. 2012, eq. for
   10 deg < theta < 60 deg). The extra growth of the noise at grazing angles is not modelled,
   since it needs surface normals.
5. **Disparity quantisation** (off by default): the Kinect v1 measures disparity
   ``d = b f / z`` in steps of 1/8 px (Khoshelham, Oude Elberink 2012), so depth comes in
   steps of ``z^2 / (b f) / 8`` (1.8 mm at 0.8 m). Off by default because the measured
   ``sigma_z`` of step 4 already includes the variance the quantisation adds; turn it on for
   the terraces it leaves on slanted surfaces.
6. **Random dropouts**: isolated pixels lost at a rate of ``random_dropout_prob``.

Missing input pixels (0 or NaN) stay missing (0) in the output. Every random draw comes from
the given :class:`numpy.random.Generator` in a fixed order, so a seed fixes the output.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view


@dataclass(frozen=True)
class KinectNoise:
    """Parameters of :func:`kinect_noise`; the defaults describe a Kinect v1 at 0.4-4 m.

    Lengths in metres, offsets in pixels, probabilities in ``[0, 1]``.
    """

    axial_base_m: float = 0.0012
    """Constant term of ``sigma_z`` (metres)."""
    axial_quadratic_per_m: float = 0.0019
    """Quadratic coefficient of ``sigma_z`` (metres per square metre of ``z - axial_ref_m``)."""
    axial_ref_m: float = 0.4
    """Depth where ``sigma_z`` is smallest (metres)."""
    lateral_sigma_px: float = 0.8
    """Standard deviation of the lateral pixel offset (pixels); 0 turns lateral noise off."""
    min_range_m: float = 0.4
    """Nearest measurable depth (metres)."""
    max_range_m: float = 4.0
    """Farthest measurable depth (metres)."""
    edge_jump_m: float = 0.015
    """Depth jump inside the window that marks a pixel as on a depth edge (metres)."""
    edge_window: int = 3
    """Side of the square window of the edge test (pixels, odd)."""
    edge_dropout_prob: float = 0.5
    """Probability that an edge pixel is dropped."""
    random_dropout_prob: float = 0.002
    """Probability that any pixel is dropped, independently of the others."""
    disparity_step_px: float = 0.0
    """Disparity quantisation step (pixels; the Kinect v1 has 1/8); 0 turns it off."""
    baseline_m: float = 0.075
    """Projector-camera baseline of the quantisation model (metres)."""
    ir_focal_px: float = 580.0
    """Focal length of the infrared camera of the quantisation model (pixels)."""

    def __post_init__(self) -> None:
        for name in ("axial_base_m", "axial_quadratic_per_m", "lateral_sigma_px",
                     "edge_jump_m", "disparity_step_px"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"noise {name} must be >= 0, got {getattr(self, name)}")
        for name in ("edge_dropout_prob", "random_dropout_prob"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"noise {name} must be in [0, 1], got {getattr(self, name)}")
        if not 0 <= self.min_range_m < self.max_range_m:
            raise ValueError(
                f"noise range must satisfy 0 <= min < max, got {self.min_range_m}, "
                f"{self.max_range_m}"
            )
        if self.edge_window < 1 or self.edge_window % 2 == 0:
            raise ValueError(f"noise edge_window must be odd and >= 1, got {self.edge_window}")
        if not (self.baseline_m > 0 and self.ir_focal_px > 0):
            raise ValueError("noise baseline_m and ir_focal_px must be positive")

    def axial_sigma_m(self, depth_m: np.ndarray | float) -> np.ndarray:
        """``sigma_z`` in metres of the axial noise at depth ``depth_m`` (metres)."""
        z = np.asarray(depth_m, dtype=float)
        return self.axial_base_m + self.axial_quadratic_per_m * (z - self.axial_ref_m) ** 2


KINECT_V1_NOISE = KinectNoise()
"""The default model: Kinect v1, lateral and axial noise, edge and random dropouts."""


def kinect_noise(
    depth: np.ndarray, rng: np.random.Generator, *, model: KinectNoise = KINECT_V1_NOISE
) -> np.ndarray:
    """A noisy copy of ``depth`` under ``model``; the input is not modified.

    Parameters
    ----------
    depth : (H, W) float array, metres; 0 or NaN where unknown
        The clean depth image (rendered or simulated).
    rng : numpy.random.Generator
        The source of every random draw, in a fixed order: a seed fixes the output.
    model : KinectNoise
        The noise model's parameters (default: the Kinect v1's).

    Returns
    -------
    (H, W) float array, metres; 0 where unknown
        Of the input's float dtype (float64 for integer input).
    """
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"depth must be a 2-D H x W array, got shape {depth.shape}")
    dtype = depth.dtype if np.issubdtype(depth.dtype, np.floating) else np.dtype(np.float64)
    z = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float64)

    if model.lateral_sigma_px > 0:
        z = _shift_laterally(z, rng, model.lateral_sigma_px)
    z[(z < model.min_range_m) | (z > model.max_range_m)] = 0.0
    valid = z > 0

    # The edge test looks at the noise-free surface, so that the axial noise cannot by
    # itself create edges when edge_jump_m is small.
    on_edge = _depth_jump(z, model.edge_window) > model.edge_jump_m
    edge_drop = on_edge & (rng.random(z.shape) < model.edge_dropout_prob)

    noisy = z + rng.standard_normal(z.shape) * model.axial_sigma_m(z)
    if model.disparity_step_px > 0:
        bf = model.baseline_m * model.ir_focal_px
        with np.errstate(divide="ignore"):
            steps = np.rint(bf / noisy / model.disparity_step_px)
            noisy = bf / (np.maximum(steps, 1.0) * model.disparity_step_px)

    random_drop = rng.random(z.shape) < model.random_dropout_prob
    keep = valid & ~edge_drop & ~random_drop & (noisy > 0)
    return np.where(keep, noisy, 0.0).astype(dtype)


def _shift_laterally(z: np.ndarray, rng: np.random.Generator, sigma_px: float) -> np.ndarray:
    """``z`` resampled at a Gaussian pixel offset per pixel (nearest pixel, clamped)."""
    h, w = z.shape
    dy = np.rint(rng.standard_normal(z.shape) * sigma_px).astype(np.intp)
    dx = np.rint(rng.standard_normal(z.shape) * sigma_px).astype(np.intp)
    rows = np.clip(np.arange(h)[:, None] + dy, 0, h - 1)
    cols = np.clip(np.arange(w)[None, :] + dx, 0, w - 1)
    return z[rows, cols]


def _depth_jump(z: np.ndarray, window: int) -> np.ndarray:
    """Max minus min of the valid (``> 0``) depths in each pixel's window (metres).

    Missing neighbours are ignored, so the border of a hole is not an edge by itself; a pixel
    with no valid neighbour gets 0.
    """
    pad = window // 2
    valid = z > 0
    high = np.pad(np.where(valid, z, -np.inf), pad, constant_values=-np.inf)
    low = np.pad(np.where(valid, z, np.inf), pad, constant_values=np.inf)
    zmax = sliding_window_view(high, (window, window)).max(axis=(-2, -1))
    zmin = sliding_window_view(low, (window, window)).min(axis=(-2, -1))
    with np.errstate(invalid="ignore"):
        jump = zmax - zmin
    return np.where(np.isfinite(jump), jump, 0.0)
