"""The compiled kernels (``src/skelgrasp/**/_*.pyx``) give what their NumPy references
(``tests/reference``) or OpenCV give, bit for bit: on cases that reach each kernel's every
branch (off the image, missing depth, ties, empty inputs) and on hypothesis's inputs."""

import dataclasses
import math
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np
import pytest
from helpers.optional import require

require("hypothesis", "needs the dev extra's hypothesis")

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402
from reference import boundary as reference_boundary  # noqa: E402
from reference import clearance as reference_clearance  # noqa: E402
from reference import cloud as reference_cloud  # noqa: E402
from reference import contacts as reference_contacts  # noqa: E402
from reference import contour as reference_contour  # noqa: E402
from reference import extent as reference_extent  # noqa: E402
from reference import fill as reference_fill  # noqa: E402
from reference import fingers as reference_fingers  # noqa: E402
from reference import intruders as reference_intruders  # noqa: E402
from reference import jaws as reference_jaws  # noqa: E402
from reference import masks as reference_masks  # noqa: E402
from reference import medians as reference_medians  # noqa: E402
from reference import rectangles as reference_rectangles  # noqa: E402
from reference import region as reference_region  # noqa: E402
from reference import render as reference_render  # noqa: E402
from reference import ring as reference_ring  # noqa: E402
from reference import sampling as reference_sampling  # noqa: E402
from reference import selection as reference_selection  # noqa: E402
from reference import shadows as reference_shadows  # noqa: E402
from reference import support as reference_support  # noqa: E402
from reference import support_frame as reference_support_frame  # noqa: E402
from reference import surfaces as reference_surfaces  # noqa: E402
from reference import walls as reference_walls  # noqa: E402
from reference import workspace as reference_workspace  # noqa: E402
from test_real import read  # noqa: E402

from skelgrasp import DetectorConfig, _cloud, medians, morphology  # noqa: E402
from skelgrasp.cloud import MAX_PLAUSIBLE_DEPTH_M, organised_cloud  # noqa: E402
from skelgrasp.fit import _contacts, clearance, contacts, fingers, jaws  # noqa: E402
from skelgrasp.fit.clearance import Footing  # noqa: E402
from skelgrasp.masks import (  # noqa: E402
    part_areas,
    part_extents,
    part_maxima,
    part_summary,
    relabelled,
)
from skelgrasp.steps import (  # noqa: E402
    _boundary,
    _contour,
    _rectangles,
    _region,
    _surfaces,
    boundary,
    rectangles,
    region,
    selection,
)
from skelgrasp.steps.contour import closed_contour, link_neighbours  # noqa: E402
from skelgrasp.steps.skeleton import centroid  # noqa: E402
from skelgrasp.synthetic import add_noise, clutter_scene  # noqa: E402
from skelgrasp.types import CameraIntrinsics, GripperSpec  # noqa: E402
from skelgrasp.view import (  # noqa: E402
    ViewParams,
    _extent,
    _fill,
    _intruders,
    _ring,
    _sampling,
    _support,
    _support_frame,
    _walls,
    _workspace,
    extent,
    fill,
    intruders,
    render,
    sampling,
    support,
    view_builder,
    workspace,
)


def assert_same(fast, slow):
    """Equal arrays of equal dtype and shape, NaN where NaN, through tuples (None: both)."""
    if fast is None or slow is None:
        assert fast is slow
        return
    if isinstance(fast, tuple):
        assert isinstance(slow, tuple) and len(fast) == len(slow)
        for a, b in zip(fast, slow, strict=True):
            assert_same(a, b)
        return
    fast, slow = np.asarray(fast), np.asarray(slow)
    assert fast.dtype == slow.dtype and fast.shape == slow.shape
    assert np.array_equal(fast, slow, equal_nan=True)


def floats(dtype, shape, **bounds):
    """Hypothesis arrays of ``dtype`` and ``shape`` (a strategy), finite within bounds."""
    return hnp.arrays(dtype, shape, elements=st.floats(width=np.dtype(dtype).itemsize * 8,
                                                       allow_nan=False, **bounds))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_flagged_medians_are_numpys(dtype):
    rng = np.random.default_rng(0)
    for shape in [(1, 1), (1, 2), (7, 9), (60, 80), (61, 81)]:  # odd and even counts
        values = rng.standard_normal(shape).astype(dtype)
        values[:, :1] = np.round(values[:, :1], 1)  # ties
        for flags in (rng.random(shape) < 0.6, np.ones(shape, bool), np.zeros(shape, bool)):
            for window in ((slice(None), slice(None)), (slice(None, None, 2), slice(1, None))):
                for deviations in (False, True):
                    assert_same(
                        medians.flagged_median(values[window], flags[window],
                                               of_deviations=deviations),
                        reference_medians.flagged_median(values[window], flags[window],
                                                         of_deviations=deviations))


@settings(max_examples=300, deadline=None)
@given(st.sampled_from([np.float32, np.float64]).flatmap(
    lambda dtype: floats(dtype, hnp.array_shapes(min_dims=2, max_dims=2, max_side=12),
                         min_value=-1e6, max_value=1e6)),
       st.integers(0, 2**32 - 1), st.booleans())
def test_flagged_medians_are_numpys_on_any_values(values, seed, deviations):
    flags = np.random.default_rng(seed).random(values.shape) < 0.5
    assert_same(medians.flagged_median(values, flags, of_deviations=deviations),
                reference_medians.flagged_median(values, flags, of_deviations=deviations))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_valid_medians_are_numpys(dtype):
    rng = np.random.default_rng(1)
    for shape in [(1, 1), (2, 3), (60, 80), (61, 81)]:
        values = rng.uniform(0.2, 3.0, shape).astype(dtype)
        values[rng.random(shape) < 0.2] = 0.0
        values[rng.random(shape) < 0.1] = np.nan
        values[rng.random(shape) < 0.05] = -1.0
        values[rng.random(shape) < 0.02] = np.inf
        fast = medians.valid_median(values)
        assert fast == reference_medians.valid_median(values)
        assert fast[0] == np.count_nonzero(np.isfinite(values) & (values > 0))
    for empty in (np.zeros((3, 4), dtype), np.full((2, 2), np.nan, dtype)):
        assert_same(medians.valid_median(empty), (0, np.nan))
    even = np.array([[1.0, 2.0], [0.0, np.nan]], dtype)  # the mean of the two middle ones
    assert medians.valid_median(even) == reference_medians.valid_median(even) == (2, 1.5)


def opencv_closing(mask, size):
    return cv2.morphologyEx(mask.view(np.uint8), cv2.MORPH_CLOSE,
                            cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)))


@pytest.mark.parametrize("seed", range(3))
def test_packed_closing_is_opencvs(seed):
    rng = np.random.default_rng(seed)
    for _ in range(120):
        # Rows of one word and of several, ending mid-word; masks sparse to full; views.
        shape = (int(rng.integers(1, 70)), int(rng.choice([1, 5, 63, 64, 65, 130, 257])))
        size = int(rng.choice([7, 9, 13, 27, 41]))
        mask = rng.random((shape[0] + 3, shape[1] + 5)) < rng.random()
        mask = mask[1:1 + shape[0], 2:2 + shape[1]]
        assert_same(morphology.close_ellipse(mask, size), opencv_closing(mask, size))


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.bool_, hnp.array_shapes(min_dims=2, max_dims=2, max_side=140)),
       st.sampled_from([3, 5, 7, 9, 11, 13, 21, 41]))
def test_closing_is_opencvs_on_any_mask(mask, size):
    assert_same(morphology.close_ellipse(mask, size), opencv_closing(mask, size))


def opencv_erosion(mask, size):
    return cv2.erode(mask.view(np.uint8),
                     cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)))


@pytest.mark.parametrize("seed", range(3))
def test_packed_erosion_is_opencvs(seed):
    rng = np.random.default_rng(10 + seed)
    for _ in range(120):
        # As the closing's: one word a row and several, sparse to full, views; and the
        # edges, where nothing erodes in (a full mask stays full).
        shape = (int(rng.integers(1, 70)), int(rng.choice([1, 5, 63, 64, 65, 130, 257])))
        size = int(rng.choice([7, 9, 13, 27, 41]))
        mask = rng.random((shape[0] + 3, shape[1] + 5)) < 1 - rng.random() ** 3
        mask = mask[1:1 + shape[0], 2:2 + shape[1]]
        assert_same(morphology.erode_ellipse(mask, size), opencv_erosion(mask, size))
    full = np.ones((30, 70), dtype=bool)
    assert morphology.erode_ellipse(full, 27).all()
    full[15, 35] = False  # one hole takes the ellipse's cells around it
    assert_same(morphology.erode_ellipse(full, 27) == 0,
                np.pad(morphology.ellipse(27), ((2, 1), (22, 21))).astype(bool))


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.bool_, hnp.array_shapes(min_dims=2, max_dims=2, max_side=140)),
       st.sampled_from([3, 5, 7, 9, 11, 13, 21, 41]))
def test_erosion_is_opencvs_on_any_mask(mask, size):
    assert_same(morphology.erode_ellipse(mask, size), opencv_erosion(mask, size))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_organised_cloud_is_numpys(dtype):
    rng = np.random.default_rng(7)
    depth = rng.uniform(0.4, 1.2, (61, 83)).astype(dtype)
    depth[rng.random(depth.shape) < 0.1] = 0  # missing
    depth[rng.random(depth.shape) < 0.05] = np.nan
    depth[rng.random(depth.shape) < 0.05] = -0.5  # not a measurement
    depth[0, :2] = (np.inf, -np.inf)
    camera = CameraIntrinsics(width=83, height=61, fx=71.3, fy=69.9, cx=40.7, cy=-3.25)
    for stride in (1, 3, 4):
        for image in (depth, depth[::-1]):  # and a view, its rows backwards
            fast = organised_cloud(image, camera, stride=stride)
            assert_same(fast, reference_cloud.organised_cloud(image, camera, stride=stride))
            assert fast[0].shape == (-(-61 // stride), -(-83 // stride), 3)
            assert np.isnan(fast[0][..., 2]).any() and np.isfinite(fast[0][..., 2]).any()
    integers = (np.nan_to_num(depth, posinf=0, neginf=0).clip(0) * 1000).astype(np.uint16)
    assert_same(organised_cloud(integers, camera),
                reference_cloud.organised_cloud(integers, camera))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_depth_counts_are_numpys(dtype):
    rng = np.random.default_rng(0)
    depth = rng.uniform(-1.0, 40.0, (120, 160)).astype(dtype)
    depth[rng.random(depth.shape) < 0.1] = np.nan
    depth[0, :4] = (np.inf, 0.0, 20.0, -np.inf)  # 20 is not beyond 20
    for step in (1, 4):
        counts = _cloud.depth_counts(depth, step, MAX_PLAUSIBLE_DEPTH_M)
        assert counts == reference_cloud.depth_counts(depth, step, MAX_PLAUSIBLE_DEPTH_M)
        assert 0 < counts[1] < counts[0]


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([np.float32, np.float64]).flatmap(
    lambda dtype: hnp.arrays(dtype, hnp.array_shapes(min_dims=2, max_dims=2, max_side=30))),
       st.integers(1, 5), st.floats(-10, 10))
def test_depth_kernels_are_numpys_on_any_depth(depth, stride, limit):
    camera = CameraIntrinsics(width=depth.shape[1], height=depth.shape[0], fx=500.0, fy=510.0,
                              cx=depth.shape[1] / 2, cy=depth.shape[0] / 2)
    with np.errstate(all="ignore"):  # huge depths overflow to inf in both
        assert_same(organised_cloud(depth, camera, stride=stride),
                    reference_cloud.organised_cloud(depth, camera, stride=stride))
    assert (_cloud.depth_counts(depth, stride, limit)
            == reference_cloud.depth_counts(depth, stride, limit))


def opencv_centroid(mask):
    moments = cv2.moments(mask.view(np.uint8), binaryImage=True)
    return moments["m10"] / moments["m00"], moments["m01"] / moments["m00"]


def test_centroid_is_opencvs_moments():
    rng = np.random.default_rng(4)
    for share in (0.001, 0.3, 1.0):
        mask = rng.random((70, 90)) < share
        mask[rng.integers(70), rng.integers(90)] = True
        for cells in (mask, mask[5:60, 3:80:2]):  # contiguous, and a view with steps
            if cells.any():
                fast = centroid(cells)
                assert fast == opencv_centroid(cells)
                assert all(isinstance(v, float) for v in fast)


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.bool_, hnp.array_shapes(min_dims=2, max_dims=2, max_side=200)))
def test_centroid_is_opencvs_moments_on_any_mask(mask):
    if mask.any():
        assert centroid(mask) == opencv_centroid(mask)


@pytest.mark.parametrize("seed", range(6))
def test_link_neighbours_are_the_k_d_trees(seed):
    rng = np.random.default_rng(seed)
    # Grid points (equal distances everywhere, rows cut among them) and random ones.
    grid = np.stack(np.meshgrid(np.arange(15), np.arange(15)), -1).reshape(-1, 2) * 0.006
    points = (np.concatenate([grid, np.full((len(grid), 1), 0.5)], axis=1) if seed % 2
              else rng.random((int(rng.integers(2, 400)), 3)) * 0.1)
    k = int(rng.integers(3, 30))
    radius = float(rng.choice([0.012, 0.02]))
    assert_same(link_neighbours(points, link_radius_m=radius, k=k),
                reference_contour.link_neighbours(points, link_radius_m=radius, k=k))


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float64, st.tuples(st.integers(0, 60), st.just(3)),
                  elements=st.integers(0, 6).map(lambda v: v * 0.004)),
       st.integers(1, 12), st.sampled_from([0.004, 0.0075, 0.012]))
def test_link_neighbours_are_the_k_d_trees_on_any_points(points, k, radius):
    # Points on a coarse grid: repeated points and equal distances everywhere.
    assert_same(link_neighbours(points, link_radius_m=radius, k=k),
                reference_contour.link_neighbours(points, link_radius_m=radius, k=k))


def test_walk_start_is_numpys():
    rng = np.random.default_rng(3)
    points = rng.uniform([-0.1, -0.1, 0.6], [0.1, 0.1, 0.7], (300, 3))
    points[::7, 2] = 0.6  # ties for the nearest: the first wins
    neighbours = link_neighbours(points, link_radius_m=0.02)
    for links in (0, 1, 3, 24):
        for share in (0.0, 0.3, 1.0):
            available = rng.random(len(points)) < share
            fast = _contour.walk_start(points, neighbours, available.view(np.uint8), links,
                                       0.03, 0.01)
            slow = reference_contour.walk_start(points, neighbours, available, links, 0.03,
                                                0.01)
            assert fast[0] == slow[0] and (fast[0] >= 0) == (share > 0 and links < 24)
            if fast[0] >= 0:
                assert_same(fast[1].view(bool), np.stack(slow[1:]))


def ring_band(rng, shift=0.0, radius=0.045, gap=False):
    """Grid points (3 mm apart) in a band 8 mm wide around a ring, as boundary points are;
    ``gap``: a third of it missing."""
    grid = np.arange(-0.06, 0.06, 0.003)
    x, y = (a.ravel() for a in np.meshgrid(grid, grid))
    band = (np.abs(np.hypot(x, y) - radius) < 0.004) & ~(gap & (x > 0.02))
    return np.stack([x[band] + shift, y[band], 0.6 + rng.normal(0, 0.001, band.sum())], axis=1)


def walk_all(points, available, rng):
    """Every walk until no point is left, by the kernels and by the reference: the same
    loops and visits; how many loops closed."""
    neighbours = link_neighbours(points, link_radius_m=0.005)
    loops = 0
    while available.any():
        options = dict(link_radius_m=0.005, min_points=10, min_extent_m=0.02,
                       min_width_m=float(rng.uniform(0, 0.02)),
                       min_start_links=int(rng.integers(0, 4)))
        fast = closed_contour(points, neighbours, available, **options)
        slow = reference_contour.closed_contour(points, neighbours, available, **options)
        assert_same(fast[1], slow[1])
        assert (fast[0] is None) == (slow[0] is None)
        if fast[0] is not None:
            assert_same(fast[0], slow[0])
            loops += 1
        available = available & ~fast[1]
    return loops


def test_closed_contour_is_the_python_walk_on_a_ring():
    rng = np.random.default_rng(0)
    points = ring_band(rng)
    assert walk_all(points, np.ones(len(points), dtype=bool), rng) == 1


@pytest.mark.parametrize("seed", range(6))
def test_closed_contour_is_the_python_walk(seed):
    rng = np.random.default_rng(seed)
    # Two rings, one with a gap, and scattered points below them, some not available.
    points = np.concatenate([ring_band(rng), ring_band(rng, 0.15, 0.03, gap=True),
                             rng.uniform([-0.1, -0.1, 0.55], [0.2, 0.1, 0.7], (80, 3))])
    walk_all(points, rng.random(len(points)) < 0.95, rng)


def test_line_angles_are_numpys():
    # Skeleton-like whole pixels, with a centroid off the grid and every pixel in reach;
    # few pairs (summed pair by pair) and many (the disc's runs).
    rng = np.random.default_rng(9)
    points = np.unique(rng.integers(0, 120, (200, 2)), axis=0).astype(float)
    many = np.unique(rng.integers(0, 400, (900, 2)), axis=0).astype(float)
    for pixels, centres, radius in ((points, points, 10.0), (points, points[:40], 3.0),
                                    (points, np.array([[57.3, 61.8]]), math.inf),
                                    (many, many, 12.0)):
        fast = rectangles.line_angles(pixels, centres, radius_px=radius)
        assert_same(fast, reference_rectangles.line_angles(pixels, centres, radius_px=radius))
        assert np.isfinite(fast).all() and (len(fast) == 1 or len(np.unique(fast)) > 2)
    # Off the grid the pairs are summed in another order than the matrix product's.
    off = rectangles.line_angles(points + 0.25, points, radius_px=10.0)
    assert np.allclose(off, reference_rectangles.line_angles(points + 0.25, points,
                                                             radius_px=10.0), atol=1e-9)


def test_directions_fold_as_numpy():
    # The fold at its edges (twice the angle: +-pi folds to pi/2), NaN, and tiny scatter.
    rng = np.random.default_rng(9)
    theta2 = np.concatenate([[math.pi, -math.pi, 0.0, np.nan, 3.0, -2 * math.pi, -0.0],
                             rng.uniform(-math.pi, math.pi, 500),
                             rng.uniform(-1e3, 1e3, 50)])
    tiny = np.zeros(theta2.size, dtype=bool)
    tiny[4] = True
    fast = _rectangles.directions(theta2, tiny.view(np.uint8))
    assert_same(fast, reference_rectangles.directions(theta2, tiny))
    assert fast[0] == fast[1] == math.pi / 2 and fast[4] == 0.0 and np.isnan(fast[3])


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 30), st.just(6)),
                  elements=st.floats(-1e6, 1e6)))
def test_scatter_terms_are_numpys_on_any_sums(sums):
    with np.errstate(all="ignore"):
        assert_same(_rectangles.scatter_terms(sums), reference_rectangles.scatter_terms(sums))


@pytest.mark.parametrize("seed", range(4))
def test_boundary_score_is_numpys(seed):
    rng = np.random.default_rng(seed)
    frame = add_noise(clutter_scene(seed), seed=seed)
    points, _ = organised_cloud(frame.depth, frame.intrinsics, stride=4)
    candidates = rng.random(points.shape[:2]) < 0.3
    for cells in (2, 5):
        fast = boundary.boundary_score(points, cells=cells, radius_m=0.02, min_neighbors=5,
                                       candidates=candidates)
        assert_same(fast, reference_boundary.boundary_score(
            points, cells=cells, radius_m=0.02, min_neighbors=5, candidates=candidates))
        assert (fast > 0.35).any() and (fast == 0).any()
    # The kernel scores runs of points along rows: runs with gaps wider than it bridges,
    # whole rows, points out of order and twice over.
    for share in (0.02, 1.0):
        chosen = rng.random(points.shape[:2]) < share
        assert_same(boundary.boundary_score(points, cells=3, radius_m=0.02, min_neighbors=5,
                                            candidates=chosen),
                    reference_boundary.boundary_score(points, cells=3, radius_m=0.02,
                                                      min_neighbors=5, candidates=chosen))
    rows, cols = np.nonzero(candidates)
    order = np.concatenate([rng.permutation(rows.size), [0, 0]])
    options = dict(cells=3, pad=3, radius_m=0.02, min_neighbors=5)
    assert_same(boundary._scores(boundary._planes(points, 3), rows[order], cols[order],
                                 **options),
                reference_boundary.scores(reference_boundary.planes(points, 3), rows[order],
                                          cols[order], **options))
    points[candidates] = np.nan  # missing points sit far away in the planes
    for pad in (0, 3):
        fast, width = boundary._planes(points, pad)
        slow, slow_width = reference_boundary.planes(points, pad)
        assert width == slow_width == points.shape[1] + 2 * pad
        assert_same(tuple(fast), tuple(slow))


@pytest.mark.parametrize("seed", range(3))
def test_discontinuities_are_numpys(seed):
    frame = add_noise(clutter_scene(seed), seed=seed)
    points, _ = organised_cloud(frame.depth, frame.intrinsics, stride=2)
    rng = np.random.default_rng(seed)
    points[rng.random(points.shape[:2]) < 0.02] = np.nan  # dropouts
    points[:2, :2, 2] = (-np.inf, np.inf)  # infinite: no depth
    for cells in (1, 4):
        fast = boundary.discontinuities(points, cells=cells, radius_m=0.02)
        assert_same(fast, reference_boundary.discontinuities(points, cells=cells,
                                                             radius_m=0.02))
        assert fast.any() and not fast.all()
    # Ranges of none, exactly the step (not over it) and over it, in float32.
    step = np.float32(0.005)
    high = np.array([[0.5, 0.505, 0.5, 0.5]], dtype=np.float32)
    low = np.array([[0.5, 0.505 - step, 0.494, 0.5]], dtype=np.float32)
    valid = np.array([[True, True, True, False]])
    missing = np.array([[0, 0, 0, 1]], dtype=np.uint8)
    fast = _boundary.stepped(valid.view(np.uint8), high, low, missing, step)
    assert_same(fast, reference_boundary.stepped(valid, high, low, missing, step))
    assert fast.tolist() == [[False, high[0, 1] - low[0, 1] > step, True, False]]


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float32, st.tuples(st.integers(1, 20), st.integers(1, 20)),
                  elements=st.floats(-10, 10, width=32)),
       st.integers(0, 2**32 - 1))
def test_prefilter_levels_are_numpys_on_any_depth(sums, seed):
    weight = np.random.default_rng(seed).integers(0, 10, sums.shape).astype(np.float32)
    assert_same(_boundary.levels(sums, weight), reference_boundary.levels(sums, weight))


def test_candidates_grouped_by_window_size_are_numpys():
    rng = np.random.default_rng(3)
    cells = rng.integers(0, 6, (30, 40))
    candidates = (rng.random(cells.shape) < 0.4) & (cells > 0)
    candidates[cells == 4] = False  # a size that occurs, but not among the candidates
    fast = boundary._size_groups(cells, candidates)
    slow = reference_boundary.size_groups(cells, candidates)
    assert [size for size, _, _ in fast] == [size for size, _, _ in slow] == [1, 2, 3, 5]
    for (_, rows, cols), (_, slow_rows, slow_cols) in zip(fast, slow, strict=True):
        assert_same((rows, cols), (slow_rows, slow_cols))
    assert boundary._size_groups(cells, np.zeros(cells.shape, dtype=bool)) == []


@pytest.mark.parametrize("seed", range(3))
def test_boundary_windows_and_judged_points_are_numpys(seed):
    rng = np.random.default_rng(seed)
    z = rng.uniform(0.2, 3.0, (40, 50))
    z[rng.random(z.shape) < 0.1] = np.nan
    z[0, :2] = 0.019, 0.02  # nearer than the radius: a quarter of the depth, the least
    x = (np.arange(50)[None] - 25.0) * z / 500
    y = (np.arange(40)[:, None] - 20.0) * z / 500
    points = np.stack([x, y, z], axis=-1)
    pixels = 2 * np.stack(np.broadcast_arrays(np.arange(50)[None], np.arange(40)[:, None]),
                          axis=-1)
    options = dict(radius_m=0.02, focal_px=525.0)
    cells = boundary.window_cells(points, stride=2, **options)
    assert_same(cells, reference_boundary.window_cells(points, stride=2, **options))
    assert (cells == 0).any() and (cells > 1).any()
    inside = boundary.judged(points, pixels, image_shape=(80, 100), **options)
    assert_same(inside, reference_boundary.judged(points, pixels, image_shape=(80, 100),
                                                  **options))
    assert inside.any() and not inside.all()


def view_heights(rng, shape=(90, 110)):
    """Random heights (float32) with blocks and unknown cells, and shadow flags."""
    top = np.zeros(shape, dtype=np.float32)
    for _ in range(12):
        y, x = rng.integers(0, shape[0]), rng.integers(0, shape[1])
        top[y:y + rng.integers(3, 30), x:x + rng.integers(3, 30)] = rng.uniform(0.005, 0.1)
    top += rng.normal(0, 0.001, shape).astype(np.float32)
    top[rng.random(shape) < 0.05] = np.nan
    return top, rng.random(shape) < 0.2


def centred_anywhere(rng, n, shape):
    """Centres over and beyond the image, any angle."""
    return (np.stack([rng.uniform(-10, shape[1] + 10, n), rng.uniform(-10, shape[0] + 10, n)],
                     axis=1), rng.uniform(-np.pi, np.pi, n))


def judgement_case(rng, dtype, shape=(90, 110)):
    """Blocks of heights on a floor 0.7 m away, missing depth, the mask, its zone and
    rectangles centred on it and anywhere (beyond the image too), at any angle."""
    top, _ = view_heights(rng, shape)
    depth = np.where(np.isfinite(top), 0.7 - top, 0.0).astype(dtype)
    mask = np.nan_to_num(top) > 0.004
    zone = selection.object_zone(mask, margin_px=int(rng.integers(0, 4)))
    n = 60
    centres, angles = centred_anywhere(rng, n, shape)
    centres[:n // 2] = np.argwhere(mask)[rng.integers(0, mask.sum(), n // 2)][:, ::-1]
    return (centres, angles, rng.uniform(10, 80, n), rng.uniform(4, 25, n)), mask, zone, depth


def with_references(monkeypatch, module, references, function, *args, **kwargs):
    """``function(*args, **kwargs)`` with ``module``'s kernels (its ``_*`` extension), and
    with their NumPy ``references`` in their place."""
    name = "_" + references.__name__.rsplit(".", 1)[-1]
    fast = function(*args, **kwargs)
    with monkeypatch.context() as patch:
        patch.setattr(module, name, references)
        slow = function(*args, **kwargs)
    return fast, slow


def judged_both(monkeypatch, rectangles, mask, zone, depth, params):
    """:func:`~skelgrasp.steps.selection.judge_rectangles` with its kernels and with their
    references."""
    return with_references(monkeypatch, selection, reference_selection,
                           selection.judge_rectangles, *rectangles,
                           selection.sample_code(mask, zone, depth), depth, params=params)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_judge_rectangles_is_numpys(monkeypatch, seed, dtype):
    rng = np.random.default_rng(seed)
    rectangles, mask, zone, depth = judgement_case(rng, dtype)
    params = selection.JudgementParams.from_config(
        DetectorConfig(), depth_threshold_m=float(rng.uniform(0.0, 0.05)),
        min_finger_valid=float(rng.uniform(0, 1)), sample_step_px=float(rng.uniform(1, 3)))
    fast, slow = judged_both(monkeypatch, rectangles, mask, zone, depth, params)
    for field in dataclasses.fields(fast):
        assert_same(getattr(fast, field.name), getattr(slow, field.name))
    # Every verdict is reached somewhere among the seeds; here at least three.
    assert len(set(fast.verdict.tolist())) >= 3
    assert fast.reference_depth_m.dtype == dtype


@settings(max_examples=100, deadline=None)
@given(hnp.arrays(np.float32, st.tuples(st.integers(1, 25), st.integers(1, 25)),
                  elements=st.floats(0.0, 1.0, width=32) | st.just(np.float32(np.nan))),
       st.integers(0, 2**32 - 1), st.floats(0.0, 0.1), st.floats(0.0, 1.0))
def test_judge_rectangles_is_numpys_on_any_depth(depth, seed, th, share):
    rng = np.random.default_rng(seed)
    rows, cols = depth.shape
    mask = rng.random(depth.shape) < 0.6
    zone = mask | (rng.random(depth.shape) < 0.3)
    n = 8
    rectangles = (np.stack([rng.uniform(-2, cols + 2, n), rng.uniform(-2, rows + 2, n)], 1),
                  rng.uniform(-np.pi, np.pi, n), rng.uniform(1, 20, n), rng.uniform(1, 8, n))
    params = selection.JudgementParams(depth_threshold_m=th, min_finger_valid=share,
                                       sample_step_px=float(rng.choice([1.0, 1.5, 2.0])))
    with pytest.MonkeyPatch.context() as monkeypatch:
        fast, slow = judged_both(monkeypatch, rectangles, mask, zone, depth, params)
    for field in dataclasses.fields(fast):
        assert_same(getattr(fast, field.name), getattr(slow, field.name))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_sample_code_is_numpys(dtype):
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.3, 1.2, (41, 53)).astype(dtype)
    depth[rng.random(depth.shape) < 0.1] = np.nan
    depth[0, :4] = (0.0, -0.5, np.inf, -np.inf)
    mask, zone = rng.random(depth.shape) < 0.4, rng.random(depth.shape) < 0.5
    for window in ((slice(None), slice(None)), (slice(3, 30), slice(5, 41))):
        code = selection.sample_code(mask[window], zone[window], depth[window])
        assert_same(code, reference_selection.sample_code(mask[window], zone[window],
                                                          depth[window]))
        assert set(np.unique(code)) == set(range(8))


@pytest.mark.parametrize("seed", range(6))
def test_box_max_is_numpys(monkeypatch, seed):
    rng = np.random.default_rng(seed)
    top, hidden = view_heights(rng)
    top[rng.integers(0, 90, 2), rng.integers(0, 110, 2)] = np.inf  # an obstacle, counted
    centres, angles = centred_anywhere(rng, 40, top.shape)
    lo = rng.uniform(-20, 10, 40)
    for heights in (top, top.astype(np.float64)):
        for along, mirrored in (((lo, lo + rng.uniform(0, 30, 40)), True), ((-7.5, 12.0), False)):
            for masked in (hidden, None):
                assert_same(*with_references(
                    monkeypatch, clearance, reference_clearance, clearance.box_max, heights,
                    centres, angles, along_px=along, across_px=float(rng.uniform(0, 6)),
                    step_px=float(rng.uniform(0.7, 3)), mirrored=mirrored, hidden=masked))
    assert_same(clearance.box_max(top, centres[:0], angles[:0], along_px=(0, 1), across_px=1,
                                  step_px=1), np.zeros(0))


def fit_params(step_px):
    """The fit's settings of these cases, ``step_px`` apart."""
    return fingers.FitParams(preshape_clearance_m=0.01, finger_clearance_m=0.005,
                             mask_margin_m=0.003, depth_threshold_m=0.03, grip_depth_m=0.02,
                             min_grip_depth_m=0.01, friction_coefficient=0.5,
                             contact_rise_m=0.01, min_object_height_m=0.006,
                             sample_step_px=step_px)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dtypes", [(np.float32, np.float32), (np.float64, np.float32),
                                    (np.float32, np.float64), (np.float64, np.float64)])
def test_fit_fingers_is_numpys(monkeypatch, seed, dtypes):
    # Heights and tops in either precision; objects wider than the stroke, tops below the
    # least grip, palms over tall neighbours and free, no candidate at all.
    rng = np.random.default_rng(seed)
    top, hidden = view_heights(rng)
    top = top.astype(dtypes[0])
    n = 60
    centres, angles = centred_anywhere(rng, n, top.shape)
    part = -rng.uniform(1, 40, n), rng.uniform(1, 40, n)
    tops = rng.uniform(-0.005, 0.12, n).astype(dtypes[1])
    footing = Footing(heights_m=top, shadowed=hidden)
    for tall in (0.5, 0.0):
        footing.heights_m[5, 5] = tall  # a tall neighbour, or none: the palm free
        fit = with_references(monkeypatch, fingers, reference_fingers, fingers.fit_fingers,
                              footing, centres, angles, part, tops,
                              px_per_m=float(rng.uniform(300, 900)), gripper=GripperSpec(),
                              params=fit_params(float(rng.uniform(1, 3))))
        assert_same(*(dataclasses.astuple(f) for f in fit))
        assert len(set(fit[0].verdict.tolist())) >= 3
    empty = with_references(monkeypatch, fingers, reference_fingers, fingers.fit_fingers,
                            footing, centres[:0], angles[:0], (part[0][:0], part[1][:0]),
                            tops[:0], px_per_m=500.0, gripper=GripperSpec(),
                            params=fit_params(2.0))
    assert_same(*(dataclasses.astuple(f) for f in empty))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_palm_free_is_numpys(monkeypatch, dtype):
    rng = np.random.default_rng(6)
    top = rng.uniform(0.0, 0.1, (40, 50)).astype(dtype)
    top[rng.random(top.shape) < 0.1] = np.nan
    top[30, 40] = dtype(0.3)
    centres = rng.uniform(0, 20, (9, 2))
    centres[3] = np.nan
    for shift, reach, below in ((0.0, 5.0, 0.2), (0.0, 30.0, 0.2), (0.0, 5.0, 0.05),
                                (-70.0, 5.0, 0.0), (-30.0, 5.0, 0.0), (100.0, 5.0, 0.0),
                                (0.0, 5.0, 0.3),
                                (0.0, 30.0, float(dtype(0.3)) + 1e-9)):
        fast, slow = with_references(monkeypatch, fingers, reference_fingers,
                                     fingers._palm_free, top, centres + shift, reach, below)
        assert fast == slow
    assert with_references(monkeypatch, fingers, reference_fingers, fingers._palm_free, top,
                           np.full((2, 2), np.nan), 5.0, 0.0) == (True, True)
    assert not fingers._palm_free(top, centres, 30.0, 0.3)  # the cell at 0.3 is near


@pytest.mark.parametrize("tips_dtype", [np.float32, np.float64])
def test_jaws_on_object_is_numpys(monkeypatch, tips_dtype):
    rng = np.random.default_rng(5)
    k, n = 7, 12
    fit = fingers.FingerFit(
        verdict=rng.integers(0, 9, k), centre_px=rng.uniform(-3, 23, (k, 2)),
        opening_m=rng.random(k), object_width_m=rng.random(k),
        tips_m=rng.random(k).astype(tips_dtype), depth_share=rng.random(k),
        contact_angle_rad=rng.random(k))
    spread = jaws._scatter(fit, np.sort(rng.choice(n, k, replace=False)), n)
    assert spread.tips_m.dtype == tips_dtype and np.isnan(spread.opening_m).sum() == n - k
    mask = rng.random((20, 20)) < 0.5
    centres = spread.centre_px.copy()
    centres[0] = (19.5, 3.0)  # rounds to 20: off the image
    centres[1] = (-0.5, 0.4)  # rounds to 0 (half to even): on the image
    verdict = rng.integers(0, 9, n)
    fast, slow = with_references(monkeypatch, jaws, reference_jaws, jaws._jaws_on_object,
                                 verdict, centres, mask)
    assert_same(fast, slow)
    assert (fast != verdict).any() and (fast == verdict).any()


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dtypes", [(np.float32, np.float64), (np.float32, np.float32),
                                    (np.float64, np.float64), (np.float64, np.float32)])
def test_contact_angles_are_numpys(monkeypatch, seed, dtypes):
    # Heights and the fingertips' levels in either precision; candidates not fitted,
    # lines beside the axis or none, shadows.
    rng = np.random.default_rng(seed)
    top, hidden = view_heights(rng)
    n = 50
    centres, angles = centred_anywhere(rng, n, top.shape)
    half = rng.uniform(2, 40, n)
    half[::7] = np.nan  # candidates not fitted
    tips = rng.uniform(0.0, 0.08, n).astype(dtypes[1])
    rise = rng.uniform(-0.005, 0.02, n).astype(dtypes[1])
    footing = Footing(heights_m=top.astype(dtypes[0]), shadowed=hidden)
    for across in (0.0, float(rng.uniform(1, 5))):
        fast, slow = with_references(monkeypatch, contacts, reference_contacts,
                                     contacts._contact_angles, footing, centres,
                                     (np.cos(angles), np.sin(angles)), half, (tips, rise),
                                     px_per_m=600.0, unseen_rad=0.3, across_px=across)
        assert_same(fast, slow)


def test_crossings_interpolate_as_numpy():
    # A profile reaching its level at its first sample, between samples, from an unknown
    # one, never; read from either end.
    heights = np.array([[0.0, 0.01, 0.03, -np.inf, 0.05, 0.05, np.nan, 0.0]], np.float32)
    lines = np.array([[3.5], [0.0], [1.0], [0.0], [3.5]])
    t = np.linspace(-1.0, 1.0, 8)
    for level in (0.0, 0.02, 0.04, 0.06):
        levels = np.full((2, 2), level, np.float32)
        args = (heights, np.zeros(heights.shape, np.uint8), lines, t, np.zeros(1), levels)
        assert_same(_contacts.crossings(*args), reference_contacts.crossings(*args))
def test_part_areas_are_numpys():
    rng = np.random.default_rng(0)
    labels = rng.integers(0, 7, (40, 50)).astype(np.int32)
    for count in (7, 9):
        assert_same(part_areas(labels, count), reference_masks.part_areas(labels, count))
    assert_same(part_areas(labels[::2, 1::3], 7),  # a view, not contiguous
                reference_masks.part_areas(labels[::2, 1::3], 7))
    assert_same(part_areas(labels, 3), reference_masks.part_areas(labels, 3))  # larger labels
    empty = np.zeros((0, 4), dtype=np.int32)
    assert_same(part_areas(empty, 1), reference_masks.part_areas(empty, 1))


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.int32, hnp.array_shapes(min_dims=2, max_dims=2, min_side=0, max_side=30),
                  elements=st.integers(0, 9)),
       st.integers(0, 12))
def test_part_areas_are_numpys_on_any_labels(labels, count):
    assert_same(part_areas(labels, count), reference_masks.part_areas(labels, count))


@settings(max_examples=100, deadline=None)
@given(hnp.arrays(np.int32, hnp.array_shapes(min_dims=2, max_dims=2, min_side=0, max_side=30),
                  elements=st.integers(0, 9)),
       hnp.arrays(np.int64, 10, elements=st.integers(-2**31, 2**31 - 1)))
def test_relabelled_is_numpys_lookup(labels, table):
    expected = table.astype(np.int32)[labels]
    assert_same(relabelled(labels, table), expected)
    assert_same(relabelled(labels[::2, ::-1], table), expected[::2, ::-1])  # not contiguous


def test_part_summary_is_numpys():
    rng = np.random.default_rng(1)
    labels = rng.integers(0, 6, (40, 50)).astype(np.int32)
    covered, objects = rng.random((40, 50)) < 0.3, rng.random((40, 50)) < 0.8
    heights = rng.uniform(0.0, 0.2, (60, 70)).astype(np.float32)[5:45, 10:60]  # a view
    objects[labels == 5] = False  # a part with no object cell: its top stays -inf
    fast = part_summary(labels, 7, covered, objects, heights)
    assert_same(fast, reference_masks.part_summary(labels, 7, covered, objects, heights))
    assert fast[2][5] == fast[2][6] == -np.inf and np.isfinite(fast[2][:5]).all()
    assert fast[0].sum() == labels.size and fast[1].sum() == covered.sum()


def test_part_extents_are_numpys():
    rng = np.random.default_rng(2)
    labels = np.zeros((40, 50), dtype=np.int32)
    for label in range(1, 7):  # scattered boxes, overlapping, the later on top
        r, c = rng.integers(0, 35), rng.integers(0, 45)
        labels[r:r + rng.integers(1, 6), c:c + rng.integers(1, 6)] = label
    labels[39, 49] = 7  # one cell in the last row and column
    wanted = np.array([False, True, True, False, True, True, True, True, False])
    fast = part_extents(labels, 9, wanted)  # label 8 has no cell
    assert_same(fast, reference_masks.part_extents(labels, 9, wanted))
    assert fast[0][7] == fast[1][7] == 1 and fast[0][3] == fast[0][8] == fast[0][0] == 0
    assert (fast[0][[1, 2, 4, 5, 6]] > 0).all()


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_region_holes_scan_for_deep_pixels_as_numpy(dtype):
    rng = np.random.default_rng(7)
    depth = rng.uniform(0.70, 0.74, (40, 50)).astype(dtype)
    depth[rng.random(depth.shape) < 0.05] = np.nan
    mask = np.zeros(depth.shape, dtype=bool)
    mask[5:35, 5:45] = True
    floor = 0.75
    for deep_value in (None, floor, np.inf, 0.8):  # none, at the floor, infinite, deeper
        z = depth.copy()
        if deep_value is not None:
            z[15:20, 15:25] = deep_value
        bound = z.dtype.type(floor)
        assert (_region.any_deep(mask.view(np.uint8), z, bound)
                == reference_region.any_deep(mask, z, bound) == (deep_value == 0.8))
        assert region.holes(mask, z, floor_m=floor).any() == (deep_value == 0.8)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([np.float32, np.float64]).flatmap(
    lambda dtype: hnp.arrays(dtype, hnp.array_shapes(min_dims=2, max_dims=2, max_side=20))),
       st.integers(0, 2**32 - 1), st.floats(-1, 2))
def test_region_deep_and_near_pixels_are_numpys_on_any_depth(depth, seed, bound):
    inside = np.random.default_rng(seed).random(depth.shape) < 0.7
    bound = depth.dtype.type(bound)
    assert (_region.any_deep(inside.view(np.uint8), depth, bound)
            == reference_region.any_deep(inside, depth, bound))
    assert_same(_region.near_surface(depth, bound), reference_region.near_surface(depth, bound))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_region_near_surface_is_numpys(dtype):
    rng = np.random.default_rng(8)
    depth = rng.choice(np.array([0.0, 0.1, 0.1 + 1e-9, 0.7, np.nan, -1.0], dtype=dtype),
                       (30, 40))
    bound = depth.dtype.type(0.1)  # 0.1 as the depth's precision rounds it
    fast = _region.near_surface(depth, bound)
    assert_same(fast, reference_region.near_surface(depth, bound))
    assert fast[1].any() and not fast[1][depth == dtype(0.7)].any()
    assert not fast[0][~(depth > 0)].any()


def test_region_surface_is_numpys():
    # Depths half a step apart: many differences fall exactly on the step.
    rng = np.random.default_rng(2)
    z = (1.0 + rng.integers(0, 3, (40, 50)) * 0.375).astype(np.float32)
    z[rng.random(z.shape) < 0.1] = 0  # no depth
    near = rng.random(z.shape) < 0.9
    for step in (0.75, 1.0, 6.0):
        fast = _region.surface(z, near.view(np.uint8), np.float32(step))
        assert_same(fast, reference_region.surface(z, near, np.float32(step)))
        assert fast.any() and not fast.all()
    for rows, cols in ((1, 9), (9, 1), (1, 1), (0, 3)):  # the shifted rows' ends
        # (The kernel takes contiguous rows.)
        part, flags = (np.ascontiguousarray(a[:rows, :cols]) for a in (z, near))
        assert_same(_region.surface(part, flags.view(np.uint8), np.float32(0.75)),
                    reference_region.surface(part, flags, np.float32(0.75)))


def test_support_hypotheses_are_numpys():
    rng = np.random.default_rng(2)
    sample = rng.standard_normal((400, 3)) * 0.5 + (0.0, 0.0, 1.0)
    sample[:100] = sample[0]  # repeated points: degenerate triples, NaN normals
    triples = support._triples(len(sample), 200)
    with np.errstate(all="ignore"):
        fast = _support.hypotheses(sample, triples)
        assert_same(fast, reference_support.hypotheses(sample, triples))
        assert_same(_support.hypotheses(sample[::2], triples // 2),  # a view
                    reference_support.hypotheses(sample[::2], triples // 2))
    assert not fast[2].all() and fast[2].any() and (fast[1][fast[2]] >= 0).all()


def test_support_counts_are_numpys():
    rng = np.random.default_rng(1)
    points = rng.standard_normal((500, 3)).astype(np.float32)
    points[:300, 2] = 0.8 + rng.normal(0, 0.003, 300)  # a plane, most of them
    normals = rng.standard_normal((25, 3)).astype(np.float32)
    offsets = rng.standard_normal(25).astype(np.float32)
    normals[0], offsets[0] = (0, 0, 1), -0.8
    planes = np.ascontiguousarray(points.T)
    behind = np.float32(0.35)
    fast = _support.counts(planes, normals, offsets, np.float32(0.005), behind)
    assert_same(fast, reference_support.counts(planes, normals, offsets, np.float32(0.005),
                                               behind))
    assert fast[0][0] >= 250 and fast[0].min() < 250 and fast[1].max() > 0
    # Points exactly at the tolerance count, in both; a point behind the band counts
    # against the plane down to behind_m beyond it, and not at all deeper.
    at = np.array([[0.0], [0.0], [0.805]], dtype=np.float32)
    edge = np.float32(abs(np.float32(0.805) - np.float32(0.8)))
    deep = np.array([[0.0, 0.0], [0.0, 0.0], [0.6, 0.2]], dtype=np.float32)  # 0.2, 0.6 behind
    for count in (_support.counts, reference_support.counts):
        assert count(at, normals[:1], offsets[:1], edge, behind)[0][0] == 1
        assert count(at, normals[:1], offsets[:1], np.nextafter(edge, np.float32(0)),
                     behind)[0][0] == 0
        assert [c[0] for c in count(deep, normals[:1], offsets[:1], edge, behind)] == [0, 1]
    empty = np.zeros((3, 0), dtype=np.float32)
    assert_same(_support.counts(empty, normals, offsets, edge, behind),
                reference_support.counts(empty, normals, offsets, edge, behind))


def test_support_refinement_is_numpys():
    rng = np.random.default_rng(3)
    points = rng.standard_normal((3000, 3)) * 0.3 + (0.0, 0.0, 1.0)
    points[:2000, 2] = 0.8 + 0.1 * points[:2000, 0] + rng.normal(0, 0.002, 2000)  # a plane
    products = points @ np.array([-0.1, 0.0, 1.0]) / np.hypot(0.1, 1.0)
    near = _support.within(points[::3], products[::3].copy(), -0.79, 0.004)
    assert_same(near, reference_support.within(points[::3], products[::3], -0.79, 0.004))
    assert 0 < len(near) < 1000
    assert len(_support.within(points, products, 5.0, 0.004)) == 0  # none near
    assert_same(_support.centred(near, near.mean(axis=0)),
                reference_support.centred(near, near.mean(axis=0)))
    plane, inliers = support.fit_support(points, tolerance_m=0.005, iterations=200,
                                         behind_m=0.35)
    assert abs(plane.normal[2]) > 0.99 and 1900 < inliers.sum() < 2100


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_view_samples_of_the_depth_are_numpys(dtype):
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.3, 2.0, (47, 61)).astype(dtype)
    depth[rng.random(depth.shape) < 0.1] = 0.0
    depth[rng.random(depth.shape) < 0.1] = np.nan
    depth[0, :3] = (np.inf, -1.0, 1e-50)  # 1e-50 is 0 in float32: missing
    for stride in (1, 2, 3):
        assert_same(sampling.samples(depth, stride), reference_sampling.samples(depth, stride))
    assert_same(sampling.samples(depth[:0], 2), reference_sampling.samples(depth[:0], 2))


def test_view_camera_points_are_numpys():
    rng = np.random.default_rng(4)
    z = rng.uniform(0.5, 1.5, (30, 40)).astype(np.float32)
    ok = rng.random(z.shape) > 0.2
    z[~ok] = np.nan
    rays = (rng.uniform(-0.6, 0.6, 40).astype(np.float32),
            rng.uniform(-0.5, 0.5, 30).astype(np.float32))
    fast = sampling.camera_points(z[::2, ::3], ok[::2, ::3], rays[0][::3], rays[1][::2])
    assert_same(fast, reference_sampling.camera_points(z[::2, ::3], ok[::2, ::3],
                                                       rays[0][::3], rays[1][::2]))
    assert fast.shape == (int(ok[::2, ::3].sum()), 3) and np.isfinite(fast).all()


def test_view_support_coordinates_are_numpys():
    rng = np.random.default_rng(0)
    z = rng.uniform(0.5, 1.5, (60, 80)).astype(np.float32)
    z[rng.random(z.shape) < 0.1] = np.nan
    rays = (rng.uniform(-0.6, 0.6, 80).astype(np.float32),
            rng.uniform(-0.5, 0.5, 60).astype(np.float32))
    rotation = np.linalg.qr(rng.standard_normal((3, 3)))[0].astype(np.float32)
    shift = rng.standard_normal(3).astype(np.float32)
    assert_same(sampling.support_coordinates(z, *rays, rotation, shift),
                reference_sampling.support_coordinates(z, *rays, rotation, shift))


@pytest.mark.parametrize("seed", range(4))
def test_sparse_spacing_is_numpys_percentile(seed):
    rng = np.random.default_rng(seed)
    z = rng.uniform(0.3, 2.5, (48, 64)).astype(np.float32)
    rays = (rng.uniform(-0.6, 0.6, 64).astype(np.float32),
            rng.uniform(-0.5, 0.5, 48).astype(np.float32))
    normal = np.linalg.qr(rng.standard_normal((3, 3)))[0].astype(np.float32)[:, 2]
    grazing = np.array([0.0, 0.999, 0.04], dtype=np.float32)  # steps bounded at 3 degrees
    options = (np.float32(3), np.float32(525.0))
    for count in (1, 2, 3, 11, 1000):  # the percentile on a sample, between two, above all
        flags = np.zeros(z.shape, bool)
        flags.ravel()[rng.choice(z.size, count, replace=False)] = True
        for n in (normal, grazing):
            fast = _sampling.sparse_spacing(z, *rays, flags.view(np.uint8), n, *options,
                                            np.true_divide(sampling.SPARSE_PERCENTILE, 100))
            slow = reference_sampling.sparse_spacing(z, *rays, flags, n, *options,
                                                     sampling.SPARSE_PERCENTILE)
            assert fast == slow
    z[5, 5] = np.nan  # a step of NaN: NaN, as NumPy's
    flags[5, 5] = True
    assert math.isnan(_sampling.sparse_spacing(z, *rays, flags.view(np.uint8), normal,
                                               *options, 0.9))


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float32, st.integers(1, 300), elements=st.floats(0.125, 4, width=32)),
       st.integers(0, 100))
def test_sparse_spacing_percentile_is_numpys_on_any_steps(steps, percentile):
    # One row of samples on the optical axis, facing the camera: the steps are z.
    ones = np.ones(len(steps), dtype=np.float32)
    args = (steps[None], ones * 0, np.zeros(1, np.float32), ones[None].astype(np.uint8),
            np.array([0, 0, 1], np.float32), np.float32(1), np.float32(1))
    assert (_sampling.sparse_spacing(*args, np.true_divide(percentile, 100))
            == reference_sampling.sparse_spacing(*args[:3], args[3].view(bool), *args[4:],
                                                 percentile))


def raised_cases(above):
    """The opening of the raised samples ``above`` and its rim."""
    opened = cv2.morphologyEx(above.view(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    return opened, cv2.dilate(opened, np.ones((5, 5), np.uint8)).view(bool)


@pytest.mark.parametrize("seed", range(3))
def test_view_raised_samples_are_opencvs_labelling(seed):
    rng = np.random.default_rng(seed)
    # Raised samples, the opening's and its rim, and specks beyond it: alone, in pairs, in
    # threes and more, at the grid's edges too.
    for share in (0.0, 0.02, 0.1, 0.3):
        above = rng.random((50, 60)) < share
        above[0, :3] = above[-1, -2:] = above[:2, -1] = True
        opened, rim = raised_cases(above)
        for least in (1, 3, 4):
            fast = _support_frame.raised(above.view(np.uint8), rim.view(np.uint8), opened,
                                         least)
            assert_same(fast, reference_support_frame.raised(above, rim, opened, least))
            if least == 1:  # every speck beyond the rim is a piece of one at least
                assert_same(fast, opened.view(bool) | (above & ~rim))


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.bool_, hnp.array_shapes(min_dims=2, max_dims=2, max_side=30)),
       st.integers(1, 6))
def test_view_raised_samples_are_opencvs_labelling_on_any_mask(above, least):
    opened, rim = raised_cases(above)
    assert_same(_support_frame.raised(above.view(np.uint8), rim.view(np.uint8), opened, least),
                reference_support_frame.raised(above, rim, opened, least))


def test_view_depth_jumps_are_numpys():
    rng = np.random.default_rng(0)
    z = rng.uniform(0.5, 1.5, (60, 80)).astype(np.float32)
    z[rng.random(z.shape) < 0.1] = np.nan
    z[20:30, 30:50] *= np.float32(0.9)  # depth steps
    share = np.float32(intruders.DEPTH_JUMP)
    fast = _intruders.jumps(z, share)
    assert_same(fast, reference_intruders.jumps(z, share))
    assert fast.any() and not fast.all()
    for rows, cols in ((1, 7), (7, 1), (2, 2), (1, 1), (0, 4)):  # the shifted rows' ends
        part = np.ascontiguousarray(z[20:20 + rows, 29:29 + cols])
        assert_same(_intruders.jumps(part, np.float32(0.05)),
                    reference_intruders.jumps(part, np.float32(0.05)))


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float32, hnp.array_shapes(min_dims=2, max_dims=2, max_side=20)),
       st.floats(0, 1, width=32))
def test_view_depth_jumps_are_numpys_on_any_depth(z, share):
    with np.errstate(all="ignore"):
        assert_same(_intruders.jumps(z, np.float32(share)),
                    reference_intruders.jumps(z, np.float32(share)))


@pytest.mark.parametrize("density", [0.2, 0.45, 0.7])
def test_view_parts_touching_are_opencvs_labelling(density):
    # Parts that touch only diagonally, seeds on the background, none at all.
    rng = np.random.default_rng(6)
    mask = rng.random((60, 80)) < density
    seeds = np.zeros_like(mask)
    seeds[0], seeds[:, -1] = True, True  # the view's edge
    seeds[rng.random(mask.shape) < 0.002] = True
    fast = _intruders.parts_touching(mask.view(np.uint8), seeds.view(np.uint8))
    assert_same(fast, reference_intruders.parts_touching(mask, seeds))
    assert fast.any() and not (fast & ~mask).any()
    assert fast[mask].all() == (density > 0.6)  # beyond percolation: one part
    assert not _intruders.parts_touching(mask.view(np.uint8),
                                         np.zeros_like(mask).view(np.uint8)).any()


def test_view_parts_touching_flood_runs_round_every_shape():
    # The flood fills runs: combs, spirals and U-turns make runs that meet again above and
    # below, and random masks of any density with seeds anywhere.
    rng = np.random.default_rng(9)
    comb = np.zeros((30, 40), dtype=bool)
    comb[0] = True
    comb[:, ::3] = True  # teeth joined only along the top row
    comb[-1, 1:] = True  # and a bar along the bottom that meets every tooth
    spiral = np.zeros((31, 31), dtype=bool)
    for k in range(0, 15, 2):  # nested square rings, each broken at a corner
        spiral[k, k:31 - k] = spiral[30 - k, k:31 - k] = True
        spiral[k:31 - k, k] = spiral[k:31 - k, 30 - k] = True
        spiral[k + 1, k] = False
    cases = [(comb, np.eye(30, 40, dtype=bool)), (spiral, np.eye(31, dtype=bool))]
    for _ in range(300):
        shape = tuple(int(v) for v in rng.integers(1, 40, 2))
        cases.append((rng.random(shape) < rng.uniform(0.2, 0.9),
                      rng.random(shape) < rng.uniform(0.0, 0.1)))
    for mask, seeds in cases:
        assert_same(_intruders.parts_touching(mask.view(np.uint8), seeds.view(np.uint8)),
                    reference_intruders.parts_touching(mask, seeds))


@pytest.mark.parametrize("block", [1, 2, 3])
def test_view_layers_are_numpys(block):
    rng = np.random.default_rng(block)
    heights = rng.uniform(-0.01, 0.2, (17, 23)).astype(np.float32)
    heights[rng.random(heights.shape) < 0.2] = render.UNSEEN_M  # unseen render cells
    heights[0, :4] = np.float32(0.05)  # exactly at the height asked about
    flags = rng.random(heights.shape) < 0.3, rng.random(heights.shape) < 0.3
    fast = render.layers(heights, *flags, block, np.float32(0.05))
    assert_same(fast, reference_render.layers(heights, *flags, block, np.float32(0.05)))
    assert fast[2].any() and not fast[2].all()


@pytest.mark.parametrize("block", [1, 2, 3, 4])
def test_view_repeat_is_numpys(block):
    rng = np.random.default_rng(block)
    mask = rng.random((19, 27)) < 0.4  # odd sides: the pairs' writes end mid-row
    assert_same(render.repeat(mask, block), reference_render.repeat(mask, block))
    assert_same(render.repeat(mask[:, :0], block), reference_render.repeat(mask[:, :0], block))
    heights = rng.uniform(0, 1, (19, 27)).astype(np.float32)  # OpenCV's resize
    assert_same(render.repeat(heights, block), reference_render.repeat(heights, block))


def render_case(rng, shape=(40, 50)):
    """Samples over the view (a focal length of 100 cells, 100 m up) and beyond it, some
    without depth, objects and blockers among them, and some on whole metres, which the
    projection puts on cells' halves (ties, rounded half to even)."""
    lx = rng.uniform(-35, 40, shape).astype(np.float32)
    ly = rng.uniform(-30, 30, shape).astype(np.float32)
    h = rng.uniform(-0.01, 0.2, shape).astype(np.float32)
    ties = rng.random(shape) < 0.2
    lx[ties] = rng.integers(-30, 30, ties.sum())
    ly[ties] = rng.integers(-20, 20, ties.sum())
    h[ties] = 0
    ok = rng.random(shape) < 0.9
    h[~ok] = np.nan
    on_object = rng.random(shape) < 0.4
    blocking = ~on_object & (rng.random(shape) < 0.3)
    return (lx, ly, h), (ok, on_object, blocking, rng.random(shape) < 0.7)


@pytest.mark.parametrize("block", [1, 2, 3])
def test_view_render_is_numpys(block):
    rng = np.random.default_rng(block)
    points, flags = render_case(rng)
    for cx, cy in ((30.5, 20.5), (30.0, 21.5)):
        grid = render.RenderGrid(np.float64(cx), np.float64(cy), np.float32(100), block,
                                 48 // block, 66 // block)
        for over in (np.float32(0.0), np.float32(0.05)):
            fast = render.render(points, flags, grid, over)
            assert_same(fast, reference_render.render(points, flags, grid, over))
            assert fast[1].any() and not fast[1].all() and (fast[0] == render.UNSEEN_M).any()


@pytest.mark.parametrize("scene", ["rendered", "real", "real at 1.5"])
def test_view_shadow_tops_are_numpys(scene):
    # Samples every second pixel (a power of two: its reciprocal multiplies) and every third.
    if scene == "rendered":
        frame = add_noise(clutter_scene(1), seed=1)
        depth, camera = frame.depth, frame.intrinsics
    else:
        frame = read("arc-bin/input-0")
        depth, camera = frame.depth_m, frame.intrinsics
        if scene == "real at 1.5":
            depth = cv2.resize(depth, None, fx=1.5, fy=1.5, interpolation=cv2.INTER_NEAREST)
            camera = CameraIntrinsics(width=depth.shape[1], height=depth.shape[0],
                                      fx=camera.fx * 1.5, fy=camera.fy * 1.5,
                                      cx=camera.cx * 1.5, cy=camera.cy * 1.5)
    params = ViewParams.from_config(DetectorConfig(), margin_m=0.05, reach_m=0.05)
    sightlines = view_builder(depth, camera, params).sightlines
    rng = np.random.default_rng(0)
    rows = rng.integers(-5, sightlines.view_camera.height // sightlines.block + 5, 3000)
    cols = rng.integers(-5, sightlines.view_camera.width // sightlines.block + 5, 3000)
    top_m = rng.uniform(0, 0.3, 3000)
    top_m[:100] = 0.0  # the support's level only
    fast = sightlines.top(rows, cols, top_m)
    assert_same(fast, reference_shadows.top(sightlines, rows, cols, top_m))
    assert (fast > 0).any() and (fast == 0).any()


def fill_case(rng, shape):
    """Render cells with raised blocks, unseen cells and holes, a ring around a cavity."""
    heights = rng.uniform(-0.002, 0.002, shape).astype(np.float32)
    for _ in range(4):
        r, c = rng.integers(0, shape[0]), rng.integers(0, shape[1])
        heights[r:r + rng.integers(3, 25), c:c + rng.integers(3, 25)] = rng.uniform(0.01, 0.1)
    heights[5:15, 5:15] = np.float32(0.04)  # a ring, its inside unseen: a cavity
    unseen = rng.random(shape) < rng.uniform(0.05, 0.4)
    unseen[7:13, 7:13] = True
    unseen[16:19, 4:10] = True  # a dropout on the support, within reach
    heights[unseen] = render.UNSEEN_M
    area = np.ones(shape, bool)
    area[:, :3] = False  # beyond the support's hull: left unknown
    reach = rng.random(shape) < 0.8
    reach[16:19, 4:10] = True
    return heights, area, reach


@pytest.mark.parametrize("seed", range(6))
def test_view_fill_is_numpys(seed):
    rng = np.random.default_rng(seed)
    heights, area, reach = fill_case(rng, (int(rng.integers(20, 80)), int(rng.integers(20, 80))))

    def shadow_top(rows, cols, top):
        return np.where((rows + cols) % 3 == 0, top * 0.5 + 0.01, 0.0)

    for shadows in (None, shadow_top):
        fast = fill.fill(heights.copy(), area, shadows, object_height_m=0.005, reach=reach)
        assert not fast[3].any()
        fast = fast[:3]
        assert_same(fast, reference_fill.fill(heights.copy(), area, shadows,
                                              object_height_m=0.005, reach=reach))
        assert fast[1].any() and not fast[1].all()
    # Shadows were asked about, but the cavity is left to its rim's lowest height.
    assert fast[2].any() and not fast[2][7:13, 7:13].any() and fast[1][8:12, 8:12].all()
    # The holes' distinct parts marked in a table, and counted over the sorted pairs.
    out, seen, _, hole = _fill.gaps(heights, area.view(np.uint8), render.UNSEEN_M / 2)
    holes = cv2.connectedComponents(hole.view(np.uint8), connectivity=4)[::-1]
    parts = cv2.connectedComponents((seen & (out > 0.005)).view(np.uint8), connectivity=8)[::-1]
    for cells in (0, fill.PAIR_TABLE_CELLS):
        assert_same(_fill.holes(seen.view(np.uint8), holes, out, parts, np.float32(0.005),
                                reach.view(np.uint8), cells),
                    reference_fill.holes(seen, holes, out, parts, np.float32(0.005), reach,
                                         cells))


def test_distinct_pairs_by_table_and_by_sorting():
    # The reference's two counts, which the kernel's are checked against above.
    holes = np.array([1, 1, 1, 2, 2, 0, 3, 3])
    parts = np.array([1, 1, 2, 0, 0, 4, 4, 2])
    # Hole 1 touches parts 1 and 2, hole 2 only the background (0), hole 3 parts 2 and 4.
    for cells in (0, fill.PAIR_TABLE_CELLS):
        assert reference_fill.distinct_pairs(holes, parts, 4, 5, cells).tolist() == [1, 2, 0, 2]


def test_view_gaps_are_numpys_and_opencvs():
    rng = np.random.default_rng(0)
    heights = rng.uniform(-0.01, 0.3, (31, 37)).astype(np.float32)
    heights[rng.random(heights.shape) < 0.35] = render.UNSEEN_M  # unseen render cells
    area = rng.random(heights.shape) < 0.8
    for rows, cols in ((31, 37), (1, 9), (9, 1), (2, 2), (1, 1)):  # and the edges' rows
        fast = _fill.gaps(np.ascontiguousarray(heights[:rows, :cols]),
                          np.ascontiguousarray(area[:rows, :cols]).view(np.uint8),
                          render.UNSEEN_M / 2)
        assert_same(fast, reference_fill.gaps(heights[:rows, :cols], area[:rows, :cols]))
    assert _fill.gaps(heights, area.view(np.uint8), render.UNSEEN_M / 2)[2].any()


@pytest.mark.parametrize("seed", range(4))
def test_convex_hull_of_the_octagon_filter_is_opencvs(seed):
    rng = np.random.default_rng(seed)
    grid = (rng.integers(-20, 20, (2, 40, 50)) * 0.01).astype(np.float32)  # ties
    cloud = (rng.standard_normal((2, 60, 50)) * 0.3).astype(np.float32)
    line = np.repeat(np.linspace(0, 1, 50, dtype=np.float32)[None, None], 2, axis=0)
    for x, y in (grid, cloud, line, np.full((2, 1, 5), 0.25, dtype=np.float32)):
        for flags in (rng.random(x.shape) < 0.7, np.ones(x.shape, bool)):
            assert_same(workspace.convex_hull(x, y, flags),
                        reference_workspace.convex_hull(x, y, flags))
            assert_same(workspace.convex_hull(x[:, ::2], y[:, ::2], flags[:, ::2]),  # views
                        reference_workspace.convex_hull(x[:, ::2], y[:, ::2], flags[:, ::2]))
    flags = np.zeros(cloud[0].shape, bool)
    flags[0, :2] = True
    assert workspace.convex_hull(*cloud, flags) is None  # fewer than 3 points
    xy = np.stack([cloud[0].ravel(), cloud[1].ravel()], axis=1)
    assert _workspace.outside_octagon(xy).mean() < 0.2  # the filter filters


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float32, st.tuples(st.integers(1, 8), st.integers(1, 8), st.just(2)),
                  elements=st.integers(-4, 4).map(lambda v: v * 0.25)),
       st.integers(0, 2**32 - 1))
def test_convex_hull_of_the_octagon_filter_is_opencvs_on_any_points(xy, seed):
    # Points on a coarse grid: repeated points, collinear ones and ties of the extremes.
    flags = np.random.default_rng(seed).random(xy.shape[:2]) < 0.8
    x, y = np.ascontiguousarray(xy[..., 0]), np.ascontiguousarray(xy[..., 1])
    assert_same(workspace.convex_hull(x, y, flags), reference_workspace.convex_hull(x, y, flags))


@pytest.mark.parametrize("seed", range(4))
def test_in_hull_lookup_is_opencvs_remap(seed):
    rng = np.random.default_rng(seed)
    # Cells of a quarter from (0, 0): points on exact half cells (rounded half to even by
    # both), beyond the raster, and NaN.
    raster = (rng.random((13, 17)) < 0.5).astype(np.uint8)
    half = ((rng.integers(-4, 20, (40, 30)) + 0.5) / 4).astype(np.float32)
    x = np.where(rng.random((40, 30)) < 0.5, half, rng.uniform(-1, 5, (40, 30))).astype(
        np.float32)
    y = rng.uniform(-1, 4, (40, 30)).astype(np.float32)
    x[rng.random((40, 30)) < 0.05] = np.nan
    options = (np.float32(0.0), np.float32(0.0), np.float32(4.0))
    fast = _workspace.in_raster(raster, x, y, *options)
    assert_same(fast, reference_workspace.in_raster(raster, x, y, *options))
    assert fast.any() and not fast.all()
    hull = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 2.0], [0.5, 2.5]])
    for margin in (0.0, 0.5):
        inside = workspace.in_hull(x, y, hull, margin, 0.25)
        assert inside.any() and not inside.all()


@pytest.mark.parametrize("density", [0.0, 0.002, 0.05, 0.6])
def test_view_box_cells_are_scipys_and_opencvs(density):
    rng = np.random.default_rng(5)
    mask = cv2.dilate((rng.random((70, 90)) < density).astype(np.uint8), np.ones((3, 3)))
    count, labels = cv2.connectedComponents(mask, connectivity=8)
    stats = cv2.connectedComponentsWithStats(mask, connectivity=8)[2]
    boxes = int((stats[1:, cv2.CC_STAT_WIDTH] * stats[1:, cv2.CC_STAT_HEIGHT]).sum())
    assert _ring.box_cells(labels, count) == reference_ring.box_cells(labels, count) == boxes
    assert (boxes > 0) == (density > 0)


@pytest.mark.parametrize("seed", range(3))
def test_view_extent_is_numpys(seed):
    rng = np.random.default_rng(seed)
    lx = (rng.standard_normal((50, 60)) * 0.4).astype(np.float32)
    ly = (rng.standard_normal((50, 60)) * 0.3).astype(np.float32)
    for flags, size_m in ((rng.random(lx.shape) < 0.05, 1.2), (rng.random(lx.shape) < 0.5, 0.6)):
        # The objects' box, and the densest square where that exceeds the view's size.
        assert_same(extent.extent(lx, ly, flags, size_m, 0.12),
                    reference_extent.extent(lx, ly, flags, size_m, 0.12))
        assert (_extent.bounds(lx, ly, flags.view(np.uint8))
                == reference_extent.bounds(lx, ly, flags))
    # Samples on the grid's lines, squares often tied: the first in row order wins in both.
    grid = np.round(lx / 0.06) * np.float32(0.06), np.round(ly / 0.06) * np.float32(0.06)
    flags = rng.random(lx.shape) < 0.3
    for side in (1, 4, 15):
        least = float(grid[0][flags].min()), float(grid[1][flags].min())
        most = float(grid[0][flags].max()), float(grid[1][flags].max())
        cells = (int(np.floor((most[1] - least[1]) / 0.06)) + 1,
                 int(np.floor((most[0] - least[0]) / 0.06)) + 1)
        fast = _extent.densest(*grid, flags.view(np.uint8), *least, 0.06, cells, side)
        assert fast == reference_extent.densest(*grid, flags, *least, 0.06, cells, side)


def test_kernels_run_side_by_side_in_threads():
    # The kernels release the GIL and keep nothing between calls: threads scoring frames
    # at once get what one thread gets.
    frames = [add_noise(clutter_scene(seed), seed=seed) for seed in range(2)]
    clouds = [organised_cloud(f.depth, f.intrinsics, stride=2)[0] for f in frames]

    def score(index):
        return boundary.boundary_score(clouds[index % 2], cells=4, radius_m=0.02)

    alone = [score(i) for i in range(2)]
    with ThreadPoolExecutor(4) as pool:
        for i, result in enumerate(pool.map(score, range(16))):
            assert_same(result, alone[i % 2])

    # And the view's kernels, whole views built at once.
    params = ViewParams.from_config(DetectorConfig(), margin_m=0.05, reach_m=0.05)

    def build(index):
        frame = frames[index % 2]
        view = view_builder(frame.depth, frame.intrinsics, params).filled(True)
        return view.height_m, view.objects, view.filled, view.shadowed

    alone = [build(i) for i in range(2)]
    with ThreadPoolExecutor(4) as pool:
        for i, result in enumerate(pool.map(build, range(8))):
            assert_same(result, alone[i % 2])


@pytest.mark.parametrize("seed", range(4))
def test_surfaces_grow_back_as_numpy(seed):
    # Heights on a coarse grid tie often (the first neighbour in row order wins), unknown
    # heights never join, and steps of exactly the limit do.
    rng = np.random.default_rng(seed)
    shape = (30, 40)
    pieces = np.where(rng.random(shape) < 0.3, rng.integers(1, 5, shape), 0).astype(np.int32)
    seen_h = (rng.integers(0, 4, shape) * 0.25).astype(np.float32)
    seen_h[rng.random(shape) < 0.1] = np.inf
    inside = rng.random(shape) < 0.9
    for rounds in (0, 1, 3, 40):
        for step in (0.0, 0.25, 1.0):
            fast = _surfaces.grown_back(pieces, seen_h, inside.view(np.uint8), rounds,
                                        np.float32(step))
            assert_same(fast, reference_surfaces.grown_back(pieces, seen_h, inside, rounds,
                                                            np.float32(step)))
    grown = _surfaces.grown_back(pieces, seen_h, inside.view(np.uint8), 40, np.float32(1.0))
    assert not grown[~inside & (pieces == 0)].any()  # only the region's cells grow


def test_surfaces_grow_back_asks_again_a_cell_whose_neighbour_joined():
    # A cell beside the seed too far above it (0.9) fails in the first round and in the
    # second, beside the cell that joined in the first (0.3); it joins in the third,
    # beside the one that joined in the second (0.6), diagonally.
    pieces = np.zeros((2, 3), dtype=np.int32)
    pieces[0, 0] = 1
    seen_h = np.array([[0.0, 0.3, 0.6], [np.inf, 0.9, np.inf]], dtype=np.float32)
    inside = np.array([[1, 1, 1], [0, 1, 0]], dtype=np.uint8)
    for rounds, joined in ((1, [[1, 1, 0], [0, 0, 0]]), (2, [[1, 1, 1], [0, 0, 0]]),
                           (3, [[1, 1, 1], [0, 1, 0]])):
        fast = _surfaces.grown_back(pieces, seen_h, inside, rounds, np.float32(0.35))
        assert_same(fast, np.array(joined, dtype=np.int32))
        assert_same(fast, reference_surfaces.grown_back(pieces, seen_h, inside.view(bool),
                                                        rounds, np.float32(0.35)))


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.int32, hnp.array_shapes(min_dims=2, max_dims=2, max_side=12),
                  elements=st.integers(0, 3)),
       st.integers(0, 2**32 - 1), st.integers(0, 6), st.floats(0, 0.5, width=32))
def test_surfaces_grow_back_is_numpys_on_any_pieces(pieces, seed, rounds, step):
    rng = np.random.default_rng(seed)
    seen_h = rng.choice(np.array([0.0, 0.1, 0.2, np.inf], dtype=np.float32), pieces.shape)
    inside = rng.random(pieces.shape) < 0.8
    assert_same(_surfaces.grown_back(pieces, seen_h, inside.view(np.uint8), rounds,
                                     np.float32(step)),
                reference_surfaces.grown_back(pieces, seen_h, inside, rounds, np.float32(step)))


@pytest.mark.parametrize("half", [1, 2, 3])
def test_surfaces_folds_as_numpy(half):
    # Slopes of every size, so that cosines fall on both sides of the fold's.
    rng = np.random.default_rng(half)
    shape = (25, 35)
    gx, gy = (rng.normal(0, 1.5, shape).astype(np.float32) for _ in range(2))
    gx[rng.random(shape) < 0.3] = 0  # flat cells: normals straight up
    known, inside = (rng.random(shape) < 0.8 for _ in range(2))
    # Thresholds that are cosines of the reference's own (along the rows): a cosine off by
    # its last bit falls on the other side of one.
    normal = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    cosines = np.einsum("ijk,ijk->ij", normal[:, :-2 * half], normal[:, 2 * half:]).ravel()
    for cos_fold in (*np.float32(np.cos([0.1, 0.5, 1.2])), *rng.choice(cosines, 200)):
        fast = _surfaces.folds(gx, gy, known.view(np.uint8), inside.view(np.uint8), half,
                               cos_fold)
        assert_same(fast, reference_surfaces.folds(gx, gy, known, inside, half, cos_fold))
    assert not _surfaces.folds(np.zeros(shape, np.float32), np.zeros(shape, np.float32),
                               known.view(np.uint8), inside.view(np.uint8), 1,
                               np.float32(0.99)).any()  # a plane has no fold
    # A region narrower than the span has no cell with both neighbours: no fold, where
    # NumPy's slices would reach round the ends.
    assert not _surfaces.folds(gx, gy, known.view(np.uint8), inside.view(np.uint8), 30,
                               np.float32(1.0)).any()


@pytest.mark.parametrize("dtype", [np.int32, np.float32])
def test_part_maxima_are_scipys(dtype):
    rng = np.random.default_rng(3)
    labels = rng.integers(0, 9, (40, 50)).astype(np.int32)
    values = rng.integers(-1000, 1000, labels.shape).astype(dtype)
    assert_same(part_maxima(labels, values, 9), reference_masks.part_maxima(labels, values, 9))
    # Labels at or beyond the count are not tallied; a label with no cells is the lowest.
    lowest = np.iinfo(np.int32).min if dtype == np.int32 else -np.inf
    assert_same(part_maxima(labels, values, 12)[8:], np.full(3, lowest, dtype=dtype))
    assert_same(part_maxima(labels[::2, ::3], values[::2, ::3], 5),
                reference_masks.part_maxima(labels[::2, ::3], values[::2, ::3], 5))


@pytest.mark.parametrize("shape", [(2, 2), (2, 7), (30, 40)])
def test_walls_flat_surfaces_as_numpy(shape):
    # A grid of points on bumps and slopes of every steepness, unknown cells among them.
    rng = np.random.default_rng(shape[1])
    sy, sx = (g.astype(np.float32) * 0.004 for g in np.mgrid[:shape[0], :shape[1]])
    sh = (rng.normal(0, 0.004, shape) + 0.1 * np.sin(sx * 40)).astype(np.float32)
    sh[rng.random(shape) < 0.1] = np.nan
    seen = rng.random(shape) < 0.9
    # Thresholds that are the reference's own cosines: one off by its last bit fails.
    tr = np.stack([np.gradient(v, axis=0) for v in (sx, sy, sh)], axis=-1)
    tc = np.stack([np.gradient(v, axis=1) for v in (sx, sy, sh)], axis=-1)
    normal = np.cross(tr, tc)
    up = np.abs(normal[..., 2]) / np.linalg.norm(normal, axis=-1)
    known = up[np.isfinite(up)]
    for cos_limit in (float(np.cos(np.radians(45.0))), 0.2, 0.99,
                      *map(float, rng.choice(known, min(known.size, 100)))):
        assert_same(_walls.flat(sx, sy, sh, seen.view(np.uint8), cos_limit),
                    reference_walls.flat(sx, sy, sh, seen, cos_limit))
    level = np.zeros(shape, np.float32)
    assert _walls.flat(sx, sy, level, np.ones(shape, np.uint8), 0.99).all()  # a floor
    wall = sx * np.float32(100)  # 89.4 degrees steep
    assert not _walls.flat(sx, sy, wall, np.ones(shape, np.uint8), 0.1).any()


@pytest.mark.parametrize("n", [0, 1, 7, 2000])
def test_walls_plane_counts_are_numpys(n):
    # Planes through some of the points themselves, and tolerances that are the
    # reference's own distances: a point exactly at the tolerance counts, one bit off fails.
    rng = np.random.default_rng(n)
    points = rng.normal(0.0, 0.2, (3, n)).astype(np.float32)
    normals = rng.normal(size=(50, 3))
    normals = (normals / np.linalg.norm(normals, axis=1)[:, None]).astype(np.float32)
    offsets = rng.normal(0.0, 0.1, 50).astype(np.float32)
    distances = np.abs(normals[:, 0:1] * points[0] + normals[:, 1:2] * points[1]
                       + normals[:, 2:3] * points[2] + offsets[:, None])
    for tolerance in (np.float32(0.01), np.float32(0.0), *distances.ravel()[:5]):
        fast = _walls.plane_counts(normals, offsets, points, np.float32(tolerance))
        assert_same(fast, reference_walls.plane_counts(normals, offsets, points,
                                                       np.float32(tolerance)))
    if n:
        exact = _walls.plane_counts(normals[:1], offsets[:1], points, distances[0].max())
        assert exact[0] == n


@pytest.mark.parametrize("shape", [(1, 1), (1, 2), (3, 2), (31, 40), (40, 41)])
def test_walls_row_spacing_is_numpys_median_of_the_seen_neighbours(shape):
    # Odd and even counts of seen pairs (a median of two middle values), unseen samples
    # among them; a grid with no pair is NaN.
    rng = np.random.default_rng(shape[0] * 100 + shape[1])
    x, y = (rng.normal(0, 0.01, shape).astype(np.float32) for _ in range(2))
    unseen = rng.random(shape) < 0.3
    x[unseen] = y[unseen] = np.nan
    for grid in ((x, y), (x[:, ::-1].copy(), y[:, ::-1].copy())):
        fast, reference = _walls.row_spacing(*grid), reference_walls.row_spacing(*grid)
        assert fast == reference or (np.isnan(fast) and np.isnan(reference))
    spaced = np.tile(np.arange(shape[1], dtype=np.float32) * np.float32(0.004), (shape[0], 1))
    expected = 0.004 if shape[1] > 1 else np.nan
    assert _walls.row_spacing(spaced, np.zeros_like(spaced)) == pytest.approx(expected,
                                                                              nan_ok=True)


@pytest.mark.parametrize("steps", [0, 1, 3, 200])
def test_walls_reach_through_flat_cells_as_opencvs_dilations(steps):
    rng = np.random.default_rng(steps)
    allowed = rng.random((40, 60)) < 0.7
    seeds = allowed & (rng.random(allowed.shape) < 0.02)
    seeds[0, 0] = seeds[39, 59] = True  # corners, inside allowed or not
    fast = _walls.reached(seeds.view(np.uint8), allowed.view(np.uint8), steps)
    assert_same(fast, reference_walls.reached(seeds, allowed, steps))
    assert not (fast & ~allowed & ~seeds).any()
