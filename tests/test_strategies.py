"""The three strategies' proposals on a known bar."""

import math

import numpy as np
import pytest

from skelgrasp.config import DetectorConfig
from skelgrasp.errors import InputError
from skelgrasp.steps.skeleton import centroid, skeleton
from skelgrasp.strategies import get_strategy


def diagonal_bar(angle=0.5):
    ys, xs = np.mgrid[0:200, 0:200]
    u = (xs - 100) * math.cos(angle) + (ys - 100) * math.sin(angle)
    v = -(xs - 100) * math.sin(angle) + (ys - 100) * math.cos(angle)
    return (np.abs(u) <= 60) & (np.abs(v) <= 12)


def propose(name, mask):
    return get_strategy(name)(mask, skeleton(mask), centroid(mask), DetectorConfig())


def test_skeleton_closes_across_the_bar():
    centres, angles = propose("skeleton", diagonal_bar())
    middle = np.hypot(centres[:, 0] - 100, centres[:, 1] - 100) < 30
    assert middle.sum() > 10
    across = 0.5 - math.pi / 2
    assert np.all(np.abs(angles[middle] - across) < 0.05)


def test_centroid_tries_every_orientation_at_the_centroid():
    centres, angles = propose("centroid", diagonal_bar())
    assert np.allclose(centres, centres[0]) and np.allclose(centres[0], (100, 100), atol=0.5)
    assert len(np.unique(np.round(angles, 6))) == DetectorConfig().centroid_angles


def test_major_axis_runs_along_the_bar_and_closes_across():
    centres, angles = propose("major_axis", diagonal_bar())
    direction = centres[-1] - centres[0]
    assert abs(math.atan2(direction[1], direction[0]) - 0.5) < 0.01
    assert np.allclose(angles, 0.5 - math.pi / 2, atol=0.01)
    assert np.linalg.norm(direction) > 100


def test_unknown_strategy():
    with pytest.raises(InputError, match="unknown strategy 'grab'"):
        get_strategy("grab")
