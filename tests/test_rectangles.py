"""Step 3: orientation by orthogonal regression of the local skeleton, rectangle size."""

import math

import numpy as np
import pytest

from skelgrasp.steps.rectangles import fold_angle, line_angles, rectangle_size_px


def line(angle, n=41):
    t = np.arange(n) - n // 2
    return np.stack([50 + t * math.cos(angle), 50 + t * math.sin(angle)], axis=1)


@pytest.mark.parametrize("angle", [0.0, math.pi / 2, math.pi / 4, -math.pi / 4, 0.3, -1.2])
def test_direction_of_straight_skeletons_including_axis_aligned(angle):
    points = line(angle)
    got = line_angles(points, points[20:21], radius_px=10)[0]
    assert abs(fold_angle(got - angle)) < 1e-9


def test_pixelated_diagonal():
    points = np.array([(i, i) for i in range(30)], dtype=float)
    assert abs(line_angles(points, points[15:16], radius_px=8)[0] - math.pi / 4) < 1e-9


def test_local_fit_uses_only_the_circle():
    # An L: near the end of one arm the other arm is out of the circle.
    arm1 = np.array([(x, 10) for x in range(10, 60)], dtype=float)
    arm2 = np.array([(10, y) for y in range(11, 60)], dtype=float)
    points = np.concatenate([arm1, arm2])
    got = line_angles(points, np.array([[50.0, 10.0], [10.0, 50.0]]), radius_px=8)
    assert abs(got[0]) < 1e-9 and abs(got[1] - math.pi / 2) < 1e-9


def test_single_point_is_isotropic():
    assert line_angles(np.array([[5.0, 5.0]]), np.array([[5.0, 5.0]]), radius_px=10)[0] == 0.0


def test_fold_angle_range():
    values = fold_angle(np.array([-math.pi / 2, math.pi / 2, math.pi, 3.0, -3.0]))
    assert np.all(values > -math.pi / 2) and np.all(values <= math.pi / 2 + 1e-12)
    assert abs(values[0] - math.pi / 2) < 1e-12 and abs(values[2]) < 1e-12


def test_fold_angle_of_a_float_is_the_arrays_bit_for_bit():
    rng = np.random.default_rng(0)
    angles = np.concatenate([rng.uniform(-20.0, 20.0, 2000), np.arange(-12, 13) * math.pi / 2,
                             np.arange(-12, 13) * math.pi / 6, [0.0, -0.0, 1e-300, -1e-300]])
    folded = fold_angle(angles)
    for angle, expected in zip(angles, folded, strict=True):
        got = fold_angle(float(angle))
        assert isinstance(got, float) and got == expected
        assert math.copysign(1.0, got) == math.copysign(1.0, expected)


def test_wsg50_at_0_8_m_is_close_to_the_papers_80_by_20_px():
    length, width = rectangle_size_px(np.array([0.8]), max_opening_m=0.10, finger_thickness_m=0.025,
                                      focal_px=525.0)
    assert length[0] == pytest.approx(65.625) and width[0] == pytest.approx(16.40625)


def test_large_skeletons_take_the_disc_rows_and_agree_bit_for_bit(monkeypatch):
    from skelgrasp.steps import rectangles

    rng = np.random.default_rng(7)
    ring = np.unique(np.rint(np.stack([200 + 150 * np.cos(t := rng.uniform(0, 6.3, 900)),
                                       200 + 150 * np.sin(t)], axis=1)), axis=0)
    blob = rng.integers(0, 60, (300, 2)).astype(float)  # duplicates included
    shifted = ring[::2] + rng.integers(-3, 4, (len(ring[::2]), 2))  # centres off the points
    for points, centres, radius in ((ring, ring, 10.0), (blob, blob[:250], 5.0),
                                    (ring, shifted, 7.5)):
        assert len(points) * len(centres) > rectangles.PAIR_TABLE_MAX
        fast = line_angles(points, centres, radius_px=radius)
        monkeypatch.setattr(rectangles, "PAIR_TABLE_MAX", 10**12)
        assert np.array_equal(line_angles(points, centres, radius_px=radius), fast)
        monkeypatch.undo()


def test_large_ring_gives_its_tangents():
    # A 1-pixel ring of radius 120 (over 700 pixels): each point's line is the tangent.
    t = np.linspace(0, 2 * math.pi, 4000, endpoint=False)
    ring = np.unique(np.rint(np.stack([200 + 120 * np.cos(t), 200 + 120 * np.sin(t)],
                                      axis=1)), axis=0)
    got = line_angles(ring, ring, radius_px=10.0)
    tangent = np.arctan2(ring[:, 1] - 200, ring[:, 0] - 200) + math.pi / 2
    assert np.abs(fold_angle(got - tangent)).max() < math.radians(4)
