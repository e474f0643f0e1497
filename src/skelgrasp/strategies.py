"""Where to put candidate rectangles on an object: the paper's method and its two baselines.

A strategy maps an object's mask, skeleton and centroid to candidate centres and closing
angles; every strategy's candidates then pass the same final selection (step 4). It says
too what the search may ask of it (:attr:`Strategy.on_skeleton`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from skelgrasp.config import DetectorConfig
from skelgrasp.errors import InputError
from skelgrasp.steps.rectangles import fold_angle, line_angles
from skelgrasp.steps.skeleton import pixels_of

Proposals = tuple[np.ndarray, np.ndarray]
"""``(centres_px (n, 2) float (x, y), closing_angles_rad (n,))``."""

Propose = Callable[[np.ndarray, np.ndarray, tuple[float, float], DetectorConfig], Proposals]
"""``propose(mask, skeleton, centroid_px, config) -> Proposals``."""


@dataclass(frozen=True)
class Strategy:
    """Where one strategy puts its rectangles, and what the search may ask of it."""

    name: str
    propose: Propose
    on_skeleton: bool
    """Its rectangles lie on the skeleton it is given: an empty one gives none, and the
    search can try the skeleton's core and its pruned branches in turn
    (:mod:`skelgrasp.search`)."""

    def __call__(self, mask: np.ndarray, skeleton: np.ndarray,
                 centroid_px: tuple[float, float], config: DetectorConfig) -> Proposals:
        """The rectangles on one object: its ``H x W`` bool ``mask`` and ``skeleton``, its
        centroid (pixels ``(x, y)``)."""
        return self.propose(mask, skeleton, centroid_px, config)


def skeleton_strategy(mask: np.ndarray, skeleton: np.ndarray, centroid_px: tuple[float, float],
                      config: DetectorConfig) -> Proposals:
    """The paper's method: a rectangle at every skeleton pixel, closing across the local
    skeleton line (Section III-C), so that the fingers straddle the object's central axis.

    Parameters
    ----------
    mask : (h, w) bool array
        The object's region (window pixels); not read.
    skeleton : (h, w) bool array
        Its skeleton.
    centroid_px : (x, y) floats, pixels
        Its centroid; not read.
    config : DetectorConfig
        ``skeleton_radius_px``, the local line's reach.

    Returns
    -------
    centres_px : (n, 2) float array, pixels
        One centre per skeleton pixel ``(x, y)``.
    angles_rad : (n,) float array, radians
        The closing axes, in ``(-pi/2, pi/2]``.
    """
    centres = pixels_of(skeleton).astype(float)
    along = line_angles(centres, centres, radius_px=config.skeleton_radius_px)
    return centres, fold_angle(along + math.pi / 2)


def centroid_strategy(mask: np.ndarray, skeleton: np.ndarray, centroid_px: tuple[float, float],
                      config: DetectorConfig) -> Proposals:
    """Baseline 1 (Section IV-D-2): rectangles at the mask's centroid, at
    ``config.centroid_angles`` orientations evenly over a half turn.

    Parameters
    ----------
    mask, skeleton : (h, w) bool arrays
        The object's region and skeleton (window pixels); not read.
    centroid_px : (x, y) floats, pixels
        The region's centroid.
    config : DetectorConfig
        ``centroid_angles``.

    Returns
    -------
    centres_px : (centroid_angles, 2) float array, pixels
        The centroid, repeated.
    angles_rad : (centroid_angles,) float array, radians
        The closing axes, in ``(-pi/2, pi/2]``.
    """
    angles = fold_angle(np.arange(config.centroid_angles) * math.pi / config.centroid_angles)
    centres = np.repeat(np.asarray(centroid_px, dtype=float)[None, :], len(angles), axis=0)
    return centres, angles


def major_axis_strategy(mask: np.ndarray, skeleton: np.ndarray,
                        centroid_px: tuple[float, float], config: DetectorConfig) -> Proposals:
    """Baseline 2 (Section IV-D-2): PCA of the mask's pixels; rectangles every
    ``config.major_axis_step_px`` along the major axis through the centroid, all closing
    perpendicular to it.

    Parameters
    ----------
    mask : (h, w) bool array
        The object's region (window pixels).
    skeleton : (h, w) bool array
        Its skeleton; not read.
    centroid_px : (x, y) floats, pixels
        The region's centroid.
    config : DetectorConfig
        ``major_axis_step_px``, the centres' spacing (pixels).

    Returns
    -------
    centres_px : (n, 2) float array, pixels
        Centres along the major axis ``(x, y)``, within the region's extent.
    angles_rad : (n,) float array, radians
        The closing axis, perpendicular to the major axis, the same for all.
    """
    pixels = pixels_of(mask).astype(float)
    major = line_angles(pixels, np.asarray([centroid_px]), radius_px=math.inf)[0]
    direction = np.array([math.cos(major), math.sin(major)])
    reach = (pixels - np.asarray(centroid_px)) @ direction
    steps = np.arange(math.ceil(reach.min() / config.major_axis_step_px),
                      math.floor(reach.max() / config.major_axis_step_px) + 1)
    offsets = steps * config.major_axis_step_px
    centres = np.asarray(centroid_px)[None, :] + offsets[:, None] * direction[None, :]
    angles = np.full(len(centres), float(fold_angle(major + math.pi / 2)))
    return centres, angles


STRATEGIES: dict[str, Strategy] = {
    "skeleton": Strategy("skeleton", skeleton_strategy, on_skeleton=True),
    "centroid": Strategy("centroid", centroid_strategy, on_skeleton=False),
    "major_axis": Strategy("major_axis", major_axis_strategy, on_skeleton=False),
}


def get_strategy(name: str) -> Strategy:
    """The strategy registered under ``name``; an unknown name is an :class:`InputError`."""
    try:
        return STRATEGIES[name]
    except KeyError:
        raise InputError(f"unknown strategy {name!r}; choose from "
                         f"{', '.join(STRATEGIES)}") from None
