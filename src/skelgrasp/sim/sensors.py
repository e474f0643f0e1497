"""Depth sensors for the simulated camera: resolution, focal length, noise and dropouts.

A :class:`SensorModel` turns the renderer's exact z-depth into what a real sensor would give:
the axial noise, lateral jitter, range limits, edge dropouts and quantisation of
:class:`skelgrasp.noise.KinectNoise` (its ``sigma_z(z) = a + b (z - z0)^2`` covers the
quadratic growth of every triangulating sensor here), plus what that model leaves out:

* **shadows**: pixels the projector (or a stereo camera's second imager), ``baseline_m``
  along the image's +x, does not see; the band left of a near object's edge, where the
  triangulation has no partner (:func:`projector_shadow`);
* **dark and shiny surfaces**: pixels of an object whose albedo (its colour's luminance) is
  below :data:`DARK_ALBEDO`, or whose surface is specular (``ObjectModel.shiny``: foil,
  polished metal), are lost with the sensor's ``dark_dropout_prob`` / ``shiny_dropout_prob``:
  the pattern is absorbed, or reflected away from the camera.

``skelgrasp sim --sensor NAME`` picks one of :data:`SENSORS`; without it the camera is the
Kinect v1 of :data:`DEFAULT_SENSOR`, the noise model the simulator always had (no shadows,
no material dropouts), so runs without ``--sensor`` give the numbers they gave before.

The figures, their sources, and what is assumed where no source gives a number (every
``sigma_z`` in metres with ``z`` in metres; the random dropout rates, lateral jitter of the
stereo sensor and the material dropout rates are assumptions):

========== ====================== ============================== ============================
sensor      resolution, focal     axial noise ``sigma_z(z)``      range, baseline, dropouts
========== ====================== ============================== ============================
kinect      640 x 480, 525 px      0.0012 + 0.0019 (z - 0.4)^2    0.4 - 4 m; 75 mm; edges 0.5,
            (Kinect v1 RGB-D       (Nguyen, Izadi, Lovell 2012,   random 0.002; dark 0.9,
            datasets' default)     3DIMPVT); lateral 0.8 px       shiny 0.8 (assumed)
primesense  640 x 480, 570.3 px    0.0016 z^2: "4 cm at 5 m",     Carmine 1.09 short range
            (OpenNI's PS1080       quadratic (Khoshelham, Oude    0.35 - 1.4 m (data sheet);
            VGA depth focal)       Elberink 2012, Sensors 12);    75 mm (ISPRS Archives
                                   disparity in 1/8 px steps      XXXIX-B3, 2012); edges 0.5,
                                   (same paper); lateral 0.8 px   random 0.002; dark 0.9,
                                                                  shiny 0.8
phoxi       1032 x 772, 1180 px    1.35e-4 z^2: 0.1 mm at its     PhoXi 3D Scanner M: 0.458 -
            (PhoXi M in its        0.86 m sweet spot (the data    1.118 m (data sheet); about
            0.8 Mpx mode; 47.5 x   sheet's temporal noise, on     0.27 m (estimated from its
            36 deg projection      80 % albedo); no lateral       40 cm body, not stated);
            angles, Photoneo wiki) jitter                         edges 0.5, random 0.0005;
                                                                  dark 0.5, shiny 0.6
d435        848 x 480, 435 px      z^2 0.08 / (435 px x 50 mm)    0.19 - 10 m (Min-Z 28 cm at
            (data sheet: 87 +- 3   = 0.00368 z^2: the data        1280 px, scaled); 50 mm
            x 58 +- 1 deg depth    sheet's RMS error formula at   (data sheet); edges 0.5,
            field of view; 848 x   its typical 0.08 px subpixel   random 0.005; dark 0.6,
            480 Intel's best       (0.7 % at 2 m; its bound is    shiny 0.7; lateral 0.5 px
            depth mode)            2 % at 2 m)                    (assumed)
========== ====================== ============================== ============================

Data sheets: Intel RealSense D400 Series Product Family Datasheet (337029); PrimeSense
Carmine 1.08/1.09 data sheet; Photoneo PhoXi 3D Scanner M specification.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from skelgrasp.noise import KINECT_V1_NOISE, KinectNoise, kinect_noise
from skelgrasp.types import KINECT_V1, CameraIntrinsics

SensorName = Literal["kinect", "primesense", "phoxi", "d435"]
SENSOR_NAMES: tuple[SensorName, ...] = get_args(SensorName)

DARK_ALBEDO = 0.1
"""A surface whose albedo (the luminance of its colour, 0 - 1) is below this is dark: black
plastic, dark rubber."""


@dataclass(frozen=True)
class SensorModel:
    """One depth sensor: its image, its noise, and where it loses depth."""

    name: str
    camera: CameraIntrinsics
    noise: KinectNoise
    """Axial and lateral noise, range, edge and random dropouts, quantisation."""
    baseline_m: float = 0.0
    """Projector (or second imager) offset along the image's +x; 0: no shadows."""
    dark_dropout_prob: float = 0.0
    """Probability that a pixel of a dark surface (:data:`DARK_ALBEDO`) gives no depth."""
    shiny_dropout_prob: float = 0.0
    """Probability that a pixel of a specular surface gives no depth."""

    def __post_init__(self) -> None:
        if not self.baseline_m >= 0:
            raise ValueError(f"sensor baseline_m must be >= 0, got {self.baseline_m}")
        for name in ("dark_dropout_prob", "shiny_dropout_prob"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"sensor {name} must be in [0, 1], got {getattr(self, name)}")


DEFAULT_SENSOR = SensorModel("default", KINECT_V1, KINECT_V1_NOISE)
"""The simulator's camera without ``--sensor``: a Kinect v1, no shadows, no material
dropouts (the model of :mod:`skelgrasp.noise` alone)."""

SENSORS: dict[SensorName, SensorModel] = {
    "kinect": SensorModel("kinect", KINECT_V1, KINECT_V1_NOISE, baseline_m=0.075,
                          dark_dropout_prob=0.9, shiny_dropout_prob=0.8),
    "primesense": SensorModel(
        "primesense", CameraIntrinsics(640, 480, 570.3, 570.3, 319.5, 239.5),
        KinectNoise(axial_base_m=0.0, axial_quadratic_per_m=0.0016, axial_ref_m=0.0,
                    min_range_m=0.35, max_range_m=1.4, disparity_step_px=1 / 8,
                    baseline_m=0.075, ir_focal_px=570.3),
        baseline_m=0.075, dark_dropout_prob=0.9, shiny_dropout_prob=0.8),
    "phoxi": SensorModel(
        "phoxi", CameraIntrinsics(1032, 772, 1180.0, 1180.0, 515.5, 385.5),
        KinectNoise(axial_base_m=0.0, axial_quadratic_per_m=1.35e-4, axial_ref_m=0.0,
                    lateral_sigma_px=0.0, min_range_m=0.458, max_range_m=1.118,
                    random_dropout_prob=0.0005),
        baseline_m=0.27, dark_dropout_prob=0.5, shiny_dropout_prob=0.6),
    "d435": SensorModel(
        "d435", CameraIntrinsics(848, 480, 435.0, 435.0, 423.5, 239.5),
        KinectNoise(axial_base_m=0.0, axial_quadratic_per_m=0.08 / (435.0 * 0.050),
                    axial_ref_m=0.0, lateral_sigma_px=0.5, min_range_m=0.19,
                    max_range_m=10.0, random_dropout_prob=0.005),
        baseline_m=0.050, dark_dropout_prob=0.6, shiny_dropout_prob=0.7),
}
"""The sensors of ``--sensor``, with the figures of the module's table."""


def sensor_model(name: str | None) -> SensorModel:
    """The sensor called ``name`` (one of :data:`SENSOR_NAMES`), :data:`DEFAULT_SENSOR` for
    None; :class:`ValueError` for another name.

    Returns
    -------
    SensorModel
    """
    if name is None:
        return DEFAULT_SENSOR
    if name not in SENSORS:
        raise ValueError(f"unknown sensor {name!r}; choose from {', '.join(SENSOR_NAMES)}")
    return SENSORS[name]


def albedo(rgba: tuple[float, ...]) -> float:
    """The luminance (Rec. 709) of a linear colour, 0 (black) - 1 (white)."""
    r, g, b = rgba[:3]
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


def projector_shadow(depth_m: np.ndarray, *, baseline_m: float, focal_px: float
                     ) -> np.ndarray:
    """``H x W`` bool: the valid pixels of ``depth_m`` that a projector (or second imager)
    ``baseline_m`` along the camera's +x does not see.

    In the projector's image a pixel ``u`` at depth ``z`` lands at ``u - f b / z``; what it
    sees along a row keeps its order, so a pixel that lands to the right of where a pixel
    right of it lands is hidden behind that one (half a pixel of slack for the rendering's
    sampling). The shadow falls left of near objects, about ``f b (1/z_near - 1/z_far)``
    pixels wide (8 px for a 10 cm box at 0.8 m under a Kinect).

    Parameters
    ----------
    depth_m : (H, W) float array, metres
        Exact z-depth; 0 where nothing was hit.
    baseline_m : float, metres
        The projector's offset along the camera's +x.
    focal_px : float, pixels
        The camera's focal length.

    Returns
    -------
    (H, W) bool array
        The shadowed pixels.
    """
    valid = depth_m > 0
    columns = np.arange(depth_m.shape[1], dtype=np.float64)
    with np.errstate(divide="ignore"):
        lands = np.where(valid, columns - focal_px * baseline_m / depth_m, np.inf)
    right = np.minimum.accumulate(lands[:, ::-1], axis=1)[:, ::-1]
    beyond = np.concatenate([right[:, 1:], np.full((depth_m.shape[0], 1), np.inf)], axis=1)
    return valid & (lands > beyond + 0.5)


def sensor_depth(depth_m: np.ndarray, dark: np.ndarray | None, shiny: np.ndarray | None,
                 rng: np.random.Generator, *, sensor: SensorModel, focal_px: float
                 ) -> np.ndarray:
    """What ``sensor`` measures of the exact z-depth ``depth_m`` (``H x W`` metres, 0 =
    nothing): :func:`skelgrasp.noise.kinect_noise` under the sensor's noise, then its
    shadows (at the rendered camera's ``focal_px``) and its losses on the ``dark`` and
    ``shiny`` pixels (``H x W`` bool, or None for none) set to 0.

    The noise's draws come first and in the same order as ``kinect_noise``'s own, so
    :data:`DEFAULT_SENSOR` gives exactly what ``kinect_noise(depth_m, rng)`` gives.

    Parameters
    ----------
    depth_m : (H, W) float array, metres
        Exact z-depth; 0 where nothing was hit.
    dark, shiny : (H, W) bool arrays, optional
        The pixels of dark and of shiny surfaces.
    rng : numpy.random.Generator
        The noise's draws.
    sensor : SensorModel
        The sensor's noise, shadows and losses.
    focal_px : float, pixels
        The rendered camera's focal length.

    Returns
    -------
    (H, W) float array, metres
        The measured depth; 0 where unknown.
    """
    noisy = kinect_noise(depth_m, rng, model=sensor.noise)
    lost = np.zeros(depth_m.shape, dtype=bool)
    if sensor.baseline_m > 0:
        lost |= projector_shadow(depth_m, baseline_m=sensor.baseline_m, focal_px=focal_px)
    for surface, prob in ((dark, sensor.dark_dropout_prob), (shiny, sensor.shiny_dropout_prob)):
        if prob > 0 and surface is not None and surface.any():
            lost |= surface & (rng.random(depth_m.shape) < prob)
    if lost.any():
        noisy[lost] = 0.0
    return noisy
