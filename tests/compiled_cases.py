"""(Run by ``test_compiled.py`` in a process of its own.) The compiled loops (numba, the
``fast`` extra) give what the NumPy code gives, bit for
bit: each loop on random cases that reach its every branch (off the image, unknown
heights, shadows, empty parts), and whole detections on rendered and real frames."""

import dataclasses
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest
from test_real import read

from skelgrasp.synthetic import add_noise, clutter_scene, ring_scene

pytest.importorskip("numba")

from skelgrasp import (  # noqa: E402
    DetectorConfig,
    GraspDetector,
    compiled,
)
from skelgrasp.fit import contacts, fingers  # noqa: E402
from skelgrasp.fit.clearance import Footing, box_max  # noqa: E402
from skelgrasp.steps.selection import judge_rectangles, object_zone, sample_code  # noqa: E402
from skelgrasp.types import CameraIntrinsics, GripperSpec  # noqa: E402
from skelgrasp.view import (  # noqa: E402
    sampling,
)


@pytest.fixture(autouse=True)
def compiled_loops():
    """Every test here runs with the compiled loops on (the test process turns them off)."""
    with compiled.using():
        yield


def both(function, *args, **kwargs):
    """``function``'s result compiled and with NumPy only."""
    assert compiled.enabled()
    fast = function(*args, **kwargs)
    with compiled.numpy_only():
        assert not compiled.enabled()
        slow = function(*args, **kwargs)
    return fast, slow


def assert_same(fast, slow):
    """Equal arrays of equal dtype and shape, NaN where NaN, through tuples and dataclasses."""
    if dataclasses.is_dataclass(fast):
        fast, slow = dataclasses.astuple(fast), dataclasses.astuple(slow)
    if isinstance(fast, tuple):
        for a, b in zip(fast, slow, strict=True):
            assert_same(a, b)
        return
    fast, slow = np.asarray(fast), np.asarray(slow)
    assert fast.dtype == slow.dtype and fast.shape == slow.shape
    assert np.array_equal(fast, slow, equal_nan=True)


def heights(rng, shape=(90, 110)):
    """Random heights with blocks, unknown cells and a shadow mask."""
    out = np.zeros(shape, dtype=np.float32)
    for _ in range(12):
        y, x = rng.integers(0, shape[0]), rng.integers(0, shape[1])
        out[y:y + rng.integers(3, 30), x:x + rng.integers(3, 30)] = rng.uniform(0.005, 0.1)
    out += rng.normal(0, 0.001, shape).astype(np.float32)
    out[rng.random(shape) < 0.05] = np.nan
    return out, rng.random(shape) < 0.2


def candidates(rng, n, shape):
    """Centres over and beyond the image, any angle."""
    centres = np.stack([rng.uniform(-10, shape[1] + 10, n), rng.uniform(-10, shape[0] + 10, n)],
                       axis=1)
    return centres, rng.uniform(-np.pi, np.pi, n)


@pytest.mark.parametrize("seed", range(6))
def test_box_max_compiled_is_numpy(seed):
    rng = np.random.default_rng(seed)
    top, hidden = heights(rng)
    top[rng.integers(0, 90, 2), rng.integers(0, 110, 2)] = np.inf  # an obstacle, counted
    centres, angles = candidates(rng, 40, top.shape)
    lo = rng.uniform(-20, 10, 40)
    for along, mirrored in (((lo, lo + rng.uniform(0, 30, 40)), True), ((-7.5, 12.0), False)):
        for masked in (hidden, None):
            assert_same(*both(box_max, top, centres, angles, along_px=along,
                              across_px=float(rng.uniform(0, 6)),
                              step_px=float(rng.uniform(0.7, 3)), mirrored=mirrored,
                              hidden=masked))
    assert_same(*both(box_max, top, centres[:0], angles[:0], along_px=(0, 1), across_px=1,
                      step_px=1))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_judge_rectangles_compiled_is_numpy(seed, dtype):
    rng = np.random.default_rng(seed)
    top, _ = heights(rng)
    depth = np.where(np.isfinite(top), 0.7 - top, 0.0).astype(dtype)
    mask = np.nan_to_num(top) > 0.004
    zone = object_zone(mask, margin_px=int(rng.integers(0, 4)))
    n = 60
    centres, angles = candidates(rng, n, top.shape)
    # Centres on the mask as well as anywhere.
    on = np.argwhere(mask)[rng.integers(0, mask.sum(), n // 2)]
    centres[:n // 2] = on[:, ::-1]
    fast, slow = both(judge_rectangles, centres, angles, rng.uniform(10, 80, n),
                      rng.uniform(4, 25, n), mask, zone, depth,
                      depth_threshold_m=float(rng.uniform(0.0, 0.05)),
                      min_finger_valid=float(rng.uniform(0, 1)),
                      sample_step_px=float(rng.uniform(1, 3)))
    assert_same(fast, slow)
    # Every verdict is reached somewhere among the seeds; here at least three.
    assert len(set(fast.verdict.tolist())) >= 3


def fit_params(step_px):
    """The fit's settings of these cases, ``step_px`` apart."""
    return fingers.FitParams(preshape_clearance_m=0.01, finger_clearance_m=0.005,
                             mask_margin_m=0.003, depth_threshold_m=0.03, grip_depth_m=0.02,
                             min_grip_depth_m=0.01, friction_coefficient=0.5,
                             contact_rise_m=0.01, min_object_height_m=0.006,
                             sample_step_px=step_px)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dtypes", [(np.float32, np.float32), (np.float64, np.float32),
                                    (np.float32, np.float64)])
def test_fit_fingers_compiled_is_numpy(seed, dtypes):
    # Heights and tops in either precision; objects wider than the stroke, tops below the
    # least grip, palms over tall neighbours and free, no candidate at all.
    rng = np.random.default_rng(seed)
    top, hidden = heights(rng)
    top = top.astype(dtypes[0])
    n = 60
    centres, angles = candidates(rng, n, top.shape)
    part_from = -rng.uniform(1, 40, n)
    part_to = rng.uniform(1, 40, n)
    tops = rng.uniform(-0.005, 0.12, n).astype(dtypes[1])
    footing = Footing(heights_m=top, shadowed=hidden)
    for tall in (0.5, 0.0):
        footing.heights_m[5, 5] = tall  # a tall neighbour, or none: the palm free
        fit = both(fingers.fit_fingers, footing, centres, angles, (part_from, part_to), tops,
                   px_per_m=float(rng.uniform(300, 900)), gripper=GripperSpec(),
                   params=fit_params(float(rng.uniform(1, 3))))
        assert_same(*fit)
        assert len(set(fit[0].verdict.tolist())) >= 3
    empty = both(fingers.fit_fingers, footing, centres[:0], angles[:0],
                 (part_from[:0], part_to[:0]), tops[:0], px_per_m=500.0, gripper=GripperSpec(),
                 params=fit_params(2.0))
    assert_same(*empty)


@pytest.mark.parametrize("seed", range(6))
def test_contact_angles_compiled_is_numpy(seed):
    rng = np.random.default_rng(seed)
    top, hidden = heights(rng)
    n = 50
    centres, angles = candidates(rng, n, top.shape)
    half = rng.uniform(2, 40, n)
    half[::7] = np.nan  # candidates not fitted
    tips = rng.uniform(0.0, 0.08, n)
    for across in (0.0, float(rng.uniform(1, 5))):
        assert_same(*both(contacts._contact_angles, Footing(heights_m=top, shadowed=hidden),
                          centres, (np.cos(angles), np.sin(angles)), half,
                          (tips, rng.uniform(-0.005, 0.02, n)), px_per_m=600.0,
                          unseen_rad=0.3, across_px=across))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_palm_free_compiled_is_numpy(dtype):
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
        fast, slow = both(fingers._palm_free, top, centres + shift, reach, below)
        assert fast == slow
    assert both(fingers._palm_free, top, np.full((2, 2), np.nan), 5.0, 0.0) == (True, True)
    assert not fingers._palm_free(top, centres, 30.0, 0.3)  # the cell at 0.3 is near


@pytest.mark.parametrize("tips_dtype", [np.float32, np.float64])
def test_detector_fit_spread_and_jaws_compiled_are_numpy(tips_dtype):
    from skelgrasp.fit import jaws
    from skelgrasp.fit.fingers import FingerFit
    rng = np.random.default_rng(5)
    k, n = 7, 12
    fit = FingerFit(verdict=rng.integers(0, 9, k), centre_px=rng.uniform(-3, 23, (k, 2)),
                    opening_m=rng.random(k), object_width_m=rng.random(k),
                    tips_m=rng.random(k).astype(tips_dtype), depth_share=rng.random(k),
                    contact_angle_rad=rng.random(k))
    index = np.sort(rng.choice(n, k, replace=False))
    fast, slow = both(jaws._scatter, fit, index, n)
    assert_same(fast, slow)
    assert fast.tips_m.dtype == tips_dtype and np.isnan(fast.opening_m).sum() == n - k
    mask = rng.random((20, 20)) < 0.5
    centres = fast.centre_px.copy()
    centres[0] = (19.5, 3.0)  # rounds to 20: off the image
    centres[1] = (-0.5, 0.4)  # rounds to 0 (half to even): on the image
    verdict = rng.integers(0, 9, n)
    fast_v, slow_v = both(jaws._jaws_on_object, verdict, centres, mask)
    assert_same(fast_v, slow_v)
    assert (fast_v != verdict).any() and (fast_v == verdict).any()


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_sample_code_compiled_is_numpy(dtype):
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.3, 1.2, (41, 53)).astype(dtype)
    depth[rng.random(depth.shape) < 0.1] = np.nan
    depth[0, :4] = (0.0, -0.5, np.inf, -np.inf)
    mask, zone = rng.random(depth.shape) < 0.4, rng.random(depth.shape) < 0.5
    for window in ((slice(None), slice(None)), (slice(3, 30), slice(5, 41))):
        code = both(sample_code, mask[window], zone[window], depth[window])
        assert_same(*code)
        assert set(np.unique(code[0])) == set(range(8))


def detections(depth, camera, config=None):
    detector = GraspDetector(camera, config=config)
    return both(detector.detect, depth)


def assert_same_detection(fast, slow):
    assert fast.reason == slow.reason
    for field in ("height_m", "objects", "workspace", "filled", "shadowed"):
        assert_same(getattr(fast.view, field), getattr(slow.view, field))
    assert fast.view.shadowed.any()  # the shadows' levels were asked
    for a, b in zip(fast.grasps, slow.grasps, strict=True):
        assert a.rect == b.rect and a.view_rect == b.view_rect and a.score == b.score
        assert a.pose.opening_m == b.pose.opening_m
        assert np.array_equal(a.pose.position_m, b.pose.position_m)
    for a, b in zip(fast.objects, slow.objects, strict=True):
        assert np.array_equal(a.mask, b.mask)
        for field in dataclasses.fields(a.candidates):
            assert_same(getattr(a.candidates, field.name), getattr(b.candidates, field.name))


@pytest.mark.parametrize("scene", [ring_scene, lambda: clutter_scene(2)])
def test_detections_compiled_are_numpy_on_rendered_frames(scene):
    frame = add_noise(scene(), seed=4)
    fast, slow = detections(frame.depth, frame.intrinsics, DetectorConfig(top_k=3))
    assert fast.grasp is not None
    assert_same_detection(fast, slow)


@pytest.mark.parametrize("name", ["arc-bin/input-0", "pcl/floor_frame_20121214T142256.068683"])
def test_detections_compiled_are_numpy_on_real_frames(name):
    frame = read(name)
    fast, slow = detections(frame.depth_m, frame.intrinsics, DetectorConfig(top_k=3))
    assert fast.grasp is not None
    assert_same_detection(fast, slow)


@pytest.mark.parametrize("scale", [1.5, 2.0])
def test_detections_compiled_are_numpy_on_larger_frames(scale):
    # Camera samples every third and every fourth pixel: the shadows' steps divide by the
    # sample step, or multiply by its reciprocal where that is a power of two.
    frame = read("arc-bin/input-0")
    depth = cv2.resize(frame.depth_m, None, fx=scale, fy=scale,
                       interpolation=cv2.INTER_NEAREST)
    k = frame.intrinsics
    camera = CameraIntrinsics(width=depth.shape[1], height=depth.shape[0], fx=k.fx * scale,
                              fy=k.fy * scale, cx=k.cx * scale, cy=k.cy * scale)
    assert sampling.sampling(depth, camera, DetectorConfig().view_resolution_m)[0] == 2 * scale
    fast, slow = detections(depth, camera, DetectorConfig(top_k=3))
    assert fast.grasp is not None
    assert_same_detection(fast, slow)


def test_detections_compiled_are_numpy_with_an_arm_over_an_object():
    # The frame of test_real's arm: cells where the bar lies over the box are the bar's.
    frame = read("arc-bin/input-0")
    depth = frame.depth_m.copy()
    depth[:160, 300:340] = np.median(depth[depth > 0]) - 0.35
    fast, slow = detections(depth, frame.intrinsics, DetectorConfig(top_k=3))
    assert fast.grasp is not None
    assert_same_detection(fast, slow)


def test_the_compiled_loops_are_on_unless_the_environment_turns_them_off():
    # numba is loaded only when a detection first asks whether the loops run.
    code = ("import sys; from skelgrasp import compiled; print(compiled.available(), "
            "'numba' in sys.modules, compiled.enabled(), 'numba' in sys.modules)")
    env = {k: v for k, v in os.environ.items() if k != compiled.ENV}
    for value, expected in ((None, "True False True True"), ("0", "True False False False"),
                            ("1", "True False True True")):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env=env if value is None else {**env, compiled.ENV: value},
                             check=True)
        assert out.stdout.split() == expected.split()


def test_a_numba_that_does_not_load_is_a_warning_and_the_numpy_code_runs(tmp_path):
    # A numba package that fails on import, as one built for another NumPy does.
    (tmp_path / "numba").mkdir()
    (tmp_path / "numba" / "__init__.py").write_text(
        "raise ImportError('Numba needs NumPy 2.3 or less')\n")
    code = ("import warnings; warnings.simplefilter('error'); from skelgrasp import compiled\n"
            "try:\n    compiled.enabled()\nexcept RuntimeWarning as w:\n    print(w)\n"
            "warnings.simplefilter('ignore'); print(compiled.enabled())")
    env = {k: v for k, v in os.environ.items() if k != compiled.ENV}
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env.get("PYTHONPATH", "")])
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, check=True).stdout.splitlines()
    assert out == ["numba does not load (Numba needs NumPy 2.3 or less): the NumPy code runs",
                   "False"]


def test_a_ctrl_c_reported_by_numba_as_a_system_error_is_a_keyboard_interrupt():
    def interrupted_in_a_callback():
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as err:
            raise SystemError("returned a result with an exception set") from err

    def failing():
        raise SystemError("something else")

    with pytest.raises(KeyboardInterrupt):
        compiled.interruptible(interrupted_in_a_callback)()
    with pytest.raises(SystemError, match="something else"):
        compiled.interruptible(failing)()
    assert compiled.interruptible(lambda a, b: a + b)(1, 2) == 3
