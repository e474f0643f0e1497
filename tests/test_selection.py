"""Step 4: final selection: object between two finger parts, fingers deeper than th."""

import math

import numpy as np

from skelgrasp import DetectorConfig
from skelgrasp.steps.selection import (
    VERDICTS,
    JudgementParams,
    judge_rectangles,
    object_zone,
    rank_by_distance,
    sample_code,
)


def bar_scene(neighbour=False, missing=False):
    """A 28 px wide, 6 cm tall bar (columns 86-113) on a table at 0.80 m."""
    depth = np.full((120, 200), 0.80)
    mask = np.zeros((120, 200), dtype=bool)
    mask[20:100, 86:114] = True
    depth[mask] = 0.74
    if neighbour:
        depth[20:100, 130:150] = 0.76  # another object where the right finger goes
    if missing:
        depth[:, 118:140] = 0.0
    return depth, mask


def judge(depth, mask, centre=(100.0, 60.0), angle=0.0, length=66.0, width=16.0, margin=0):
    code = sample_code(mask, object_zone(mask, margin_px=margin), depth)
    judgement = judge_rectangles(np.array([centre]), np.array([angle]), np.array([length]),
                                 np.array([width]), code, depth,
                                 params=JudgementParams.from_config(DetectorConfig()))
    return VERDICTS[judgement.verdict[0]], judgement


def test_grasp_across_a_bar_is_valid():
    verdict, judgement = judge(*bar_scene())
    assert verdict == "valid"
    assert judgement.reference_depth_m[0] == np.float64(0.74)
    assert abs(judgement.object_width_px[0] - 28) <= 2


def test_finger_on_a_neighbour_is_rejected():
    assert judge(*bar_scene(neighbour=True))[0] == "finger_collision"


def test_closing_along_the_bar_is_too_wide():
    assert judge(*bar_scene(), angle=math.pi / 2)[0] == "object_too_wide"


def test_centre_off_the_object():
    assert judge(*bar_scene(), centre=(40.0, 60.0))[0] == "centre_off_object"


def test_depth_threshold_is_strict_and_counts_from_the_top():
    depth, mask = bar_scene()
    depth[~mask] = 0.7699  # less than th = 3 cm below the top
    assert judge(depth, mask)[0] == "finger_collision"
    depth[~mask] = 0.7701
    assert judge(depth, mask)[0] == "valid"


def test_missing_depth_rule():
    depth, mask = bar_scene(missing=True)
    # The right finger part (columns 114-133) is mostly missing: not judged safe.
    assert judge(depth, mask)[0] == "finger_depth_missing"
    depth, mask = bar_scene()
    depth[60, 120] = np.nan  # a single dropout is ignored
    assert judge(depth, mask)[0] == "valid"


def test_out_of_image():
    depth, mask = bar_scene()
    assert judge(depth, mask, centre=(100.0, 60.0), length=260.0)[0] == "out_of_image"


def test_margin_lets_the_rim_count_as_object():
    depth, mask = bar_scene()
    inner = np.zeros_like(mask)
    inner[22:98, 89:111] = True  # the contour ran 3 px inside the rim
    assert judge(depth, inner)[0] == "finger_collision"
    assert judge(depth, inner, margin=4)[0] == "valid"


def test_rank_by_distance_is_deterministic():
    centres = np.array([[10.0, 10.0], [12.0, 10.0], [8.0, 10.0], [10.0, 12.0]])
    angles = np.array([0.0, 0.1, 0.2, 0.3])
    order = rank_by_distance(centres, angles, (10.0, 10.0))
    assert order[0] == 0
    # Three at distance 2: by row, then by column.
    assert list(order[1:]) == [2, 1, 3]
