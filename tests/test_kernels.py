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
from reference import fingers as reference_fingers  # noqa: E402
from reference import jaws as reference_jaws  # noqa: E402
from reference import medians as reference_medians  # noqa: E402
from reference import rectangles as reference_rectangles  # noqa: E402
from reference import selection as reference_selection  # noqa: E402

from skelgrasp import DetectorConfig, _cloud, medians, morphology  # noqa: E402
from skelgrasp.cloud import MAX_PLAUSIBLE_DEPTH_M, organised_cloud  # noqa: E402
from skelgrasp.fit import _contacts, clearance, contacts, fingers, jaws  # noqa: E402
from skelgrasp.fit.clearance import Footing  # noqa: E402
from skelgrasp.steps import (  # noqa: E402
    _boundary,
    _contour,
    _rectangles,
    boundary,
    rectangles,
    selection,
)
from skelgrasp.steps.contour import closed_contour, link_neighbours  # noqa: E402
from skelgrasp.steps.skeleton import centroid  # noqa: E402
from skelgrasp.synthetic import add_noise, clutter_scene  # noqa: E402
from skelgrasp.types import CameraIntrinsics, GripperSpec  # noqa: E402


def assert_same(fast, slow):
    """Equal arrays of equal dtype and shape, NaN where NaN, through tuples."""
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
