"""The camera samples in the support's frame: where each lies, which are on the support, and
which stand higher than this frame's object height.

The object height is the least height of an object above the support: a floor, raised to
some multiple of the support's own height spread where the sensor is noisy there
(:func:`object_height`).
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

from skelgrasp.masks import as_cells
from skelgrasp.medians import flagged_median
from skelgrasp.types import SupportPlane
from skelgrasp.view import _support_frame
from skelgrasp.view.sampling import support_coordinates
from skelgrasp.view.sparse import sparse_samples

NOISE_SAMPLE_STEP = 4
"""The support's height spread is taken over every this many camera samples along each axis
(thousands of support samples estimate it as well as all of them)."""


def support_spread(h: np.ndarray, on_support: np.ndarray) -> float:
    """The support's own height spread in this frame, the sensor's noise there.

    The robust standard deviation, 1.4826 times the median absolute deviation, of the heights
    of the samples on the support (every :data:`NOISE_SAMPLE_STEP`-th along each axis).

    Parameters
    ----------
    h
        ``h x w`` heights above the support, metres.
    on_support
        ``h x w`` bool, the samples on the support.

    Returns
    -------
    Metres; 0 without any sample on the support.
    """
    deviation = flagged_median(h[::NOISE_SAMPLE_STEP, ::NOISE_SAMPLE_STEP],
                               on_support[::NOISE_SAMPLE_STEP, ::NOISE_SAMPLE_STEP],
                               of_deviations=True)
    return 1.4826 * deviation if math.isfinite(deviation) else 0.0


def object_height(h: np.ndarray, on_support: np.ndarray, *, least_m: float, sigmas: float,
                  most_m: float) -> float:
    """The least height above the support of what is an object in this frame.

    Parameters
    ----------
    h
        ``h x w`` heights above the support, metres.
    on_support
        ``h x w`` bool, the samples on the support.
    least_m
        The least object height (metres).
    sigmas
        The object height in standard deviations of the support's heights
        (:func:`support_spread`), where that is more than ``least_m``.
    most_m
        The most object height (metres).

    Returns
    -------
    Metres.
    """
    return min(most_m, max(least_m, sigmas * support_spread(h, on_support)))


THIN_PIECE_SAMPLES = 3
"""Raised camera samples joined (8-connected) in at least this many, none of them inside a
3 x 3 block of raised samples, are a thin wall's piece, not a speck of depth noise."""


@dataclasses.dataclass(frozen=True)
class SupportFrame:
    """The camera samples in the support's frame: where each lies (``x``, ``y`` on the
    support, ``h`` above it; metres, NaN without depth), which are on the support, its
    height spread (:func:`support_spread`), this frame's object height
    (:func:`object_height`), which samples are raised above it and which of those are a
    sparse surface's."""

    pose: np.ndarray
    x: np.ndarray
    y: np.ndarray
    h: np.ndarray
    on_support: np.ndarray
    spread_m: float
    object_height_m: float
    raised: np.ndarray
    sparse: np.ndarray
    """The raised samples of sparse surfaces (:func:`.sparse.sparse_samples`)."""


def to_support_frame(z: np.ndarray, ray_x: np.ndarray, ray_y: np.ndarray,
                     support: SupportPlane, *, tolerance_m: float, min_object_height_m: float,
                     support_noise_sigmas: float, noisy_object_height_m: float,
                     sparse_surface_m: float = 0.0) -> SupportFrame:
    """The samples in ``support``'s frame.

    Parameters
    ----------
    z
        ``h x w`` float32 sample depth, metres (NaN where missing).
    ray_x, ray_y
        ``1 x w`` and ``h x 1`` float32, the samples' rays (:func:`.sampling.rays`).
    support
        The support plane (camera frame).
    tolerance_m
        Samples within this of the plane (metres) are on the support.
    min_object_height_m, support_noise_sigmas, noisy_object_height_m
        The frame's object height, as :func:`object_height` takes them (metres, a count
        of standard deviations, metres).
    sparse_surface_m
        How far apart a sparse surface's samples may lie (metres,
        :func:`.sparse.sparse_samples`; 0: every speck is dropped).

    Returns
    -------
    :class:`SupportFrame`, its arrays ``h x w``.
    """
    pose = support.frame()
    rotation = pose[:3, :3].astype(np.float32)
    shift = pose[:3, 3] @ pose[:3, :3]
    lx, ly, h = support_coordinates(
        z, ray_x[0], ray_y[:, 0], rotation, shift.astype(np.float32))
    with np.errstate(invalid="ignore"):
        on_support = np.abs(h) <= tolerance_m
        spread = support_spread(h, on_support)
        object_h = min(noisy_object_height_m,
                       max(min_object_height_m, support_noise_sigmas * spread))
        above = h > object_h
    # Depth noise far from the camera lifts lone samples above the support: an object is
    # more than a speck in the image. The opening that takes specks off (and the ragged
    # rims of wider parts) would also erase a wall thinner than three samples, such as a
    # tube's, broken into pieces by dropouts: pieces of the raised samples it takes off,
    # away from what it keeps, stay from THIN_PIECE_SAMPLES up.
    opened = cv2.morphologyEx(above.view(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    rim = cv2.dilate(opened, np.ones((5, 5), np.uint8)).view(bool)
    raised = _support_frame.raised(as_cells(above), as_cells(rim), opened, THIN_PIECE_SAMPLES)
    # A dark or shiny object's few samples are specks too, but among missing depth.
    sparse = sparse_samples(z, h, above, above & ~raised, float(ray_x[0, 1] - ray_x[0, 0]),
                            radius_m=sparse_surface_m)
    return SupportFrame(pose=pose, x=lx, y=ly, h=h, on_support=on_support,
                         spread_m=spread, object_height_m=object_h, raised=raised | sparse,
                         sparse=sparse)
