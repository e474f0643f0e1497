"""Step 1a: boundary score (eqs. 1-4) on known geometry."""

import math

import numpy as np
import pytest

from skelgrasp import DetectorConfig
from skelgrasp.cloud import organised_cloud
from skelgrasp.steps.boundary import (
    EDGE_MARGIN,
    BoundaryParams,
    boundary_points,
    boundary_score,
    edge_window_fraction,
    straight_edge_score,
    window_cells,
)
from skelgrasp.types import CameraIntrinsics


def seen_by(camera: CameraIntrinsics, **fields: object) -> dict[str, object]:
    """The keywords of :func:`boundary_points` for ``camera``: the default config's
    parameters, ``fields`` in place of some."""
    return {"image_shape": camera.shape, "focal_px": camera.fx,
            "params": BoundaryParams.from_config(DetectorConfig(), **fields)}


def flat_disc(radius_m: float = 0.05, z: float = 0.8):
    """A flat disc of points facing the camera, nothing around it."""
    camera = CameraIntrinsics(200, 200, 525.0, 525.0, 99.5, 99.5)
    ys, xs = np.mgrid[0:200, 0:200]
    depth = np.full((200, 200), z)
    rx, ry = (xs - camera.cx) * z / camera.fx, (ys - camera.cy) * z / camera.fy
    depth[np.hypot(rx, ry) > radius_m] = 0.0
    return camera, depth, np.hypot(rx, ry)


def test_rim_scores_near_two_over_pi_and_interior_near_zero():
    camera, depth, r = flat_disc()
    points, _ = organised_cloud(depth, camera, stride=1)
    cells = int(window_cells(points, radius_m=0.02, focal_px=camera.fx, stride=1).max())
    score = boundary_score(points, cells=cells, radius_m=0.02)
    rim = (r < 0.05) & (r > 0.05 - 0.0016)
    interior = r < 0.05 - 0.025
    # A half-disc neighbourhood scores 2/pi; the rim of a curved disc a little less.
    assert abs(np.median(score[rim]) - 2 / math.pi) < 0.12
    assert score[interior].max() < 0.02
    assert score[depth == 0].max() == 0.0


def test_boundary_points_mark_the_rim_only():
    camera, depth, r = flat_disc()
    points, pixels = organised_cloud(depth, camera, stride=2)
    score, boundary = boundary_points(points, pixels, **seen_by(camera, stride_px=2))
    rr = r[::2, ::2]
    assert boundary.any()
    # Boundary points sit within ~0.4 r_s of the rim, never in the middle.
    assert rr[boundary].min() > 0.05 - 0.012
    assert not boundary[rr < 0.03].any()


def test_isolated_points_are_not_boundary_points():
    camera = CameraIntrinsics(100, 100, 525.0, 525.0, 49.5, 49.5)
    depth = np.zeros((100, 100))
    depth[50, 50] = 0.8
    depth[50, 52] = 0.8
    points, pixels = organised_cloud(depth, camera)
    _, boundary = boundary_points(points, pixels, **seen_by(camera, stride_px=1))
    assert not boundary.any()


def test_step_edge_marks_the_upper_rim_and_the_lower_side():
    # A 5 cm step: the top's rim and the floor beside it are both one-sided.
    camera = CameraIntrinsics(160, 120, 525.0, 525.0, 79.5, 59.5)
    depth = np.full((120, 160), 0.8)
    depth[:, :80] = 0.75
    points, pixels = organised_cloud(depth, camera)
    _, boundary = boundary_points(points, pixels, **seen_by(camera, stride_px=1))
    cols = np.nonzero(boundary[60])[0]
    assert cols.size > 0
    assert cols.min() >= 70 and cols.max() <= 92
    assert boundary[60, 79] and boundary[60, 80]


def test_points_near_the_image_border_are_not_judged():
    camera, depth, _ = flat_disc(radius_m=1.0)  # a plane filling the image
    points, pixels = organised_cloud(depth, camera)
    _, boundary = boundary_points(points, pixels, **seen_by(camera, stride_px=1))
    assert not boundary.any()


@pytest.mark.parametrize("distance", [0.0, 0.2, 0.3159, 0.5, 0.8])
def test_straight_edge_score_is_the_mean_unit_vector_of_a_cut_disc(distance):
    # Ground truth by summing unit vectors over a fine grid of the disc minus the cap
    # beyond the edge.
    ys, xs = np.mgrid[-1:1:801j, -1:1:801j]
    r = np.hypot(xs, ys)
    keep = (r <= 1) & (r > 0) & (xs <= distance)
    resultant = np.hypot((xs[keep] / r[keep]).sum(), (ys[keep] / r[keep]).sum())
    assert straight_edge_score(distance) == pytest.approx(resultant / keep.sum(), abs=3e-3)


def test_the_prefilter_window_follows_the_threshold():
    # The paper's 0.35 falls at 0.316 of the radius from a straight edge.
    assert edge_window_fraction(0.35) - EDGE_MARGIN == pytest.approx(0.3159, abs=1e-3)
    for threshold in (0.1, 0.2, 0.35, 0.5, 0.6):
        edge = edge_window_fraction(threshold) - EDGE_MARGIN
        assert straight_edge_score(edge) == pytest.approx(threshold, abs=1e-9)
    assert edge_window_fraction(0.7) == EDGE_MARGIN  # above 2/pi nothing scores so high


@pytest.mark.parametrize("threshold", [0.15, 0.35, 0.5])
def test_prefiltered_boundary_points_match_scoring_every_point(threshold):
    # With the window derived from t_h, scoring only the points near a discontinuity
    # finds every boundary point the k-d tree search over all points finds.
    camera, depth, _ = flat_disc()
    points, pixels = organised_cloud(depth, camera, stride=2)
    grid = boundary_points(points, pixels,
                           **seen_by(camera, stride_px=2, threshold=threshold))[1]
    full = boundary_points(points, pixels, **seen_by(camera, stride_px=2, threshold=threshold,
                                                      neighbour_search="kdtree"))[1]
    assert grid.any() and np.array_equal(grid, full)
