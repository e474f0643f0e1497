"""The compiled kernels (``src/skelgrasp/**/_*.pyx``) give what their NumPy references
(``tests/reference``) or OpenCV give, bit for bit: on cases that reach each kernel's every
branch (off the image, missing depth, ties, empty inputs) and on hypothesis's inputs."""

import cv2
import numpy as np
import pytest
from helpers.optional import require

require("hypothesis", "needs the dev extra's hypothesis")

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402
from reference import cloud as reference_cloud  # noqa: E402
from reference import medians as reference_medians  # noqa: E402

from skelgrasp import _cloud, medians, morphology  # noqa: E402
from skelgrasp.cloud import MAX_PLAUSIBLE_DEPTH_M, organised_cloud  # noqa: E402
from skelgrasp.steps.skeleton import centroid  # noqa: E402
from skelgrasp.types import CameraIntrinsics  # noqa: E402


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
