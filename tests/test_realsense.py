"""RealSense input: synthetic recordings written through librealsense's own software device
and recorder, played back by ``skelgrasp live --realsense --playback``; every error path."""

import io
import json
import math
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers.optional import require

require("pyrealsense2", "needs the realsense extra (pip install 'skelgrasp[realsense]') and "
                        "Debian's libusb-1.0-0 (make test installs it as root)")

from helpers.foreground import as_in_a_terminal  # noqa: E402

from skelgrasp.cli import main  # noqa: E402
from skelgrasp.errors import InputError  # noqa: E402
from skelgrasp.io import read_frame, write_frame  # noqa: E402
from skelgrasp.outputs.rate import RateLine  # noqa: E402
from skelgrasp.samples import sample_frames  # noqa: E402
from skelgrasp.sensors.realsense import RealSense, depth_units_per_metre, write_recording  # noqa: E402
from skelgrasp.synthetic import box_scene  # noqa: E402


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def without_timings(line):
    record = json.loads(line)
    record.pop("timings_ms")
    return record


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """The sample frames and a rendered box (12 x 6 x 6 cm at 30 degrees, 80 cm below)."""
    scene = box_scene()
    box = write_frame(tmp_path_factory.mktemp("frames") / "box", scene.depth,
                      scene.intrinsics, scene.rgb)
    return [*sample_frames(), box]


@pytest.fixture(scope="module")
def recording(folders, tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "frames.db3"
    assert write_recording(path, [read_frame(f) for f in folders]) == len(folders)
    return path


def no_camera():
    import pyrealsense2 as rs

    return len(rs.context().query_devices()) == 0


def test_playback_gives_back_every_frame_bit_for_bit(folders, recording):
    with RealSense(playback=recording) as camera:
        shots = list(camera.frames())
    assert [s.number for s in shots] == list(range(len(folders)))
    for shot, folder in zip(shots, folders, strict=True):
        want = read_frame(folder)
        assert shot.frame.source == f"{recording}#{shot.number}"
        assert shot.frame.intrinsics == want.intrinsics  # from the recording's stream
        assert shot.frame.depth_m.dtype == np.float32
        np.testing.assert_array_equal(shot.frame.depth_m, want.depth_m)
        # Colour aligned to depth is the colour itself (one camera), wherever there is depth.
        seen = want.depth_m > 0
        np.testing.assert_array_equal(shot.frame.rgb[seen], want.rgb[seen])


def test_a_longer_playback_drops_no_frame_and_pairs_each_with_its_colour(folders, tmp_path):
    frames = [read_frame(f) for f in folders]
    path = tmp_path / "long.db3"
    write_recording(path, (frames[i % len(frames)] for i in range(40)))
    with RealSense(playback=path) as camera:
        shots = list(camera.frames())
    assert [s.number for s in shots] == list(range(40))
    for shot in shots:
        want = frames[shot.number % len(frames)]
        np.testing.assert_array_equal(shot.frame.depth_m, want.depth_m)
        seen = want.depth_m > 0
        np.testing.assert_array_equal(shot.frame.rgb[seen], want.rgb[seen])


def test_live_playback_prints_the_grasps_detect_prints(folders, recording, capsys):
    code, out, live_err = run(["live", "--realsense", "--playback", recording], capsys)
    assert code == 0, live_err
    live = [without_timings(line) for line in out.splitlines()]
    code, out, err = run(["detect", *folders], capsys)
    assert code == 0, err
    detect = [without_timings(line) for line in out.splitlines()]
    assert [r.pop("frame") for r in live] == [f"{recording}#{i}" for i in range(len(folders))]
    for record in detect:
        record.pop("frame")
    assert live == detect
    # The rendered box is closed across its 6 cm side, on its top 74 cm from the camera.
    grasp = live[-1]["grasp"]
    assert grasp["object_width_m"] == pytest.approx(0.06, abs=0.005)
    assert grasp["position_m"][2] == pytest.approx(0.74, abs=0.005)
    closing = grasp["angle_rad"] - math.radians(30 + 90)
    assert abs(math.remainder(closing, math.pi)) < math.radians(5)
    assert live_err.splitlines()[-1].startswith(
        f"skelgrasp: live: done: {len(folders)} frames in ")


def test_live_with_a_camera_pose_equals_detect_with_it(folders, recording, tmp_path, capsys):
    pose = tmp_path / "cam.txt"
    pose.write_text("0.5 0.0 1.0 1.0 0.0 0.0 0.0\n")  # 1 m above the base, looking down
    code, out, err = run(["live", "--realsense", "--playback", recording,
                          "--camera-pose", pose], capsys)
    assert code == 0, err
    live = [without_timings(line) for line in out.splitlines()]
    code, out, err = run(["detect", *folders, "--camera-pose", pose], capsys)
    assert code == 0, err
    detect = [without_timings(line) for line in out.splitlines()]
    for record in (*live, *detect):
        record.pop("frame")
    assert live == detect
    grasp = live[-1]["grasp"]
    # Flipped about x and lifted 1 m: the box's top, 0.74 m from the camera, is 0.26 m up.
    assert grasp["position_base_m"][2] == pytest.approx(1.0 - grasp["position_m"][2])


def test_live_max_frames_out_file_and_overlays(recording, tmp_path, capsys):
    out_file = tmp_path / "live.jsonl"
    code, out, err = run(["live", "--realsense", "--playback", recording, "--max-frames", 2,
                          "--out", out_file, "--overlay", tmp_path / "ov"], capsys)
    assert code == 0, err
    assert out == ""
    lines = out_file.read_text().splitlines()
    assert [json.loads(line)["frame"] for line in lines] == [f"{recording}#0",
                                                             f"{recording}#1"]
    # Named as detect names frames of one stem: in order, the first bare.
    assert sorted(p.name for p in (tmp_path / "ov").iterdir()) == ["frames.png",
                                                                   "frames_2.png"]


def test_a_depth_unit_of_a_tenth_of_a_millimetre(folders, tmp_path):
    """The recording's own depth unit is used, here a D400's 0.1 mm (units per metre 10000)."""
    frame = read_frame(folders[0])
    path = tmp_path / "fine.db3"
    write_recording(path, [frame], depth_unit_m=0.0001)
    with RealSense(playback=path) as camera:
        (shot,) = list(camera.frames())
    np.testing.assert_allclose(shot.frame.depth_m, frame.depth_m, atol=5e-5)
    assert depth_units_per_metre(np.float32(0.0001)) == 10000.0
    assert depth_units_per_metre(np.float32(0.001)) == 1000.0
    assert depth_units_per_metre(1 / 1234.5) == pytest.approx(1234.5)


def test_ctrl_c_ends_the_run_cleanly(folders, tmp_path):
    long = tmp_path / "long.db3"
    write_recording(long, [read_frame(folders[0])] * 300)
    out_file = tmp_path / "live.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "skelgrasp.cli", "live", "--realsense",
                             "--playback", str(long), "--out", str(out_file)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"},
                            preexec_fn=as_in_a_terminal)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (
                out_file.exists() and out_file.read_text().count("\n") >= 3):
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=20)
        err = proc.stderr.read()
    finally:
        proc.kill()
    assert code == 130, err
    assert "Traceback" not in err
    assert err.splitlines()[-1].startswith("skelgrasp: live: interrupted: ")
    lines = out_file.read_text().splitlines()
    assert 3 <= len(lines) < 300
    assert all(json.loads(line)["grasp"] is not None for line in lines)  # every line whole
    assert out_file.read_text().endswith("\n")


@pytest.mark.parametrize("what, make, message", [
    ("missing", lambda p: None, "RealSense recording .* does not exist"),
    ("folder", lambda p: p.mkdir(), "RealSense recording .* is a folder"),
    ("garbage", lambda p: p.write_bytes(b"not a recording" * 50),
     "cannot open RealSense recording .*file is not a database"),
    ("empty", lambda p: p.write_bytes(b""), "cannot open RealSense recording"),
])
def test_an_unreadable_recording_is_one_line_and_exit_2(what, make, message, tmp_path, capsys):
    path = tmp_path / "rec.db3"
    make(path)
    code, out, err = run(["live", "--realsense", "--playback", path], capsys)
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1
    assert err.startswith("skelgrasp: error: ")
    assert re.search(message, err), err


@pytest.mark.skipif(not no_camera(), reason="a RealSense camera is connected")
def test_no_camera_is_one_line_and_exit_2(capsys):
    code, out, err = run(["live", "--realsense"], capsys)
    assert code == 2 and out == ""
    assert err.startswith("skelgrasp: error: no RealSense camera found")
    assert len(err.splitlines()) == 1
    code, _, err = run(["live", "--realsense", "--serial", "123456789012"], capsys)
    assert code == 2 and "no RealSense camera" in err
    with pytest.raises(InputError, match="no RealSense camera"):
        RealSense(serial="123456789012")


def test_record_and_playback_exclude_each_other(recording, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["live", "--realsense", "--playback", str(recording), "--record",
              str(tmp_path / "x.db3")])
    assert exc.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
    with pytest.raises(InputError, match="exclude each other"):
        RealSense(playback=recording, record=tmp_path / "x.db3")


def test_live_needs_a_camera_and_a_positive_frame_count(recording, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["live"])
    assert exc.value.code == 2
    assert "--realsense" in capsys.readouterr().err
    code, _, err = run(["live", "--realsense", "--playback", recording, "--max-frames", 0],
                       capsys)
    assert code == 2 and "--max-frames must be at least 1" in err


def test_write_recording_refuses_what_it_cannot_store(folders, tmp_path):
    frame = read_frame(folders[0])
    with pytest.raises(InputError, match="no frames"):
        write_recording(tmp_path / "a.db3", [])
    far = type(frame)(depth_m=frame.depth_m * 100, intrinsics=frame.intrinsics, rgb=None,
                      source="far")
    with pytest.raises(InputError, match="does not fit 16-bit units"):
        write_recording(tmp_path / "b.db3", [far])
    other = read_frame(folders[0])
    other = type(frame)(depth_m=other.depth_m[:, :320], rgb=None, source="half",
                        intrinsics=type(frame.intrinsics)(width=320, height=480, fx=525.0,
                                                          fy=525.0, cx=159.5, cy=239.5))
    with pytest.raises(InputError, match="other intrinsics"):
        write_recording(tmp_path / "c.db3", [frame, other])


def test_rate_line():
    now = [0.0]
    stream = io.StringIO()
    rate = RateLine("skelgrasp: live", stream=stream, clock=lambda: now[0])
    for ms in (10.0, 30.0, 20.0):
        now[0] += 0.25
        rate.tick(ms)
    assert stream.getvalue() == ""
    now[0] += 0.25
    rate.tick(40.0)  # one second: 4 frames
    assert stream.getvalue() == "skelgrasp: live: 4 frames, 4.0 frames/s, detection 25.0 ms\n"
    now[0] += 1.0
    rate.finish("interrupted")
    assert stream.getvalue().splitlines()[-1] == (
        "skelgrasp: live: interrupted: 4 frames in 2.0 s, 2.0 frames/s")
