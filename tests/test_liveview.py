"""The live view: a real Foxglove WebSocket server, read by a WebSocket client that decodes
every message (protobuf from the advertised schemas) and checks it against the detector."""

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers.optional import require

require("foxglove", "needs the view extra (pip install 'skelgrasp[view]')")
require("websockets", "needs the dev extra's websockets")
require("google.protobuf", "needs the dev extra's protobuf")

from helpers.foreground import as_in_a_terminal  # noqa: E402
from helpers.foxglove_client import FoxgloveClient  # noqa: E402

from skelgrasp.config import DetectorConfig  # noqa: E402
from skelgrasp.detector import GraspDetector  # noqa: E402
from skelgrasp.errors import InputError  # noqa: E402
from skelgrasp.io import Frame, read_frame, write_frame  # noqa: E402
from skelgrasp.outputs.liveview import SUBPROTOCOL, TOPICS, LiveView  # noqa: E402
from skelgrasp.outputs.records import detection_record  # noqa: E402
from skelgrasp.samples import sample_frames  # noqa: E402
from skelgrasp.synthetic import box_scene, render  # noqa: E402
from skelgrasp.types import WSG50, GripperSpec  # noqa: E402
from skelgrasp.viz import overlay  # noqa: E402

ALL = list(TOPICS.values())


@pytest.fixture(scope="module")
def box():
    scene = box_scene()
    frame = Frame(depth_m=scene.depth.astype(np.float32), intrinsics=scene.intrinsics,
                  rgb=scene.rgb, source="box")
    detection = GraspDetector(frame.intrinsics).detect(frame.depth_m, frame.rgb)
    assert detection.grasp is not None
    return frame, detection


def quat_to_matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def xyz(v):
    return np.array([v.x, v.y, v.z])


def xyzw(q):
    return np.array([q.x, q.y, q.z, q.w])


def check_scene(update, grasp, gripper, default_depth_m, frame_id="camera"):
    """The scene update holds one entity: two finger boxes placed as the grasp says, their
    tips at its finger depth (``default_depth_m`` for a grasp that states none)."""
    tip_depth_m = grasp.get("finger_depth_m") or default_depth_m
    assert tip_depth_m > 0
    assert [d.type for d in update.deletions] == [1]  # ALL: the last frame's grasp goes
    (entity,) = update.entities
    assert entity.id == "grasp" and entity.frame_id == frame_id
    position = np.array(grasp["position_m"])
    rotation = quat_to_matrix(grasp["orientation_xyzw"])
    closing, approach = rotation[:, 0], rotation[:, 2]
    centres = sorted((xyz(c.pose.position) for c in entity.cubes),
                     key=lambda c: float(c @ closing))
    assert len(centres) == 2
    # Inner faces opening_m apart, along the closing axis, on either side of the grasp point.
    inner_gap = float((centres[1] - centres[0]) @ closing) - gripper.pad_thickness_m
    assert inner_gap == pytest.approx(grasp["opening_m"], abs=1e-9)
    np.testing.assert_allclose((centres[0] + centres[1]) / 2,
                               position + approach * (tip_depth_m - gripper.finger_length_m / 2),
                               atol=1e-9)
    for cube in entity.cubes:
        np.testing.assert_allclose(xyzw(cube.pose.orientation), grasp["orientation_xyzw"],
                                   atol=1e-12)
        np.testing.assert_allclose(xyz(cube.size), [gripper.pad_thickness_m,
                                                    gripper.finger_thickness_m,
                                                    gripper.finger_length_m], atol=1e-12)
    # The fingertips lie tip_depth_m beyond the grasp point along the approach.
    for centre in centres:
        tip = centre + approach * gripper.finger_length_m / 2
        assert float((tip - position) @ approach) == pytest.approx(tip_depth_m, abs=1e-9)


def exact(grasp):
    """The grasp's pose as the JSON record names it, at full precision (the record rounds
    to 0.1 mm; the live view publishes what the detector found)."""
    pose = grasp.pose
    return {"position_m": list(pose.position_m), "orientation_xyzw": list(pose.orientation_xyzw),
            "opening_m": pose.opening_m, "finger_depth_m": pose.finger_depth_m}


def test_every_topic_decodes_to_what_the_detector_found(box):
    frame, detection = box
    record = detection_record("box", detection, detection.timings_ms)
    grasp = exact(detection.grasp)
    stamp_ns = 1_700_000_000_123_456_789
    with LiveView(port=0) as view, FoxgloveClient(view.url) as client:
        assert client.subprotocol == SUBPROTOCOL
        client.subscribe(ALL)
        time.sleep(0.2)  # the subscription reaches the server before the frame
        view.publish(frame, detection, stamp_ns=stamp_ns, timings=record["timings_ms"])
        got = client.receive_topics(set(ALL))
    assert {r.log_time_ns for r in got.values()} == {stamp_ns}

    pose = got[TOPICS["grasp"]].message
    assert pose.frame_id == "camera"
    assert (pose.timestamp.seconds, pose.timestamp.nanos) == (1_700_000_000, 123_456_789)
    assert list(xyz(pose.pose.position)) == grasp["position_m"]
    assert list(xyzw(pose.pose.orientation)) == grasp["orientation_xyzw"]

    check_scene(got[TOPICS["scene"]].message, grasp, WSG50,
                DetectorConfig().depth_threshold_m)

    depth = got[TOPICS["depth"]].message
    assert (depth.width, depth.height, depth.encoding) == (640, 480, "32FC1")
    np.testing.assert_array_equal(
        np.frombuffer(depth.data, np.float32).reshape(480, 640), frame.depth_m)

    picture = got[TOPICS["overlay"]].message
    assert (picture.width, picture.height, picture.encoding) == (1280, 960, "rgb8")
    np.testing.assert_array_equal(np.frombuffer(picture.data, np.uint8).reshape(960, 1280, 3),
                                  overlay(detection, frame.depth_m, frame.rgb))

    info = got[TOPICS["camera_info"]].message
    assert list(info.K) == list(frame.intrinsics.matrix.ravel())
    assert (info.width, info.height) == (640, 480)

    timings = got[TOPICS["timings"]].message
    assert timings["timings_ms"] == record["timings_ms"]
    assert timings["reason"] == detection.reason and timings["grasp"] is True


def test_a_late_subscriber_gets_the_latest_frame(box):
    frame, detection = box
    gripper = GripperSpec(max_opening_m=0.09, pad_thickness_m=0.01)
    config = DetectorConfig(depth_threshold_m=0.025)
    found = GraspDetector(frame.intrinsics, gripper, config).detect(frame.depth_m)
    grasp = exact(found.grasp)
    with LiveView(port=0, gripper=gripper, config=config, frame_id="rgbd_optical") as view:
        view.publish(frame, detection, stamp_ns=1, timings={})
        view.publish(frame, found, stamp_ns=2, timings={"total": 1.0})  # the latest
        with FoxgloveClient(view.url) as client:
            client.subscribe([TOPICS["scene"], TOPICS["timings"]])
            got = client.receive_topics({TOPICS["scene"], TOPICS["timings"]})
    assert got[TOPICS["scene"]].log_time_ns == 2
    assert got[TOPICS["timings"]].message["timings_ms"] == {"total": 1.0}
    check_scene(got[TOPICS["scene"]].message, grasp, gripper, 0.025, "rgbd_optical")


def test_no_grasp_clears_the_scene_and_sends_no_pose(box):
    frame, detection = box
    scene = render([])
    empty = Frame(depth_m=scene.depth.astype(np.float32), intrinsics=scene.intrinsics,
                  rgb=None, source="empty")
    nothing = GraspDetector(empty.intrinsics).detect(empty.depth_m)
    assert nothing.grasp is None
    with LiveView(port=0) as view, FoxgloveClient(view.url) as client:
        client.subscribe(ALL)
        time.sleep(0.2)
        for shown, found, stamp_ns in [(frame, detection, 10), (empty, nothing, 20),
                                       (frame, detection, 30)]:
            view.publish(shown, found, stamp_ns=stamp_ns, timings={})
            assert view.flush()  # every frame's overlay, for the count below
        messages = client.receive(3 * len(ALL) - 1)  # no pose for the empty frame
    by_time = {}
    for m in messages:
        by_time.setdefault(m.log_time_ns, {})[m.topic] = m.message
    assert set(by_time[20]) == set(ALL) - {TOPICS["grasp"]}
    cleared = by_time[20][TOPICS["scene"]]
    assert [d.type for d in cleared.deletions] == [1] and len(cleared.entities) == 0
    assert by_time[20][TOPICS["timings"]]["grasp"] is False
    assert TOPICS["grasp"] in by_time[10]


def test_a_port_in_use_is_one_line():
    with LiveView(port=0) as first:
        with pytest.raises(InputError, match=f"cannot serve the live view on 127.0.0.1:"
                                             f"{first.port}: .*in use") as err:
            LiveView(port=first.port)
    assert "\n" not in str(err.value)


def test_close_is_idempotent_and_publish_without_clients_is_cheap(box):
    frame, detection = box
    view = LiveView(port=0)
    view.publish(frame, detection, stamp_ns=1, timings={})  # nobody listens: nothing built
    view.close()
    view.close()


def test_detect_view_serves_until_ctrl_c(tmp_path):
    folder = write_frame(tmp_path / "box", box_scene().depth, box_scene().intrinsics)
    frames = [str(p) for p in sample_frames()] + [str(folder)]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "skelgrasp.cli", "detect", *frames,
                             "--view", "--view-port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=as_in_a_terminal)
    try:
        url = None
        deadline = time.monotonic() + 60
        while url is None and time.monotonic() < deadline:
            line = proc.stderr.readline()
            if "live view on" in line:
                url = line.split("live view on ")[1].split()[0]
        assert url is not None, "no live view announced"
        lines = [json.loads(proc.stdout.readline()) for _ in frames]
        assert proc.stderr.readline().startswith("skelgrasp: every frame done")
        with FoxgloveClient(url) as client:
            client.subscribe([TOPICS["grasp"], TOPICS["timings"]])
            got = client.receive_topics({TOPICS["grasp"], TOPICS["timings"]})
        # The view holds the last frame: the rendered box.
        assert got[TOPICS["timings"]].message["source"] == str(folder)
        pose = got[TOPICS["grasp"]].message.pose
        # The JSON rounds to 0.1 mm; the view publishes what the detector found.
        assert list(xyz(pose.position)) == pytest.approx(lines[-1]["grasp"]["position_m"],
                                                         abs=5.01e-5)
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=20)
        rest = proc.stderr.read()
    finally:
        proc.kill()
    assert code == 0, rest
    assert "Traceback" not in rest
    # The frames' lines are those of detect without the view.
    plain = subprocess.run([sys.executable, "-m", "skelgrasp.cli", "detect", *frames],
                           capture_output=True, text=True, check=True)
    expected = [json.loads(line) for line in plain.stdout.splitlines()]
    for got_line, want in zip(lines, expected, strict=True):
        got_line.pop("timings_ms"), want.pop("timings_ms")
        assert got_line == want


def test_view_port_out_of_range_exits_2(capsys):
    from skelgrasp.cli import main

    code = main(["detect", str(sample_frames()[0]), "--view", "--view-port", "70000"])
    assert code == 2
    assert "--view-port must be a port number" in capsys.readouterr().err


def test_a_frame_read_from_files_shows_as_it_was_read():
    frame = read_frame(sample_frames()[0])
    detection = GraspDetector(frame.intrinsics).detect(frame.depth_m, frame.rgb)
    with LiveView(port=0) as view, FoxgloveClient(view.url) as client:
        client.subscribe([TOPICS["depth"], TOPICS["grasp"]])
        time.sleep(0.2)
        view.publish(frame, detection, stamp_ns=5, timings=detection.timings_ms)
        got = client.receive_topics({TOPICS["depth"], TOPICS["grasp"]})
    depth = np.frombuffer(got[TOPICS["depth"]].message.data, np.float32).reshape(480, 640)
    np.testing.assert_array_equal(depth, frame.depth_m)
    q = xyzw(got[TOPICS["grasp"]].message.pose.orientation)
    assert math.isclose(float(np.linalg.norm(q)), 1.0, abs_tol=1e-9)


def test_the_overlay_waits_for_no_one_and_shows_the_latest_frame(box):
    """publish() returns before the overlay is drawn; frames that come while it is drawn
    get none, the last one always does, and every other topic gets every frame."""
    frame, detection = box
    with LiveView(port=0) as view, FoxgloveClient(view.url) as client:
        client.subscribe([TOPICS["overlay"], TOPICS["timings"]])
        time.sleep(0.2)
        for stamp_ns in range(1, 21):
            view.publish(frame, detection, stamp_ns=stamp_ns, timings={})
        assert view.flush()
        messages = []
        while not any(m.topic == TOPICS["overlay"] and m.log_time_ns == 20
                      for m in messages):
            messages += client.receive(1)
    overlays = [m.log_time_ns for m in messages if m.topic == TOPICS["overlay"]]
    timings = [m.log_time_ns for m in messages if m.topic == TOPICS["timings"]]
    assert timings[:20] == list(range(1, 21))
    assert overlays == sorted(set(overlays)) and overlays[-1] == 20


def test_the_overlay_rate_is_limited(box):
    frame, detection = box
    with LiveView(port=0, overlay_hz=4.0) as view, FoxgloveClient(view.url) as client:
        client.subscribe([TOPICS["overlay"], TOPICS["timings"]])
        time.sleep(0.2)
        start = time.monotonic()
        for stamp_ns in range(1, 13):
            view.publish(frame, detection, stamp_ns=stamp_ns, timings={})
            time.sleep(0.1)
        assert view.flush()
        elapsed = time.monotonic() - start
        messages = []
        while not any(m.topic == TOPICS["overlay"] and m.log_time_ns == 12
                      for m in messages):
            messages += client.receive(1)
    overlays = [m.log_time_ns for m in messages if m.topic == TOPICS["overlay"]]
    assert overlays[0] == 1 and overlays[-1] == 12
    assert len(overlays) <= 1 + math.ceil(elapsed * 4.0)
    with pytest.raises(InputError, match="overlay rate must be positive"):
        LiveView(port=0, overlay_hz=0)


def test_a_grasp_without_a_finger_depth_has_its_tips_at_th():
    """The paper's grasp states no finger depth: the tips are drawn th below its point."""
    from skelgrasp.config import preset_config

    frame = read_frame(sample_frames()[1])
    config = preset_config("paper")
    found = GraspDetector(frame.intrinsics, config=config).detect(frame.depth_m)
    grasp = exact(found.grasp)
    assert grasp["finger_depth_m"] is None
    with LiveView(port=0, config=config) as view, FoxgloveClient(view.url) as client:
        client.subscribe([TOPICS["scene"]])
        time.sleep(0.2)
        view.publish(frame, found, stamp_ns=1, timings={})
        scene = client.receive_topics({TOPICS["scene"]})[TOPICS["scene"]].message
    check_scene(scene, grasp, WSG50, config.depth_threshold_m)
