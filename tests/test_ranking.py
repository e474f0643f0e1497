"""The grasp across objects: the best by one score of the objects looked at (the object's
height one of its terms), not the first object that has one. Judged on the noise-free
render of ``benchmarks/bins.py``'s dense totes (ground truth), not by the detector's own
checks."""

import sys
from pathlib import Path

import numpy as np
import pytest

from skelgrasp import DetectorConfig, GraspDetector
from skelgrasp.errors import InputError
from skelgrasp.fit.clearance import Footing
from skelgrasp.fit.fingers import FingerFit, FitParams, fit_fingers
from skelgrasp.fit.score import SCORE_WEIGHTS, grasp_scores
from skelgrasp.types import GripperSpec

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from bins import dense_cases, dense_tote, judged  # noqa: E402

FRAMES_A_CAMERA = 20
"""``bins.py``'s dense set: this many totes a camera."""

CASES = [("phoxi", 1), ("phoxi", 6), ("primesense", 29), ("primesense", 31),
         ("primesense", 33), ("primesense", 36)]
"""Clean dense totes (camera, pile seed) in which the first object with a grasp, highest
first, holds a grasp that fails on the truth."""


@pytest.fixture(scope="module")
def totes():
    """The cases as the frames seen, and what ``judged`` needs of the truth."""
    frames = [dense_tote(*case) for case in dense_cases(FRAMES_A_CAMERA)
              if case[:2] in CASES]
    assert len(frames) == len(CASES)
    return [(f.seen, (f.rotation, f.centre, f.above, len(f.pile))) for f in frames]


def best_valid_score(region) -> float:
    return float(region.candidates.score[region.best])


def test_the_grasp_is_the_best_of_the_objects_looked_at_and_holds_on_the_truth(totes):
    held = 0
    for seen, truth in totes:
        detection = GraspDetector(seen.intrinsics).detect(seen.depth)
        grasped = [k for k, o in enumerate(detection.objects) if o.best is not None]
        # One object with a grasp and one more looked at (compared_objects = 1), and the
        # grasp is the better: no object looked at has a valid candidate above it.
        assert grasped and len(detection.objects) == grasped[0] + 2
        assert detection.grasp.score == pytest.approx(
            max(best_valid_score(detection.objects[k]) for k in grasped), abs=1e-9)
        held += judged(detection.grasp, *truth)[1]
    # The first object's grasp holds on none of them (the cases' rule); the best of the
    # objects looked at holds on all but one at most.
    assert held >= len(totes) - 1


def test_with_no_object_compared_the_first_object_with_a_grasp_is_taken(totes):
    first = DetectorConfig(compared_objects=0)
    held = 0
    for seen, truth in totes:
        detection = GraspDetector(seen.intrinsics, config=first).detect(seen.depth)
        assert detection.objects[-1].best is not None
        assert all(o.best is None for o in detection.objects[:-1])
        assert detection.grasp.object_index == len(detection.objects) - 1
        held += judged(detection.grasp, *truth)[1]
    assert held <= 1


def test_the_objects_height_is_a_term_of_the_score():
    n = 3
    fit = FingerFit(verdict=np.zeros(n, dtype=np.int64), centre_px=np.zeros((n, 2)),
                    opening_m=np.full(n, 0.08), object_width_m=np.full(n, 0.05),
                    tips_m=np.full(n, 0.01), depth_share=np.array([1.0, 0.5, 0.0]),
                    contact_angle_rad=np.zeros(n))
    distance_m = np.array([0.0, 0.0, 0.1])

    def scores(share: float) -> np.ndarray:
        return grasp_scores(fit, distance_m, height_share=share, friction_coefficient=0.5,
                            max_opening_m=0.1)

    top, half = scores(1.0), scores(0.5)
    assert top[0] == pytest.approx(1.0)
    # The same grasps on an object half as high: each lower by half the height's weight,
    # their order within the object unchanged.
    np.testing.assert_allclose(top - half, 0.5 * SCORE_WEIGHTS["height"])
    assert list(np.argsort(-top)) == list(np.argsort(-half)) == [0, 1, 2]
    # A share outside 0 to 1 (a height above the frame's highest by noise) counts as its
    # bound.
    np.testing.assert_allclose(scores(1.7), top)
    np.testing.assert_allclose(scores(-0.2), scores(0.0))
    assert sum(SCORE_WEIGHTS.values()) == pytest.approx(1.0)


def test_compared_objects_is_a_whole_number():
    with pytest.raises(InputError, match="compared_objects must be an integer >= 0"):
        DetectorConfig(compared_objects=-1)
    assert DetectorConfig(compared_objects=0).compared_objects == 0


def test_a_low_objects_whole_height_is_a_shallow_grip_in_the_score():
    # Nothing beside either object: the fingertips stop 5 mm above the support, or th below
    # the top. A 2 cm slab is held 1.5 cm deep, half the 3 cm aimed for; a 6 cm box the
    # whole 3 cm. (The share once was of what the object's height allows: 1 for both, and
    # a grasp 4 mm deep on a card ranked level with one 3 cm deep on a box.)
    heights = np.zeros((200, 200), dtype=np.float32)
    fit = fit_fingers(Footing(heights_m=heights, shadowed=np.zeros_like(heights, dtype=bool)),
                      np.array([[100.0, 100.0], [100.0, 100.0]]), np.zeros(2),
                      (np.array([-10.0, -10.0]), np.array([10.0, 10.0])),
                      np.array([0.02, 0.06], dtype=np.float32), px_per_m=1 / 0.0015,
                      gripper=GripperSpec(),
                      params=FitParams(preshape_clearance_m=0.015, finger_clearance_m=0.005,
                                       mask_margin_m=0.008, depth_threshold_m=0.03,
                                       grip_depth_m=0.03, min_grip_depth_m=0.02,
                                       friction_coefficient=0.5, contact_rise_m=0.005,
                                       min_object_height_m=0.01, sample_step_px=2.0))
    assert list(fit.tips_m) == pytest.approx([0.005, 0.03], abs=1e-6)
    assert list(fit.depth_share) == pytest.approx([0.5, 1.0], abs=1e-6)
