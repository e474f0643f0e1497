"""The pile scenario (a heap in the tote, clutter removal's stop rules, picks per hour) and the
depth sensors of ``--sensor`` (resolution, noise growing with depth, dropouts)."""

import json
import math
import os
import subprocess
import sys
from dataclasses import replace

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

# The simulator is the sim extra: a core install skips these tests.
pytest.importorskip("mujoco")
pytest.importorskip("trimesh")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from scipy import ndimage  # noqa: E402

from skelgrasp.sim.benchmark import (  # noqa: E402
    BenchmarkConfig,
    RoundJob,
    ScenarioPlan,
    run_round,
)
from skelgrasp.sim.camera import Camera  # noqa: E402
from skelgrasp.sim.episode import world_grasp_pose  # noqa: E402
from skelgrasp.sim.gripper import GripperDriver  # noqa: E402
from skelgrasp.sim.objects import load_object_set, package_object  # noqa: E402
from skelgrasp.sim.packages import PACKAGES  # noqa: E402
from skelgrasp.sim.report import config_record, write_report  # noqa: E402
from skelgrasp.sim.scenes import place  # noqa: E402
from skelgrasp.sim.sensors import DEFAULT_SENSOR, SENSOR_NAMES, SENSORS  # noqa: E402
from skelgrasp.sim.world import (  # noqa: E402
    TOTE_TIP_HEIGHT_M,
    CellLayout,
    build_world,
    cell_gripper,
)
from skelgrasp.transforms import yaw_quaternion  # noqa: E402
from skelgrasp.types import WSG50, GripperSpec  # noqa: E402

PILE = ("061_foam_brick", "077_rubiks_cube", "flat_carton", "glasses_case",
        "010_potted_meat_can", "card_box")
"""Six objects of the pile set: YCB objects and packages, each easy to take from above."""
CONFIG = BenchmarkConfig(plans=(ScenarioPlan("pile", 1, len(PILE)),), object_set="pile",
                         camera_tilt_deg=25.0)


class TopDownTruth:
    """An oracle-like planner: from the true segmentation and exact depth, the highest object
    that the gripper can reach. It takes what of the object lies within 2.5 cm of its top
    across the narrow side of that band (or the other side, if the first does not fit); the
    fingertips go down to just above whatever lies under the pads, the palm clear of
    everything (the bin's walls too)."""

    BAND_M = 0.025

    def __init__(self, layout: CellLayout, gripper: GripperSpec = WSG50) -> None:
        self.layout = layout
        self.gripper = gripper

    def from_truth(self, frame, camera):
        z = frame.clean_depth_m.astype(float)
        v, u = np.nonzero(z > 0)
        rays = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy,
                         np.ones(len(u))], axis=1) * z[v, u, None]
        points = rays @ self.layout.R_world_camera.T + self.layout.T_world_camera[:3, 3]
        labels = frame.segmentation[v, u]
        tops = {k: points[labels == k, 2].max() for k in np.unique(labels[labels >= 0])}
        for target in sorted(tops, key=tops.get, reverse=True):
            band = points[(labels == target) & (points[:, 2] > tops[target] - self.BAND_M), :2]
            centre = band.mean(axis=0)
            _, axes = np.linalg.eigh(np.cov((band - centre).T))
            for closing in axes.T:  # the narrow side first
                pose = self._grasp(points, band, centre, tops[target], closing)
                if pose is not None:
                    return pose
        return None

    def _grasp(self, points, band, centre, top_z, closing):
        """The grasp across ``closing`` at ``centre``, or None if it does not fit."""
        width = np.ptp(band @ closing)
        g = self.gripper
        if width > g.max_opening_m - 0.01:
            return None
        opening = min(width + 0.03, g.max_opening_m)
        rel = points[:, :2] - centre
        along, side = rel @ closing, rel @ np.array([-closing[1], closing[0]])
        pads = ((np.abs(np.abs(along) - opening / 2 - g.pad_thickness_m / 2) < 0.012)
                & (np.abs(side) < g.finger_thickness_m / 2 + 0.005))
        depth = min(top_z - (points[pads, 2].max() if pads.any() else 0.0) - 0.006, 0.03)
        palm = (np.abs(along) < g.palm_length_m / 2 + 0.01) & (
            np.abs(side) < g.palm_width_m / 2 + 0.01)
        if depth < 0.012 or points[palm, 2].max() > top_z - depth + g.finger_length_m - 0.01:
            return None
        pose = world_grasp_pose(np.array([*centre, top_z]), math.atan2(closing[1], closing[0]),
                                opening, self.layout.T_world_camera, width)
        return replace(pose, finger_depth_m=depth)


def never(depth, rgb, camera):
    return None


def _pile_world(seed: int):
    objects = load_object_set("pile", names=PILE).objects
    world = build_world(objects, layout=CellLayout(camera_tilt_deg=25.0), pick_bin=True)
    placed = place(GripperDriver(world), "pile", np.random.default_rng(seed))
    return world, placed


def test_the_pile_rests_in_the_tote_its_objects_on_and_against_each_other():
    # A heap, over three seeds: when written, seeds 0 to 9 placed all 6 objects, settled,
    # with 2 to 5 of them touching another (14 of the 18 placed here).
    placed_count = touching_count = 0
    for seed in (1, 2, 3):
        world, placed = _pile_world(seed)
        assert len(placed) >= 5
        half = world.layout.pick_bin_inner_half_m
        touching = set()
        m, d = world.model, world.data
        for k in range(d.ncon):
            a, b = (world.body_object.get(m.geom_bodyid[g]) for g in (d.contact[k].geom1,
                                                                       d.contact[k].geom2))
            if a is not None and b is not None:
                touching |= {a, b}
        for i in placed:
            pos, _ = world.object_pose(i)
            assert abs(pos[0]) < half and abs(pos[1]) < half, world.objects[i].name
            assert world.object_speed(i) < 0.01  # settled before the first frame
        placed_count += len(placed)
        touching_count += len(touching & set(placed))
    assert touching_count >= placed_count // 2


def test_a_planner_that_never_finds_a_grasp_stops_after_three_frames():
    # no_grasp ends a bin round at once; in the pile it is a failed attempt.
    result = run_round(RoundJob("pile", "never", 0, 5, PILE), CONFIG, planner=never)
    assert [a.outcome for a in result.attempts] == ["no_grasp"] * 3
    assert result.end == "failures"
    assert all(a.motion_s == 0.0 for a in result.attempts)


def test_an_oracle_like_planner_takes_the_pile_and_picks_per_hour_is_reported(tmp_path):
    # Fingers longer than the bin is deep, so that the palm clears its walls. An object that
    # came to rest against a wall along its long side is out of a top-down grasp's reach, so
    # a rate over three seeds, not one pile: when written, seeds 0 to 9 took 41 of 60 objects
    # (15 of these 18; seed 2 emptied the tote), and every round ended by its rules.
    gripper = replace(WSG50, finger_length_m=0.17)
    planner = TopDownTruth(CellLayout(camera_tilt_deg=25.0), gripper)
    config = replace(CONFIG, gripper=gripper)
    results = [run_round(RoundJob("pile", "truth", 0, seed, PILE), config, planner=planner)
               for seed in (0, 1, 2)]
    for result in results:
        outcomes = [(a.outcome, a.object, a.detail) for a in result.attempts]
        assert len(result.objects) >= 5 and set(result.cleared) <= set(result.objects)
        failures = 0
        for attempt in result.attempts:  # never 3 failures in a row on the way
            assert failures < 3, outcomes
            failures = 0 if attempt.outcome == "success" else failures + 1
        # The pile's stop rules: an empty tote (what fell out of view too), or 3 failures
        # in a row.
        assert result.end in ("cleared", "failures"), outcomes
        assert failures == 3 if result.end == "failures" else failures < 3, outcomes
        if sorted(result.cleared) == sorted(result.objects):
            assert result.end == "cleared", outcomes
    objects = sum(len(r.objects) for r in results)
    assert sum(len(r.cleared) for r in results) >= objects // 2
    write_report(tmp_path, config_record(CONFIG, 1, (), 1.0), results)
    stats = json.loads((tmp_path / "results.json").read_text())["scenarios"]["pile"][
        "strategies"]["truth"]
    attempts = [a for r in results for a in r.attempts]
    successes = sum(a.outcome == "success" for a in attempts)
    assert stats["successes"] == successes
    # An attempt takes 10 - 20 s of arm motion: a few hundred picks an hour.
    assert 100 < stats["picks_per_hour"] < 600
    assert stats["picks_per_hour"] == pytest.approx(
        3600 * successes / sum(a.motion_s for a in attempts), rel=1e-3)


# ------------------------------------------------------------------------------- sensors


def _plane_spread_m(sensor, height_m: float) -> float:
    """The spread (std, m) of the measured depth of the bare table seen straight down from
    ``height_m``, in the image's central quarter."""
    world = build_world([], camera=sensor.camera, layout=CellLayout(camera_height_m=height_m))
    camera = Camera(world, sensor=sensor)
    try:
        frame = camera.capture(np.random.default_rng(0))
    finally:
        camera.close()
    assert frame.depth_m.shape == (sensor.camera.height, sensor.camera.width)
    h, w = frame.depth_m.shape
    centre = (slice(h // 4, 3 * h // 4), slice(w // 4, 3 * w // 4))
    measured, exact = frame.depth_m[centre], frame.clean_depth_m[centre]
    assert np.allclose(exact, height_m, atol=1e-4)
    valid = measured > 0
    assert valid.mean() > 0.95
    return float(np.std((measured - exact)[valid]))


@pytest.mark.parametrize("name", SENSOR_NAMES)
def test_each_sensor_has_its_resolution_and_noise_growing_with_depth(name):
    sensor = SENSORS[name]
    near, far = _plane_spread_m(sensor, 0.6), _plane_spread_m(sensor, 1.0)
    assert far > 1.3 * near > 0
    sigma = sensor.noise.axial_sigma_m(np.array([0.6, 1.0]))
    # The measured spread is the model's (quantisation adds to the primesense's).
    assert near == pytest.approx(sigma[0], rel=0.6) and far == pytest.approx(sigma[1], rel=0.6)


def _package_frame(sensor):
    """A matte box, a black case and a shiny blister pack lying flat on the table, seen from
    0.8 m straight down."""
    names = ("flat_carton", "glasses_case", "blister_pack")
    world = build_world([package_object(n) for n in names], camera=sensor.camera)
    for i, x in enumerate((-0.15, 0.0, 0.15)):
        world.set_object_pose(i, np.array([x, 0.0, PACKAGES[names[i]].size_m[2] / 2]),
                              yaw_quaternion(math.pi / 2))
    GripperDriver(world).step(0.2)
    camera = Camera(world, sensor=sensor)
    try:
        return camera.capture(np.random.default_rng(1))
    finally:
        camera.close()


@pytest.mark.parametrize("name", SENSOR_NAMES)
def test_each_sensor_loses_depth_at_edges_and_on_dark_and_shiny_surfaces(name):
    frame = _package_frame(SENSORS[name])
    lost = frame.depth_m == 0
    exact = frame.clean_depth_m
    # Within 3 px of a depth step of more than 1 cm, against the flat surfaces 6 px from one.
    steps = ndimage.maximum_filter(exact, 3) - ndimage.minimum_filter(exact, 3) > 0.01
    edges = ndimage.binary_dilation(steps, iterations=3)
    flat = ~ndimage.binary_dilation(steps, iterations=6) & (frame.segmentation != 1) & (
        frame.segmentation != 2)
    assert lost[edges].mean() > 0.15
    assert lost[edges].mean() > 10 * lost[flat].mean()
    for index in (1, 2):  # the black case, the blister's foil
        inside = ndimage.binary_erosion(frame.segmentation == index, iterations=6)
        assert inside.sum() > 200
        assert lost[inside].mean() > 0.4
    matte = ndimage.binary_erosion(frame.segmentation == 0, iterations=6)
    assert lost[matte].mean() < 0.02


def test_without_a_sensor_the_noise_is_the_kinect_model_alone():
    frame = _package_frame(DEFAULT_SENSOR)
    for index in (1, 2):  # dark and shiny surfaces keep their depth
        inside = ndimage.binary_erosion(frame.segmentation == index, iterations=6)
        assert (frame.depth_m[inside] == 0).mean() < 0.02


def test_the_command_line_runs_a_pile_under_a_sensor(tmp_path):
    env = dict(os.environ, MUJOCO_GL="egl")
    done = subprocess.run([sys.executable, "-m", "skelgrasp.sim", "--scenario", "pile",
                           "--objects", "2", "--sensor", "d435", "--strategy", "centroid",
                           "--workers", "1", "--out", "out"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "sensor d435" in done.stdout.splitlines()[0]
    document = json.loads((tmp_path / "out" / "results.json").read_text())
    assert document["config"]["sensor"] == "d435"
    assert document["config"]["object_set"] == "pile"
    assert (document["config"]["camera"]["width"], document["config"]["camera"]["height"]) == (
        848, 480)
    stats = document["scenarios"]["pile"]["strategies"]["centroid"]
    assert stats["picks_per_hour"] >= 0 and "no_grasp" in stats["failures"]


def _touches_the_walls(gripper: GripperSpec, tcp: np.ndarray, opening_m: float) -> bool:
    world = build_world([], gripper, pick_bin=True)
    world.set_gripper(tcp, opening_m)
    mujoco.mj_forward(world.model, world.data)
    walls = world.model.body("pick_bin").id
    return any(other == walls for _, other, _ in world.contacts_with(world.gripper_bodies))


@pytest.mark.parametrize("scenario", ["bin", "pile"])
def test_over_the_tote_the_palm_clears_the_walls_where_the_wsg50s_comes_down_on_one(scenario):
    # Jaws closing towards a wall on an object 6 cm from it, the tips low enough to hold an
    # object on the floor: the palm, 15 cm along the closing axis, reaches past the wall.
    inside = CellLayout().pick_bin_inner_half_m
    tcp = np.array([inside - 0.06, 0.0, TOTE_TIP_HEIGHT_M + 0.005, 0.0])
    tote = cell_gripper([scenario])
    assert tote.palm_length_m / 2 > 0.06 + 0.01  # the palm does reach over the wall
    assert not _touches_the_walls(tote, tcp, 0.07)
    assert _touches_the_walls(WSG50, tcp, 0.07)
    # Only the fingers' length differs from the WSG-50's.
    assert replace(tote, finger_length_m=WSG50.finger_length_m) == WSG50


def test_the_table_cell_keeps_the_wsg50_and_a_run_over_the_tote_takes_its_gripper():
    from skelgrasp.cli import build_parser
    from skelgrasp.sim.cli import config_from_args

    assert cell_gripper(["isolated", "clutter"]) == WSG50
    assert BenchmarkConfig().gripper_spec == WSG50
    assert CONFIG.gripper_spec == cell_gripper(["pile"])
    # A copy with other plans runs their cell's gripper, not the one it was copied from.
    assert replace(CONFIG, plans=BenchmarkConfig().plans).gripper_spec == WSG50
    assert replace(BenchmarkConfig(), plans=CONFIG.plans).gripper_spec == cell_gripper(["pile"])

    def gripper(*argv):
        return config_from_args(build_parser().parse_args(["sim", *argv])).gripper_spec

    assert gripper("--protocol", "paper") == WSG50
    # A setting changes the cell's gripper, not the WSG-50's.
    assert gripper("--scenario", "pile", "--set", "gripper.max_opening_m=0.09") == replace(
        cell_gripper(["pile"]), max_opening_m=0.09)
    assert gripper("--scenario", "bin", "--set", "gripper.finger_length_m=0.06") == WSG50
