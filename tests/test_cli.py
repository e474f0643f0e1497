"""The command line: output contract, overlays, repeat, demo, and every error path (exit 2)."""

import json
import math
import re
import signal
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from skelgrasp import WSG50, DetectorConfig
from skelgrasp.cli import main
from skelgrasp.io import write_frame, write_intrinsics
from skelgrasp.samples import sample_frames
from skelgrasp.synthetic import (
    PHOXI,
    Box,
    Cylinder,
    add_noise,
    box_scene,
    render,
    render_posed,
    tilted_camera,
    tote,
)

GRASP_KEYS = {"center_px", "angle_rad", "length_px", "width_px", "position_m",
              "orientation_xyzw", "opening_m"}


@pytest.fixture
def box_dir(tmp_path):
    scene = add_noise(box_scene(), 1)
    return write_frame(tmp_path / "box", scene.depth, scene.intrinsics, scene.rgb)


@pytest.fixture
def empty_dir(tmp_path):
    scene = render([])
    return write_frame(tmp_path / "empty", scene.depth, scene.intrinsics)


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_detect_writes_one_json_line_per_frame(box_dir, empty_dir, capsys):
    code, out, err = run(["detect", box_dir, empty_dir], capsys)
    assert code == 0, err
    lines = [json.loads(line) for line in out.splitlines()]
    assert [r["frame"] for r in lines] == [str(box_dir), str(empty_dir)]
    box, empty = lines
    assert box["strategy"] == "skeleton"
    assert GRASP_KEYS <= set(box["grasp"])
    assert -math.pi / 2 < box["grasp"]["angle_rad"] <= math.pi / 2
    assert box["valid"] >= 1 and box["candidates"] >= box["valid"]
    assert box["timings_ms"]["total"] > 0 and "boundary" in box["timings_ms"]
    assert empty["grasp"] is None and empty["reason"]


def test_a_frame_as_dex_net_stores_it_is_detected_as_it_is(tmp_path, capsys):
    # A PhoXi (GQ-CNN's calibration) 12 degrees off vertical over a tote holding a box and a
    # can: depth.npy H x W x 1 in metres and AutoLab's intrinsics.intr, nothing converted.
    camera = {"_fx": PHOXI.fx, "_fy": PHOXI.fy, "_cx": PHOXI.cx, "_cy": PHOXI.cy,
              "_width": PHOXI.width, "_height": PHOXI.height, "_skew": 0.0, "_K": 0,
              "_frame": "phoxi"}
    objects = [Box(x=-0.05, y=0.02, yaw=0.4, lx=0.08, ly=0.05, h=0.06),
               Cylinder(x=0.06, y=-0.03, radius=0.03, h=0.09)] + tote(0.17, 0.12)
    rotation, centre = tilted_camera(math.radians(12), 0.75)
    scene = render_posed(objects, rotation, centre, PHOXI, 0.75)
    folder = tmp_path / "phoxi"
    folder.mkdir()
    np.save(folder / "depth.npy", scene.depth.astype(np.float32)[..., None])
    (folder / "intrinsics.intr").write_text(json.dumps(camera))
    code, out, err = run(["detect", folder], capsys)
    assert code == 0, err
    grasp = json.loads(out)["grasp"]
    x, y = (int(round(v)) for v in grasp["center_px"])
    assert scene.labels[y, x] in (1, 2)  # the box or the can, not a wall


def test_top_k_lists_ranked_grasps_with_scores(box_dir, empty_dir, capsys):
    code, out, err = run(["detect", box_dir, empty_dir, "--top-k", "3"], capsys)
    assert code == 0, err
    box, empty = [json.loads(line) for line in out.splitlines()]
    grasps = box["grasps"]
    assert len(grasps) == 3 and grasps[0] == box["grasp"]
    assert all(GRASP_KEYS | {"score", "finger_depth_m"} <= set(g) for g in grasps)
    assert [g["score"] for g in grasps] == sorted((g["score"] for g in grasps), reverse=True)
    assert empty["grasps"] == [] and empty["grasp"] is None
    # Without --top-k: one grasp, listed too.
    code, out, _ = run(["detect", box_dir], capsys)
    record = json.loads(out)
    assert record["grasps"] == [record["grasp"]] == [grasps[0]]
    code, _, err = run(["detect", box_dir, "--top-k", "0"], capsys)
    assert code == 2 and "top_k must be an integer >= 1" in err and len(err.splitlines()) == 1


def test_out_overlay_repeat_strategy_and_config(box_dir, tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text('[detector]\nfill = "polygon"\n[gripper]\nmax_opening_m = 0.09\n')
    out_file = tmp_path / "out.jsonl"
    code, out, err = run(["detect", box_dir, "--strategy", "major_axis", "--config", config,
                          "--out", out_file, "--overlay", tmp_path / "ov", "--repeat", "3"],
                         capsys)
    assert code == 0, err
    assert out == ""
    record = json.loads(out_file.read_text())
    assert record["strategy"] == "major_axis"
    # The jaws pre-shape to the object plus 3 cm a side, within the configured stroke.
    grasp = record["grasp"]
    assert grasp["opening_m"] == pytest.approx(min(0.09, grasp["object_width_m"] + 0.06),
                                               rel=1e-3)
    picture = cv2.imread(str(tmp_path / "ov" / "box.png"))
    assert picture.shape == (960, 1280, 3)


def test_loose_files(box_dir, capsys):
    code, out, _ = run(["detect", "--depth", box_dir / "depth.png", "--intrinsics",
                        box_dir / "intrinsics.json", "--rgb", box_dir / "rgb.png"], capsys)
    assert code == 0
    assert json.loads(out)["grasp"] is not None


def test_open3d_intrinsics_and_npy_depth(tmp_path, capsys):
    scene = box_scene()
    folder = tmp_path / "o3d"
    folder.mkdir()
    np.save(folder / "depth.npy", scene.depth.astype(np.float32))
    k = scene.intrinsics
    (folder / "intrinsics.json").write_text(json.dumps({
        "width": k.width, "height": k.height,
        "intrinsic_matrix": [k.fx, 0, 0, 0, k.fy, 0, k.cx, k.cy, 1]}))
    code, out, _ = run(["detect", folder], capsys)
    assert code == 0 and json.loads(out)["grasp"] is not None


def test_same_frame_same_output(box_dir, capsys):
    first = json.loads(run(["detect", box_dir], capsys)[1])
    second = json.loads(run(["detect", box_dir], capsys)[1])
    assert first["grasp"] == second["grasp"]


def bad_frames(tmp_path):
    """One folder per documented input error, with a word its message must contain."""
    scene = box_scene()
    cases = {}

    def folder(name, message):
        path = tmp_path / name
        path.mkdir(parents=True)
        write_intrinsics(path / "intrinsics.json", scene.intrinsics)
        cases[name] = (path, message)
        return path

    folder("missing", "depth")
    cv2.imwrite(str(folder("eight_bit", "8-bit") / "depth.png"),
                np.full((480, 640), 80, np.uint8))
    cv2.imwrite(str(folder("colour", "channels") / "depth.png"),
                np.full((480, 640, 3), 800, np.uint16))
    np.save(folder("millimetres", "millimetres") / "depth.npy",
            np.full((480, 640), 800.0, np.float32))
    cv2.imwrite(str(folder("size", "480") / "depth.png"), np.full((240, 320), 800, np.uint16))
    cv2.imwrite(str(folder("all_missing", "no valid depth") / "depth.png"),
                np.zeros((480, 640), np.uint16))
    path = folder("bad_intrinsics", "intrinsics")
    cv2.imwrite(str(path / "depth.png"), np.full((480, 640), 800, np.uint16))
    (path / "intrinsics.json").write_text('{"width": 640, "height": 480, "fx": "wide"}')
    path = folder("no_intrinsics", "intrinsics")
    cv2.imwrite(str(path / "depth.png"), np.full((480, 640), 800, np.uint16))
    (path / "intrinsics.json").unlink()
    path = folder("unreadable", "depth")
    (path / "depth.png").write_bytes(b"not a png")
    return cases


@pytest.mark.parametrize("name", ["missing", "eight_bit", "colour", "millimetres", "size",
                                  "all_missing", "bad_intrinsics", "no_intrinsics",
                                  "unreadable"])
def test_unusable_input_exits_2_with_one_line_and_keeps_earlier_output(
        name, box_dir, tmp_path, capsys):
    bad, word = bad_frames(tmp_path / "bad")[name]
    out_file = tmp_path / "out.jsonl"
    code, _, err = run(["detect", box_dir, bad, "--out", out_file], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and word in err and "Traceback" not in err
    # The earlier frame's line was written and stays intact.
    assert json.loads(out_file.read_text())["frame"] == str(box_dir)


def test_first_frame_unusable_leaves_an_existing_out_file_untouched(tmp_path, capsys):
    out_file = tmp_path / "out.jsonl"
    out_file.write_text("earlier results\n")
    code, _, _ = run(["detect", tmp_path / "nowhere", "--out", out_file], capsys)
    assert code == 2 and out_file.read_text() == "earlier results\n"


@pytest.mark.parametrize("argv, word", [
    (["detect"], "no frames"),
    (["detect", "--depth", "d.png"], "no intrinsics"),
    (["detect", "x", "--repeat", "0"], "--repeat"),
    (["detect", "x", "--config", "none.toml"], "not found"),
    (["detect", "x", "--set", "radius_m=-1"], "radius_m"),
])
def test_bad_arguments_exit_2(argv, word, capsys):
    code, _, err = run(argv, capsys)
    assert code == 2 and word in err and "Traceback" not in err


def test_demo_on_the_embedded_samples(tmp_path, capsys):
    assert [p.name for p in sample_frames()] == ["clutter", "isolated", "nonconvex"]
    code, out, err = run(["demo", "--out", tmp_path], capsys)
    assert code == 0, err
    records = [json.loads(line) for line in (tmp_path / "detections.jsonl").read_text()
               .splitlines()]
    assert len(records) == 3 and all(r["grasp"] is not None for r in records)
    assert sorted(p.name for p in tmp_path.glob("*.png")) == [
        "clutter.png", "isolated.png", "nonconvex.png"]


def test_console_script_runs_as_a_process(box_dir):
    result = subprocess.run([sys.executable, "-m", "skelgrasp.cli", "detect", str(box_dir)],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0 and json.loads(result.stdout)["grasp"] is not None


# --------------------------------------------------------------------------- real inputs

REAL = Path(__file__).parent / "data" / "real"
SR300 = REAL / "arc-bin"
KINECT_PCD = REAL / "pcl" / "milk_cartoon_all_small_clorox.pcd"


def test_sr300_frame_with_its_depth_scale_and_matrix_intrinsics(capsys):
    code, out, err = run(["detect", "--depth", SR300 / "input-0.depth.png", "--intrinsics",
                          SR300 / "camera-0.intrinsics.txt", "--depth-scale", "10000"], capsys)
    assert code == 0, err
    record = json.loads(out)
    assert record["frame"] == str(SR300 / "input-0.depth.png") and record["reason"]


def test_sr300_frame_in_the_default_scale_exits_2_naming_10000(capsys):
    code, out, err = run(["detect", "--depth", SR300 / "background-0.depth.png",
                          "--intrinsics", SR300 / "camera-0.intrinsics.txt"], capsys)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "--depth-scale 10000" in err
    assert "background-0.depth.png" in err


def test_depth_scale_key_of_intrinsics_json_and_the_flag_wins(tmp_path, capsys):
    scene = box_scene()
    folder = write_frame(tmp_path / "f", scene.depth, scene.intrinsics)
    depth_units = np.rint(scene.depth * 10000).astype(np.uint16)
    cv2.imwrite(str(folder / "depth.png"), depth_units)
    data = json.loads((folder / "intrinsics.json").read_text())
    (folder / "intrinsics.json").write_text(json.dumps({**data, "depth_scale": 10000}))
    code, out, err = run(["detect", folder], capsys)
    assert code == 0 and json.loads(out)["grasp"] is not None, err
    code, _, err = run(["detect", folder, "--depth-scale", "1000"], capsys)
    assert code == 2 and "not 1000" in err


@pytest.mark.parametrize("scale", ["0", "-5", "nan"])
def test_bad_depth_scale_exits_2(box_dir, scale, capsys):
    code, _, err = run(["detect", box_dir, "--depth-scale", scale], capsys)
    assert code == 2 and "--depth-scale must be a positive number" in err


def test_cloud_frames(tmp_path, capsys):
    pytest.importorskip("pypcd4")
    code, out, err = run(["detect", "--cloud", KINECT_PCD, KINECT_PCD], capsys)
    assert code == 0, err
    records = [json.loads(line) for line in out.splitlines()]
    assert [r["frame"] for r in records] == [str(KINECT_PCD)] * 2
    assert records[0] == {**records[1], "timings_ms": records[0]["timings_ms"]}


def test_cloud_that_is_not_organised_exits_2(tmp_path, capsys):
    pytest.importorskip("pypcd4")
    from skelgrasp.io import write_cloud

    write_cloud(tmp_path / "u.pcd", np.random.default_rng(0).normal(1, 0.1, (100, 3)))
    code, _, err = run(["detect", "--cloud", tmp_path / "u.pcd"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "not organised" in err


def test_cloud_without_the_clouds_extra_says_what_to_install(tmp_path):
    # A fresh interpreter in which the two libraries cannot be imported, as in a core install.
    script = ("import sys; sys.modules['pypcd4'] = None; sys.modules['plyfile'] = None; "
              "from skelgrasp.cli import main; sys.exit(main(sys.argv[1:]))")
    result = subprocess.run([sys.executable, "-c", script, "detect", "--cloud",
                             str(KINECT_PCD)], capture_output=True, text=True, check=False)
    assert result.returncode == 2 and result.stdout == ""
    assert len(result.stderr.strip().splitlines()) == 1
    assert "pip install 'skelgrasp[clouds]'" in result.stderr


def test_colour_at_twice_the_resolution_is_scaled(box_dir, tmp_path, capsys):
    rgb = cv2.imread(str(box_dir / "rgb.png"))
    cv2.imwrite(str(tmp_path / "big.png"), cv2.resize(rgb, (1280, 960)))
    cv2.imwrite(str(tmp_path / "wide.png"), cv2.resize(rgb, (1280, 720)))
    code, out, err = run(["detect", "--depth", box_dir / "depth.png", "--intrinsics",
                          box_dir / "intrinsics.json", "--rgb", tmp_path / "big.png"], capsys)
    assert code == 0 and json.loads(out)["grasp"] is not None, err
    code, _, err = run(["detect", "--depth", box_dir / "depth.png", "--intrinsics",
                        box_dir / "intrinsics.json", "--rgb", tmp_path / "wide.png"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "1280 x 720" in err and "640 x 480" in err


def test_bad_frame_between_good_ones_is_reported_and_skipped(box_dir, empty_dir, tmp_path,
                                                               capsys):
    bad, _ = bad_frames(tmp_path / "bad")["eight_bit"]
    missing, _ = bad_frames(tmp_path / "bad2")["missing"]
    out_file = tmp_path / "out.jsonl"
    code, _, err = run(["detect", box_dir, bad, empty_dir, missing, "--out", out_file], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 2 and str(bad) in lines[0] and str(missing) in lines[1]
    records = [json.loads(line) for line in out_file.read_text().splitlines()]
    assert [r["frame"] for r in records] == [str(box_dir), str(empty_dir)]


def test_help_says_what_happens_to_a_bad_frame(capsys):
    with pytest.raises(SystemExit):
        main(["detect", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "is skipped" in text and "exit status is 2 at the end" in text
    assert "--depth-scale" in text and "--cloud" in text


def test_ctrl_c_ends_a_run_at_the_next_frame_even_where_it_was_swallowed(tmp_path):
    from skelgrasp import runner

    frames = [runner.FrameSource(label=str(p), folder=p) for p in sample_frames()]
    out = tmp_path / "out.jsonl"
    seen = []

    def swallowed(source, frame, detection, record):
        # As if the KeyboardInterrupt had been lost in a library's callback: only the flag.
        seen.append(source.label)
        runner.INTERRUPTED.set()

    try:
        with pytest.raises(KeyboardInterrupt):
            run = runner.DetectRun("skeleton", DetectorConfig(), WSG50, out)
            for _ in runner.run_detect(frames, run, on_result=swallowed):
                pass
    finally:
        runner.INTERRUPTED.clear()
    assert seen == [frames[0].label]
    # The frame done before Ctrl-C keeps its line.
    assert [json.loads(line)["frame"] for line in out.read_text().splitlines()] == seen
    with pytest.raises(KeyboardInterrupt):
        runner.on_ctrl_c(signal.SIGINT, None)
    assert runner.INTERRUPTED.is_set()
    runner.INTERRUPTED.clear()


# ---------------------------------------------------------------- a newcomer's first hour

REAL = Path(__file__).parent / "data" / "real"
TOTE = REAL / "arc-tote-dense"


def test_an_overlay_into_the_depths_folder_leaves_the_depth_byte_for_byte(box_dir, capsys):
    depth = box_dir / "depth.png"
    before = depth.read_bytes()
    code, out, err = run(["detect", "--depth", depth, "--intrinsics",
                          box_dir / "intrinsics.json", "--overlay", box_dir], capsys)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "is an input of this run" in err
    assert depth.read_bytes() == before


@pytest.mark.parametrize("name", ["depth.png", "intrinsics.json", "rgb.png"])
def test_out_over_an_input_exits_2_and_keeps_it(name, box_dir, capsys):
    target = box_dir / name
    before = target.read_bytes()
    code, out, err = run(["detect", box_dir, "--out", target], capsys)
    assert code == 2 and "--out" in err and "is an input of this run" in err
    assert len(err.strip().splitlines()) == 1
    assert target.read_bytes() == before


def test_a_second_run_keeps_the_first_runs_files(box_dir, tmp_path, capsys):
    out_file, overlays = tmp_path / "out.jsonl", tmp_path / "ov"
    argv = ["detect", box_dir, "--out", out_file, "--overlay", overlays]
    assert run(argv, capsys)[0] == 0
    first_lines, first_png = out_file.read_text(), (overlays / "box.png").read_bytes()
    code, _, err = run(argv, capsys)
    assert code == 0
    assert out_file.read_text() == first_lines
    assert (overlays / "box.png").read_bytes() == first_png
    second = json.loads((tmp_path / "out_2.jsonl").read_text())
    assert second["grasp"] == json.loads(first_lines)["grasp"]  # the same frame
    assert (overlays / "box_2.png").is_file()
    assert f"writing {tmp_path / 'out_2.jsonl'}" in err


@pytest.mark.parametrize("existing", [False, True])
def test_an_overlay_named_as_an_image_exits_2_and_writes_nothing(existing, box_dir, tmp_path,
                                                                 capsys):
    # --overlay takes a folder: a name like grasp.png would become a folder of that name,
    # and a file already there is neither overwritten nor turned into one.
    target = tmp_path / ("picture.png" if existing else "grasp.png")
    if existing:
        target.write_bytes(b"a user's picture")
    code, out, err = run(["detect", box_dir, "--overlay", target,
                          "--out", tmp_path / "out.jsonl"], capsys)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and f"--overlay {target}" in err
    assert ("is a file" if existing else "names an image") in err
    written = sorted(p.name for p in tmp_path.iterdir() if p != box_dir)
    assert written == (["picture.png"] if existing else [])
    if existing:
        assert target.read_bytes() == b"a user's picture"


def test_frames_with_one_name_get_an_overlay_each(box_dir, tmp_path, capsys):
    other = write_frame(tmp_path / "elsewhere" / "box", *_box_frame())
    code, _, err = run(["detect", box_dir, other, "--overlay", tmp_path / "ov"], capsys)
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "ov").iterdir()) == ["box.png", "box_2.png"]


def _box_frame():
    scene = box_scene()
    return scene.depth, scene.intrinsics, scene.rgb


def test_a_1_by_1_frame_exits_2_as_too_small(tmp_path, capsys):
    tiny = write_frame(tmp_path / "tiny", np.full((1, 1), 0.8, np.float32),
                       _camera(1, 1))
    code, out, err = run(["detect", tiny], capsys)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1
    assert "1 x 1 pixels, too small to hold an object" in err and str(tiny) in err


def test_the_smallest_frame_the_config_allows_is_detected(tmp_path, capsys):
    side = DetectorConfig().min_image_side_px
    assert side == 20  # stride 4 x (12 loop points / 4 a side + 2)
    small = write_frame(tmp_path / "small", np.full((side, side), 0.8, np.float32),
                        _camera(side, side))
    code, out, err = run(["detect", small], capsys)
    assert code == 0, err
    assert json.loads(out)["grasp"] is None
    narrow = write_frame(tmp_path / "narrow", np.full((side - 1, 64), 0.8, np.float32),
                         _camera(64, side - 1))
    assert run(["detect", narrow], capsys)[0] == 2


def _camera(width, height):
    from skelgrasp.types import CameraIntrinsics

    return CameraIntrinsics(width, height, 500.0, 500.0, (width - 1) / 2, (height - 1) / 2)


def test_a_frame_dir_after_cloud_is_named_in_one_line(box_dir, tmp_path, capsys):
    cloud = tmp_path / "x.pcd"
    cloud.write_text("")
    code, out, err = run(["detect", "--cloud", cloud, box_dir], capsys)
    assert code == 2 and out == ""
    assert err.strip() == (f"skelgrasp: error: --cloud {box_dir}: not a .pcd or .ply file; "
                           "--cloud takes every path after it, so name FRAME_DIRs before "
                           "--cloud")


def test_top_k_is_best_first_and_spread_over_objects_on_real_frames(capsys):
    frames = [(TOTE / "test-image.depth.png", TOTE / "test-camera-intrinsics.txt")]
    frames += [(REAL / "arc-bin" / f"input-{k}.depth.png",
                REAL / "arc-bin" / f"camera-{k}.intrinsics.txt") for k in (0, 1)]
    found = 0
    for depth, intrinsics in frames:
        code, out, err = run(["detect", "--depth", depth, "--intrinsics", intrinsics,
                              "--depth-scale", "10000", "--top-k", "5"], capsys)
        assert code == 0, err
        record = json.loads(out)
        scores = [g["score"] for g in record["grasps"]]
        assert scores == sorted(scores, reverse=True), depth
        assert record["grasp"] == (record["grasps"][0] if scores else None)
        found += len(scores)
    assert found >= 5


def test_best_first_takes_each_objects_best_before_a_second_on_any():
    from skelgrasp.grasps import best_first
    from skelgrasp.types import Grasp, GraspPose, GraspRect

    def grasp(index, score):
        rect = GraspRect((0.0, 0.0), 0.0, 10.0, 5.0)
        pose = GraspPose((0.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0), 0.05, 0.03)
        return Grasp(rect=rect, pose=pose, object_index=index, score=score)

    grasps = [grasp(0, 0.5), grasp(0, 0.9), grasp(1, 0.7), grasp(2, 0.2), grasp(1, 0.8)]
    picked = best_first(grasps, 3)
    assert [(g.object_index, g.score) for g in picked] == [(0, 0.9), (1, 0.8), (2, 0.2)]
    picked = best_first(grasps, 4)  # every object has one: the next best joins
    assert [(g.object_index, g.score) for g in picked] == [(0, 0.9), (1, 0.8), (1, 0.7),
                                                            (2, 0.2)]
    assert best_first(grasps, 1) == [grasps[1]] and best_first([], 3) == []


def test_the_json_rounds_to_a_tenth_of_a_millimetre(box_dir, tmp_path, capsys):
    pose = tmp_path / "pose.txt"
    pose.write_text("0.3 -0.2 0.9 0.2588190451 0 0 0.9659258263\n")
    code, out, err = run(["detect", box_dir, "--top-k", "2", "--camera-pose", pose], capsys)
    assert code == 0, err
    record = json.loads(out)
    digits = {"_m": 4, "angle_rad": 4, "score": 4, "_px": 2, "_xyzw": 6}

    def allowed(key):
        return next(d for suffix, d in digits.items() if key.endswith(suffix))

    checked = 0
    for grasp in record["grasps"]:
        for key, value in grasp.items():
            if isinstance(value, float | list) and key != "object_index":
                for v in value if isinstance(value, list) else [value]:
                    assert round(v, allowed(key)) == v, (key, v)
                    checked += 1
    support = record["support"]
    assert round(support["offset_m"], 4) == support["offset_m"]
    assert all(round(v, 6) == v for v in support["normal"])
    assert checked > 20
    # Short enough to read: no number spells out 17 digits.
    numbers = re.findall(r"-?\d+\.\d+", out)
    assert numbers and max(len(n.lstrip("-")) for n in numbers) <= 10


def test_every_command_has_a_description():
    from skelgrasp.cli import build_parser

    parser = build_parser()
    commands = next(a for a in parser._subparsers._group_actions
                    if hasattr(a, "choices") and a.choices)
    for name, sub in commands.choices.items():
        assert sub.description, f"skelgrasp {name} --help has no description"


def test_a_missing_workspace_mask_is_one_line(box_dir, tmp_path, capfd):
    code = main(["detect", str(box_dir), "--workspace", str(tmp_path / "mask.png")])
    _, err = capfd.readouterr()
    assert code == 2
    assert err.strip().splitlines() == [
        f"skelgrasp: error: workspace mask not found: {tmp_path / 'mask.png'}"]


def test_a_short_support_plane_says_what_it_needs_once(box_dir, capsys):
    code, _, err = run(["detect", box_dir, "--support-plane", "1,2"], capsys)
    assert code == 2 and err.count("4 numbers") == 1 and "got 2" in err


def test_a_misspelt_table_names_the_tables(box_dir, tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text("[detectr]\nradius_m = 0.02\n")
    code, _, err = run(["detect", box_dir, "--config", config], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "unknown table(s) [detectr]" in err and "[detector], [gripper]" in err
    assert "radius_m" not in err
