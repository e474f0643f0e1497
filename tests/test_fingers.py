"""The jaws as they are: pre-shape, finger depth from the object, contacts in the friction
cone, and the ranked top-k. Each rule on an exact small case that fails without it, judged
on the noise-free render (ground truth), not by the detector's own checks."""

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from reference.contacts import crossing

from skelgrasp import DetectorConfig, GraspDetector, retries
from skelgrasp.fit.clearance import Footing
from skelgrasp.fit.contacts import contact_angles
from skelgrasp.fit.fingers import FitParams, fit_fingers
from skelgrasp.io import read_frame
from skelgrasp.steps.selection import VERDICTS
from skelgrasp.synthetic import Box, Ring, Sphere, add_noise, render, tote
from skelgrasp.types import VIRTUAL_HEIGHT_M, GripperSpec

WSG50 = GripperSpec()


def detect(scene, gripper=WSG50, **config):
    detector = GraspDetector(scene.intrinsics, gripper, config=DetectorConfig(**config))
    return detector.detect(scene.depth)


def highest_under_pads(scene, grasp, gripper):
    """Ground truth: the highest point (above the table) of the noise-free render under each
    pad's footprint at the grasp's pre-shaped opening, seen straight down."""
    heights = scene.table_z - scene.depth
    x, y, z = grasp.pose.position_m
    closing = grasp.pose.rotation[:, 0]
    across = grasp.pose.rotation[:, 1]
    fx = scene.intrinsics.fx
    worst = -np.inf
    for side in (-1, 1):
        corners = []
        for along, sideways in ((0.5 * grasp.pose.opening_m, -1),
                                (0.5 * grasp.pose.opening_m + gripper.pad_thickness_m, -1),
                                (0.5 * grasp.pose.opening_m + gripper.pad_thickness_m, 1),
                                (0.5 * grasp.pose.opening_m, 1)):
            p = (np.array([x, y, z]) + side * along * closing
                 + sideways * 0.5 * gripper.finger_thickness_m * across)
            corners.append([fx * p[0] / p[2] + scene.intrinsics.cx,
                            scene.intrinsics.fy * p[1] / p[2] + scene.intrinsics.cy])
        footprint = np.zeros(heights.shape, np.uint8)
        cv2.fillConvexPoly(footprint, np.rint(np.array(corners)).astype(np.int32), 1)
        worst = max(worst, float(heights[footprint.astype(bool)].max()))
    return worst


def highest_under_palm(scene, grasp, gripper):
    """Ground truth: the highest point (above the table) of the noise-free render under the
    palm's footprint, seen straight down."""
    heights = scene.table_z - scene.depth
    centre = np.asarray(grasp.pose.position_m)
    closing, across = grasp.pose.rotation[:, 0], grasp.pose.rotation[:, 1]
    corners = []
    for along, sideways in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        p = (centre + along * 0.5 * gripper.palm_length_m * closing
             + sideways * 0.5 * gripper.palm_width_m * across)
        corners.append([scene.intrinsics.fx * p[0] / p[2] + scene.intrinsics.cx,
                        scene.intrinsics.fy * p[1] / p[2] + scene.intrinsics.cy])
    footprint = np.zeros(heights.shape, np.uint8)
    cv2.fillConvexPoly(footprint, np.rint(np.array(corners)).astype(np.int32), 1)
    return float(heights[footprint.astype(bool)].max())


def tips_height(scene, grasp):
    """The fingertips' height above the table: the grasp point less its finger depth."""
    return scene.table_z - grasp.pose.position_m[2] - grasp.pose.finger_depth_m


def test_tube_wall_with_fingers_inside_the_hole_only_when_preshaped():
    # An open tube 9 cm across (with the object margin, more than the 10 cm stroke) with a
    # 4.4 cm hole: the only grasp is across its 2.3 cm wall, one finger in the hole. Opened
    # to the full stroke, that finger would land on the far wall. (At a 1.5 cm clearance,
    # where the wall's grasp is found before the tangential chords of the default 3 cm.)
    tube = Ring(x=0.0, y=0.0, yaw=0.0, outer=0.045, inner=0.022, h=0.06)
    scene = render([tube])
    gripper = GripperSpec()
    detection = detect(scene, preshape_clearance_m=0.015)
    grasp = detection.grasp
    assert grasp is not None
    assert grasp.pose.opening_m == pytest.approx(0.023 + 0.03, abs=0.004)
    # Ground truth: nothing under either pad stands as high as the fingertips.
    assert highest_under_pads(scene, grasp, gripper) < tips_height(scene, grasp)
    # The grasp straddles the wall: its centre on the tube, its axis radial.
    x, y = grasp.rect.center_px
    assert scene.labels[int(round(y)), int(round(x))] == 1
    assert is_radial(grasp.rect, scene.centre_px(1))
    # The same grasp with the jaws at the full stroke puts the inner finger on the far wall.
    chosen = detection.objects[grasp.object_index].candidates[
        detection.objects[grasp.object_index].best]

    def verdict(clearance_m):
        half = 0.5 * chosen.object_width_px
        fit = fit_fingers(
            Footing(heights_m=detection.view.height_m, shadowed=detection.view.shadowed),
            np.array([chosen.rect.center_px]),
            np.array([chosen.rect.angle_rad]), (np.array([-half]), np.array([half])),
            np.array([VIRTUAL_HEIGHT_M - chosen.reference_depth_m]),
            px_per_m=1 / 0.0015, gripper=gripper,
            params=FitParams(preshape_clearance_m=clearance_m, finger_clearance_m=0.005,
                             mask_margin_m=0.008, depth_threshold_m=0.03, grip_depth_m=0.03,
                             min_grip_depth_m=0.02, friction_coefficient=0.5,
                             contact_rise_m=0.005, min_object_height_m=0.01,
                             sample_step_px=2.0))
        return VERDICTS[fit.verdict[0]]

    assert verdict(0.015) == "valid"
    assert verdict(0.05) == "finger_collision"


def is_radial(rect, centre_px):
    """Whether the closing axis points (within 20 degrees) at ``centre_px``."""
    x, y = rect.center_px
    turn = abs(rect.angle_rad - math.atan2(y - centre_px[1], x - centre_px[0])) % math.pi
    return min(turn, math.pi - turn) < math.radians(20)


def test_a_2cm_slab_is_grasped_to_its_own_height():
    slab = Box(x=0.0, y=0.0, yaw=0.3, lx=0.12, ly=0.05, h=0.02)
    scene = add_noise(render([slab]), seed=4)
    grasp = detect(scene).grasp
    assert grasp is not None
    # The fingertips go to the slab's height less the 5 mm clearance, above the table.
    assert tips_height(scene, grasp) == pytest.approx(0.005, abs=0.004)
    assert grasp.pose.finger_depth_m == pytest.approx(0.015, abs=0.004)
    # The paper's constant th (3 cm below the top) finds the table under the fingers.
    assert detect(scene, view="camera").grasp is None


def test_a_ball_held_only_by_its_cap_slips():
    # Fingers 2 cm long reach 1.5 cm below the top of an 8 cm ball: the contacts lie 39
    # degrees above its equator, beyond the friction cone (26.6 degrees for mu = 0.5).
    ball = render([Sphere(x=0.0, y=0.0, yaw=0.0, radius=0.04)])
    short = GripperSpec(finger_length_m=0.02)
    detection = detect(ball, short, min_grip_depth_m=0.01)
    assert detection.grasp is None
    assert "contact_slope" in {c.verdict for c in detection.candidates}
    # With the friction of a sticky pad (mu = 1, 45 degrees) the same grasp holds ...
    assert detect(ball, short, min_grip_depth_m=0.01, friction_coefficient=1.0).grasp
    # ... and fingers reaching 3 cm below its top (the default; the top is the median under
    # the jaws' line, so a little lower) touch it less than 15 degrees above its equator,
    # inside the cone.
    grasp = detect(ball).grasp
    assert grasp is not None
    assert 0.04 < tips_height(ball, grasp) < 0.05


def test_contact_angle_of_a_step_and_a_slope_exactly():
    heights = np.zeros((20, 60))
    heights[:, 20:40] = 0.05  # a 5 cm wall face at x = 20 and x = 40
    centres = np.array([[30.0, 10.0]])
    tips, rise = np.array([0.01]), np.array([0.005])
    seen = np.zeros(heights.shape, dtype=bool)

    def angle(shadowed):
        return contact_angles(Footing(heights_m=heights, shadowed=shadowed), centres,
                              np.zeros(1), np.array([15.0]), (tips, rise), px_per_m=1000.0,
                              unseen_rad=0.3)[0]

    assert angle(seen) < math.radians(2)
    # A 45 degree ramp from x = 15 to 30, 1 mm per pixel at 1000 px/m, mirrored.
    ramp = np.clip(np.minimum(np.arange(60) - 15, 45 - np.arange(60)), 0, None) * 0.001
    heights[:] = ramp[None, :]
    assert angle(seen) == pytest.approx(math.pi / 4, abs=1e-6)
    # A contact in a shadow is not seen: it counts at unseen_rad, whatever the fill's slope.
    heights[:, 30:40], heights[:, 40:] = 0.05, 0.0  # a wall on the right
    shadow = seen.copy()
    shadow[:, :30] = True
    assert angle(shadow) == 0.3
    # The right ramp in a shadow and the left one seen: the seen one's 45 degrees is worse.
    heights[:] = ramp[None, :]
    shadow[:] = False
    shadow[:, 30:] = True
    assert angle(shadow) == pytest.approx(math.pi / 4, abs=1e-6)


def test_crossing_interpolates_and_reports_never():
    profile = np.array([[0.0, 0.0, 0.02, 0.04], [0.0, 0.0, 0.0, 0.0]])
    found = crossing(profile, np.array([0.01, 0.01]))
    assert found[0] == pytest.approx(1.5)
    assert np.isnan(found[1])


def test_top_k_ranks_distinct_grasps_best_first_across_objects():
    tall = Box(x=-0.08, y=0.0, yaw=0.0, lx=0.10, ly=0.05, h=0.08)
    low = Box(x=0.09, y=0.02, yaw=0.5, lx=0.10, ly=0.04, h=0.04)
    scene = render([tall, low])
    detection = detect(scene, top_k=40)
    grasps = detection.grasps
    assert detection.grasp is grasps[0]
    assert 2 <= len(grasps) <= 40
    labels = [scene.labels[int(round(g.rect.center_px[1])), int(round(g.rect.center_px[0]))]
              for g in grasps]
    # Every grasp is on an object, both objects have some, and the list is best first
    # across them (the height of an object is a term of the score, not the search's order);
    # no two are the same grasp.
    assert set(labels) == {1, 2}
    scores = [g.score for g in grasps]
    assert scores == sorted(scores, reverse=True)
    for i, a in enumerate(grasps):
        for b in grasps[i + 1:]:
            apart = math.dist(a.pose.position_m[:2], b.pose.position_m[:2])
            turn = abs(a.rect.angle_rad - b.rect.angle_rad) % math.pi
            assert apart > 0.009 or min(turn, math.pi - turn) > math.radians(14)
    # top_k = 1 is the same best grasp, the better of the first object with a grasp and
    # the one after it (compared_objects); with none compared, the first object's.
    single = detect(scene)
    assert single.grasps == (single.grasp,) and single.grasp == grasps[0]
    assert len(single.objects) == len(detection.objects) == 2
    first = detect(scene, compared_objects=0)
    assert len(first.objects) == 1 and first.grasp.object_index == 0


def labels_between_pads(scene, grasp):
    """Ground truth: the labels on the jaws' line between the pre-shaped pads."""
    x, y = grasp.rect.center_px
    a, half = grasp.rect.angle_rad, 0.5 * grasp.rect.length_px
    return {int(scene.labels[int(round(y + t * math.sin(a))), int(round(x + t * math.cos(a)))])
            for t in np.linspace(-half, half, 60)}


@pytest.mark.parametrize("seed", [None, 1, 2])
def test_touching_boxes_one_grasped_not_the_pile(seed):
    # Two boxes side by side, 7 and 6 cm high: their tops are within the walk's 2 cm link
    # radius, so one contour wraps both; cut at the 1 cm step (split_step_m, opt-in), the
    # grasp holds the top one.
    tall = Box(x=0.0, y=0.0, yaw=0.3, lx=0.07, ly=0.035, h=0.07)
    low = Box(x=-0.035 * math.sin(0.3), y=0.035 * math.cos(0.3), yaw=0.3, lx=0.07, ly=0.035,
              h=0.06)
    clean = render([tall, low])
    scene = clean if seed is None else add_noise(clean, seed)
    grasp = detect(scene, split_step_m=0.005).grasp
    assert grasp is not None
    assert labels_between_pads(scene, grasp) <= {0, 1}
    assert highest_under_pads(clean, grasp, WSG50) < tips_height(clean, grasp)
    # Without the cut (the default), the pile is one object and the jaws close on both.
    assert 2 in labels_between_pads(scene, detect(scene).grasp)


def test_contact_angle_in_plan_a_corner_a_face_and_a_chord():
    # 1 mm cells. The lines either side of the axis, 4 cells off, find the outline's turn.
    tips, rise = np.array([0.01]), np.array([0.005])
    centres = np.array([[50.0, 50.0]])
    seen = np.zeros((100, 100), dtype=bool)
    ys, xs = np.mgrid[0:100, 0:100]

    def angle(heights, closing_rad=0.0):
        return contact_angles(Footing(heights_m=heights, shadowed=seen), centres,
                              np.array([closing_rad]), np.array([40.0]), (tips, rise),
                              px_per_m=1000.0, unseen_rad=0.3, across_px=4.0)[0]

    # A 30 mm square box, square to the axis: walls met square on.
    box = np.where((abs(xs - 50) <= 15) & (abs(ys - 50) <= 15), 0.05, 0.0)
    assert angle(box) < math.radians(2)
    # A box turned 45 degrees, closed on across its corner (the axis 12 mm off its centre):
    # the pads meet the corner's two faces at 45 degrees in plan, outside a friction cone of
    # atan(0.5) = 26.6 degrees. Through the box's centre, on its opposite corners, the
    # outline is symmetric about the axis: no turn.
    diamond = np.where(abs(xs - 50) + abs(ys - 62) <= 20, 0.05, 0.0)
    assert angle(diamond) == pytest.approx(math.pi / 4, abs=math.radians(3))
    assert angle(np.where(abs(xs - 50) + abs(ys - 50) <= 20, 0.05, 0.0)) < math.radians(2)
    # An upright cylinder of radius 20 mm, closed on along a chord 10 mm off its axis: the
    # wall's normal at the contact is asin(10 / 20) = 30 degrees off the closing axis.
    cylinder = np.where(np.hypot(xs - 50, ys - 60) <= 20, 0.05, 0.0)
    assert angle(cylinder) == pytest.approx(math.radians(30), abs=math.radians(4))
    # Without the side lines the plan's turn is not seen (the check before it).
    assert contact_angles(Footing(heights_m=diamond, shadowed=seen), centres, np.zeros(1),
                          np.array([40.0]), (tips, rise), px_per_m=1000.0,
                          unseen_rad=0.3)[0] < math.radians(2)


def fit_box_with_post(box_h_m: float, post_x_m: float, post_h_m: float,
                      cfg: DetectorConfig):
    """The jaws on a 4 cm box (``box_h_m`` high) closed along x, with a 1 cm post
    ``post_h_m`` high ``post_x_m`` out on the closing axis, on 1.5 mm cells."""
    cell = 0.0015
    heights = np.zeros((200, 200), dtype=np.float32)
    heights[87:113, 87:113] = box_h_m
    post = int(round(post_x_m / cell))
    heights[97:103, 100 + post - 3:100 + post + 3] = post_h_m
    footing = Footing(heights_m=heights, shadowed=np.zeros(heights.shape, dtype=bool))
    half = 0.02 / cell
    return fit_fingers(
        footing, np.array([[100.0, 100.0]]), np.array([0.0]),
        (np.array([-half]), np.array([half])), np.array([box_h_m]), px_per_m=1 / cell,
        gripper=WSG50, params=FitParams.from_config(cfg))


@pytest.mark.parametrize(("post_x_m", "verdict"), [(0.07, "palm_collision"), (0.10, "valid")])
def test_a_tall_post_under_the_palm_only_while_it_is_under_the_palm(post_x_m, verdict):
    # A 3 cm high box; a 15 cm post on the closing axis beyond the pads: 7 cm out it is
    # under the 15.2 cm palm (the fingers cannot reach the box's depth), 10 cm out it is
    # past the palm's end.
    fit = fit_box_with_post(0.03, post_x_m, 0.15, DetectorConfig())
    assert VERDICTS[int(fit.verdict[0])] == verdict


@pytest.mark.parametrize(("min_grip_m", "verdict"), [(0.02, "valid"), (0.03, "palm_collision")])
def test_a_post_under_the_palm_leaves_a_grip_shallower_than_th(min_grip_m, verdict):
    # A 5 cm box and an 8 cm post under the palm 7 cm out: the palm, 6 cm above the tips,
    # clears the post by the 5 mm margin with the tips 2.5 cm above the table, 2.5 cm
    # below the box's top. That holds with a 2 cm least grip, not with the paper's 3 cm.
    fit = fit_box_with_post(0.05, 0.07, 0.08, DetectorConfig(min_grip_depth_m=min_grip_m))
    assert VERDICTS[int(fit.verdict[0])] == verdict
    assert float(fit.tips_m[0]) == pytest.approx(0.08 + 0.005 - WSG50.finger_length_m)


def test_a_box_against_a_tote_wall_is_grasped_with_the_jaws_slid_off_its_middle(monkeypatch):
    # A 5 cm wide box touching a 15 cm wall along its 6 cm side. Across the box a finger
    # meets the wall; along it, centred, the 7 cm palm overlaps the wall by 1 cm. Slid 2 cm
    # away from the wall, the jaws still close on the box's ends and the palm clears.
    inner, wide = 0.16, 0.05
    box = Box(x=0.0, y=inner - wide / 2 - 0.001, lx=0.06, ly=wide, h=0.05)
    scene = render(tote(inner=inner) + [box])
    grasp = detect(scene).grasp
    assert grasp is not None
    assert labels_between_pads(scene, grasp) <= {0, 5}
    tips = tips_height(scene, grasp)
    assert highest_under_pads(scene, grasp, WSG50) < tips
    assert highest_under_palm(scene, grasp, WSG50) < tips + WSG50.finger_length_m
    assert box.y - grasp.pose.position_m[1] > 0.01  # off the box's middle, away from the wall
    monkeypatch.setattr(retries, "SLIDES_M", ())
    assert detect(scene).grasp is None


BIN_PILE = Path(__file__).parent / "data" / "sim" / "bin-pile"


@pytest.mark.parametrize("split_failed_step_m", [0.005, 0.0])
def test_a_pile_that_is_one_region_is_grasped_on_one_of_its_objects(split_failed_step_m):
    # Five YCB objects in the simulator's bin (data/sim/bin-pile): they touch at similar
    # heights, the walk's contour wraps them, and with the jaws opened 3 cm a side the
    # region is too wide everywhere. Cut at its steps, or with the jaws opened less (the
    # room the neighbours leave), the jaws close on one object alone: along the jaws' line,
    # every other object (the simulator's segmentation) lies below the fingertips, which
    # pass over it.
    frame = read_frame(BIN_PILE)
    labels = cv2.imread(str(BIN_PILE / "segmentation.png"), cv2.IMREAD_UNCHANGED)
    detection = GraspDetector(frame.intrinsics, config=DetectorConfig(
        split_failed_step_m=split_failed_step_m)).detect(frame.depth_m)
    grasp = detection.grasp
    assert grasp is not None
    x, y = grasp.rect.center_px
    held = labels[int(round(y)), int(round(x))]
    assert held > 0
    support = detection.view.support
    tips_m = support.height_m(np.asarray(grasp.pose.position_m)) - grasp.pose.finger_depth_m
    a, half = grasp.rect.angle_rad, 0.5 * grasp.rect.length_px
    k = frame.intrinsics
    for t in np.linspace(-half, half, 80):
        u, v = int(round(x + t * math.cos(a))), int(round(y + t * math.sin(a)))
        z = frame.depth_m[v, u]
        if labels[v, u] in (0, held) or not z > 0:
            continue
        point = np.array([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z])
        assert support.height_m(point) < tips_m, (labels[v, u], t)
