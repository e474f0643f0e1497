"""The command line: output contract, overlays, repeat, demo, and every error path (exit 2)."""

import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from helpers.render import (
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

from skelgrasp import WSG50, DetectorConfig
from skelgrasp.cli import main, sample_frames
from skelgrasp.io import write_frame, write_intrinsics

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
    assert "compiled loops" not in out  # the test process runs the NumPy code


def test_the_demo_says_when_its_first_frame_loaded_the_compiled_loops(tmp_path):
    pytest.importorskip("numba")
    result = subprocess.run([sys.executable, "-m", "skelgrasp.cli", "demo", "--out",
                             str(tmp_path)], capture_output=True, text=True, check=False,
                            env={**os.environ, "SKELGRASP_COMPILED": "1"})
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[3] == ("(the first frame's time includes loading the compiled loops, once "
                        "a process)")
    assert lines[4].startswith("overlays and detections.jsonl written to ")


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
    from skelgrasp import cli

    frames = [cli.FrameSource(label=str(p), folder=p) for p in sample_frames()]
    out = tmp_path / "out.jsonl"
    seen = []

    def swallowed(source, frame, detection, record):
        # As if the KeyboardInterrupt had been lost in a library's callback: only the flag.
        seen.append(source.label)
        cli._INTERRUPTED.set()

    try:
        with pytest.raises(KeyboardInterrupt):
            for _ in cli.run_detect(frames, "skeleton", DetectorConfig(), WSG50, out, None, 1,
                                    on_result=swallowed):
                pass
    finally:
        cli._INTERRUPTED.clear()
    assert seen == [frames[0].label]
    # The frame done before Ctrl-C keeps its line.
    assert [json.loads(line)["frame"] for line in out.read_text().splitlines()] == seen
    with pytest.raises(KeyboardInterrupt):
        cli._on_ctrl_c(signal.SIGINT, None)
    assert cli._INTERRUPTED.is_set()
    cli._INTERRUPTED.clear()
