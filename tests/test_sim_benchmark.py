"""Rounds, determinism and the ``skelgrasp sim`` command line with its outputs."""

import json
import os
import subprocess
import sys
from dataclasses import replace

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

# The simulator is the sim extra: a core install skips these tests.
pytest.importorskip("mujoco")
pytest.importorskip("trimesh")

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from skelgrasp.sim.benchmark import (  # noqa: E402
    BenchmarkConfig,
    RoundJob,
    ScenarioPlan,
    plan_jobs,
    run_benchmark,
    run_round,
)
from skelgrasp.sim.episode import FAILURES  # noqa: E402
from skelgrasp.sim.report import summarise  # noqa: E402

EASY = ("061_foam_brick", "077_rubiks_cube", "013_apple")


def _outcomes(result):
    return [(a.outcome, a.object, a.grasp_xyz_m, a.closed_opening_m) for a in result.attempts]


def test_rounds_of_three_objects_clear_the_table_with_skeleton():
    # A rate over three scenes, not one scene's trajectory: when written, seeds 0 to 9 cleared
    # every object, 30 successes in 32 attempts (a grasp now and then meets a settled
    # neighbour or slips); a step that breaks the skeleton's grasps falls far below.
    results = [run_round(RoundJob("isolated", "skeleton", 0, seed, EASY), BenchmarkConfig())
               for seed in (1, 2, 3)]
    attempts = [a for r in results for a in r.attempts]
    cleared = sum(len(r.cleared) for r in results)
    successes = sum(a.outcome == "success" for a in attempts)
    assert cleared >= 8 and successes >= 0.7 * len(attempts), [_outcomes(r) for r in results]
    assert all(set(r.cleared) <= set(EASY) for r in results)
    assert all(a.latency_ms > 0 and a.sim_time_s > 2.0 for a in attempts)


def test_same_seed_same_round():
    job = RoundJob("clutter", "centroid", 0, 7, EASY)
    first, second = run_round(job, BenchmarkConfig()), run_round(job, BenchmarkConfig())
    assert _outcomes(first) == _outcomes(second)
    assert first.cleared == second.cleared


def test_every_strategy_meets_the_same_scenes():
    config = BenchmarkConfig(plans=(ScenarioPlan("clutter", 3, 4),))
    jobs = plan_jobs(config, ["a", "b", "c", "d", "e"])
    assert len(jobs) == 9
    for index in range(3):
        same = [j for j in jobs if j.index == index]
        assert {j.strategy for j in same} == set(config.strategies)
        assert len({(j.seed, j.objects) for j in same}) == 1
    assert len({j.seed for j in jobs}) == 3
    assert plan_jobs(replace(config, seed=1), ["a", "b", "c", "d", "e"]) != jobs


def test_numbers_do_not_depend_on_the_worker_count():
    config = BenchmarkConfig(plans=(ScenarioPlan("isolated", 2, 1),), strategies=("skeleton",))
    one, _ = run_benchmark(config, workers=1, progress=False)
    two, _ = run_benchmark(config, workers=2, progress=False)
    assert [_outcomes(r) for r in one] == [_outcomes(r) for r in two]


def test_a_peer_planner_plugs_in_without_touching_the_loop():
    calls = []

    def never(depth, rgb, camera):
        calls.append((depth.shape, rgb.shape, camera.width))
        return None

    config = BenchmarkConfig(plans=(ScenarioPlan("isolated", 1, 2),), strategies=("peer",))
    results, _ = run_benchmark(config, workers=1, planners={"peer": never}, progress=False)
    assert results[0].end == "no_grasp"
    assert calls == [((480, 640), (480, 640, 3), 640)]
    stats = summarise(results)["isolated"]["strategies"]["peer"]
    assert stats["attempts"] == 1 and stats["failures"]["no_grasp"] == 1


def _sim(*args, cwd):
    env = dict(os.environ, MUJOCO_GL="egl")
    return subprocess.run([sys.executable, "-m", "skelgrasp.sim", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def test_command_line_writes_every_output(tmp_path):
    done = _sim("--scenario", "isolated", "--rounds", "1", "--objects", "1", "--strategy",
                "skeleton,centroid", "--workers", "1", "--out", "out", "--save-frames",
                cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "out"
    document = json.loads((out / "results.json").read_text())
    assert document["config"]["seed"] == 0
    block = document["scenarios"]["isolated"]["strategies"]
    assert set(block) == {"skeleton", "centroid"}
    for stats in block.values():
        for key in ("attempts", "successes", "success_rate", "objects", "cleared",
                    "cleared_rate", "by_object", "failures", "latency_ms_median",
                    "invalid_rounds"):
            assert key in stats
        assert set(stats["failures"]) == set(FAILURES)
        assert set(stats["by_shape"]) == {"convex", "non_convex"}
        assert stats["objects"] == 1
        assert stats["success_rate"] == pytest.approx(stats["successes"] / stats["attempts"])
    rows = (out / "attempts.csv").read_text().strip().splitlines()
    assert len(rows) - 1 == sum(s["attempts"] for s in block.values())
    assert "paper" in (out / "summary.md").read_text()
    assert (out / "success_rate.png").stat().st_size > 0
    assert (out / "per_object.png").stat().st_size > 0
    frames = sorted((out / "frames" / "isolated" / "skeleton").iterdir())
    assert any(f.name.endswith("_overlay.png") for f in frames)
    assert any(f.name.endswith("_depth.png") for f in frames)


def test_command_line_bin_with_a_tilted_camera_records_the_camera(tmp_path):
    done = _sim("--scenario", "bin", "--objects", "2", "--strategy", "centroid", "--workers", "1",
                "--camera-tilt", "30", "--camera-height", "0.9", "--out", "out", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "camera tilt 30 deg, height 0.9 m" in done.stdout.splitlines()[0]
    document = json.loads((tmp_path / "out" / "results.json").read_text())
    assert document["config"]["camera_tilt_deg"] == 30.0
    assert document["config"]["camera_height_m"] == 0.9
    assert document["config"]["plans"] == [{"scenario": "bin", "rounds": 1, "objects": 2}]
    assert document["scenarios"]["bin"]["strategies"]["centroid"]["objects"] == 2
    assert "camera tilt 30 deg" in (tmp_path / "out" / "summary.md").read_text()
    rows = (tmp_path / "out" / "attempts.csv").read_text().splitlines()
    assert rows[0].endswith(",approach_tilt_deg")


def test_default_objects_per_scenario():
    from skelgrasp.sim.cli import DEFAULT_OBJECTS
    from skelgrasp.sim.scenes import SCENARIOS

    assert DEFAULT_OBJECTS == {"isolated": 8, "clutter": 10, "bin": 10, "pile": 20}
    assert SCENARIOS[:2] == ("isolated", "clutter")  # round seeds depend on the position


def test_a_directory_with_a_broken_mesh_runs_and_reports_it(tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    box = trimesh.creation.box((40.0, 60.0, 50.0))  # millimetres
    box.export(meshes / "box.stl")
    (meshes / "broken.obj").write_text("v 0 0 0\nv nan 1 0\nv 0 1 1\nf 1 2 3\n")
    done = _sim("--object-set", str(meshes), "--mesh-scale", "0.001", "--objects", "1",
                "--workers", "1", "--no-noise", "--out", "out", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "skipped broken" in done.stdout
    document = json.loads((tmp_path / "out" / "results.json").read_text())
    assert [s["name"] for s in document["config"]["skipped_meshes"]] == ["broken"]
    assert document["scenarios"]["isolated"]["strategies"]["skeleton"]["objects"] == 1


@pytest.mark.parametrize("args", [
    ["--object-set", "no_such_set"],
    ["--strategy", "skeleton,telepathy"],
    ["--strategy", "skeleton@fastest"],
    ["--rounds", "0"],
    ["--workers", "0"],
    ["--mesh-scale", "-1"],
    ["--camera-tilt", "75"],
    ["--camera-height", "0"],
    ["--camera-height", "3", "--camera-tilt", "5"],  # the tote would be in view
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args):
    done = _sim(*args, "--out", "out", cwd=tmp_path)
    assert done.returncode == 2
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "error" in lines[0]
    assert not (tmp_path / "out").exists()


def test_the_skelgrasp_command_runs_sim():
    from skelgrasp.cli import build_parser

    args = build_parser().parse_args(["sim", "--protocol", "paper", "--strategy", "centroid"])
    assert args.protocol == "paper" and args.strategy == "centroid"
    assert np.isfinite(args.seed)


def test_a_strategy_takes_a_preset_and_pickles_only_its_recipe():
    import pickle

    from skelgrasp.sim.planner import make_planner

    paper = make_planner("skeleton@paper")
    assert (paper.strategy, paper.preset) == ("skeleton", "paper")
    copy = pickle.loads(pickle.dumps(paper))
    assert (copy.strategy, copy.preset, copy.gripper) == ("skeleton", "paper", paper.gripper)
    assert make_planner("centroid").preset == "default"
    with pytest.raises(ValueError, match="unknown preset 'fast'"):
        make_planner("skeleton@fast")


def test_paper_and_default_run_side_by_side():
    config = BenchmarkConfig(plans=(ScenarioPlan("isolated", 1, 1),),
                             strategies=("skeleton", "skeleton@paper"))
    rounds, _ = run_benchmark(config, workers=1, progress=False)
    assert sorted(r.job.strategy for r in rounds) == ["skeleton", "skeleton@paper"]
    # The same scene for both, so the two are compared on equal terms.
    assert len({(r.job.seed, r.objects) for r in rounds}) == 1


def test_no_import_cycle_and_mujoco_gl_set_before_mujoco():
    # A fresh interpreter without MUJOCO_GL: importing the simulator's benchmark sets it
    # before MuJoCo loads, and does not pull in the report (which imports the benchmark).
    code = ("import os, sys; os.environ.pop('MUJOCO_GL', None); "
            "import skelgrasp.sim.benchmark, mujoco; "
            "print(os.environ['MUJOCO_GL'], 'skelgrasp.sim.report' in sys.modules)")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, check=True)
    assert done.stdout.split() == ["egl", "False"]


def _turned(pose, angle_rad, shift_m=(0.0, 0.0, 0.0)):
    """``pose`` with its closing axis turned by ``angle_rad`` about its approach, and moved."""
    from scipy.spatial.transform import Rotation

    from skelgrasp.types import GraspPose

    turn = Rotation.from_quat(pose.orientation_xyzw) * Rotation.from_rotvec([0, 0, angle_rad])
    return GraspPose(tuple(np.add(pose.position_m, shift_m)), tuple(turn.as_quat()),
                     pose.opening_m, pose.object_width_m)


def test_same_grasp_within_2_cm_and_20_degrees_either_way_round():
    import math

    from skelgrasp.sim.planner import same_grasp
    from skelgrasp.types import GraspPose

    pose = GraspPose((0.01, -0.02, 0.7), (0.0, 0.0, 0.0, 1.0), 0.08, 0.05)
    assert same_grasp(pose, _turned(pose, math.radians(19.5), (0.0199, 0.0, 0.0)))
    assert not same_grasp(pose, _turned(pose, 0.0, (0.0, 0.0201, 0.0)))
    assert not same_grasp(pose, _turned(pose, math.radians(20.5)))
    # The jaws are symmetric: a half turn is the same grasp.
    assert same_grasp(pose, _turned(pose, math.pi - math.radians(19.5)))


def test_a_detector_planner_told_a_grasp_failed_plans_another_object():
    from skelgrasp.sim.camera import Frame
    from skelgrasp.sim.planner import DetectorPlanner, same_grasp
    from skelgrasp.solids import Box
    from skelgrasp.synthetic import render

    scene = render([Box(x=-0.12, y=0.0, yaw=0.3, lx=0.10, ly=0.05, h=0.06),
                    Box(x=0.12, y=0.02, yaw=-0.4, lx=0.09, ly=0.05, h=0.05)])
    frame = Frame(scene.depth.astype(np.float32), scene.rgb, scene.labels - 1,
                  scene.depth.astype(np.float32))
    planner = DetectorPlanner("skeleton")
    first = planner(frame.depth_m, frame.rgb, scene.intrinsics)
    assert first is not None
    assert planner.plan(frame, scene.intrinsics, ()) == first  # nothing failed: the same
    again = planner.plan(frame, scene.intrinsics, (first,))
    assert again is not None and not same_grasp(again, first)
    # On the other box: its centre's side of the image.
    assert np.sign(again.position_m[0]) == -np.sign(first.position_m[0])
    assert planner(frame.depth_m, frame.rgb, scene.intrinsics) == first  # no memory kept


def test_the_round_tells_its_planner_each_grasp_that_closed_on_nothing():
    from skelgrasp.sim.episode import world_grasp_pose
    from skelgrasp.sim.world import CellLayout

    # Above every object of the bin: the jaws close on nothing, three times.
    pose = world_grasp_pose(np.array([0.0, 0.0, 0.30]), 0.0, 0.08, CellLayout().T_world_camera)

    class Remembers:
        def __init__(self):
            self.told = []

        def __call__(self, depth, rgb, camera):
            raise AssertionError("a retrying planner is asked through plan()")

        def plan(self, frame, camera, failed):
            self.told.append(tuple(failed))
            return pose

    planner = Remembers()
    config = BenchmarkConfig(plans=(ScenarioPlan("bin", 1, 3),), strategies=("remembers",))
    result = run_round(RoundJob("bin", "remembers", 0, 3, ("013_apple", "017_orange",
                                                            "077_rubiks_cube")),
                       config, planner=planner)
    assert [a.outcome for a in result.attempts] == ["empty_close"] * 3
    assert planner.told == [(), (pose,), (pose, pose)]
