"""The ROS 1 node on a real rosmaster on loopback: every sample frame in, its grasps, pose and
markers out, equal to ``skelgrasp detect``; the service; remapping, parameters and the base
frame; bad messages; a soak of 1000 frames; the live view (``--view``)."""

import json
import os
import socket
import threading
import time

import numpy as np
import pytest
from helpers.ros import folder_lines, require_ros, samples, stable

pytestmark = [pytest.mark.ros, pytest.mark.filterwarnings("ignore:notifyAll:DeprecationWarning")]

WAIT_S = 20.0
# How far a JSON line's value may be from its message's (the line rounds; see the CLI).
JSON_M, JSON_RAD, JSON_PX, JSON_UNIT = 5.01e-5, 5.01e-5, 5.01e-3, 5.01e-7
LOADED_S = 300.0
"""The stress test's waits: on 2 busy cores the node can take tens of seconds to reconnect."""


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    """A rosmaster on a free loopback port and this process as a rospy node on it."""
    require_ros()
    from skelgrasp.ros import launch

    log = tmp_path_factory.mktemp("master") / "master.log"
    with launch.master(log) as uri:
        saved = dict(os.environ)
        os.environ.update(launch.ros_env(uri))
        import rospy

        rospy.init_node("skelgrasp_test", anonymous=True, disable_signals=True)
        yield uri
        os.environ.clear()
        os.environ.update(saved)


class Client:
    """Publishes frames to the node's inputs and collects what it publishes, by stamp."""

    def __init__(self, topics=("/depth/image_raw", "/depth/camera_info", "/rgb/image_raw"),
                 node="/skelgrasp", timeout=WAIT_S):
        import rospy
        from geometry_msgs.msg import PoseStamped
        from sensor_msgs.msg import CameraInfo, Image
        from visualization_msgs.msg import MarkerArray

        from skelgrasp.ros import outputs
        from skelgrasp.ros.definitions import ros1_classes

        self.b = outputs.Ros1Backend()
        self.lock = threading.Condition()
        self.got = {"grasps": {}, "grasp": {}, "markers": {}, "overlay": {}}
        self.times = {}
        array = ros1_classes()["skelgrasp_msgs/GraspArray"]
        self.subs = [rospy.Subscriber(f"{node}/{name}", cls, self._on(name), tcp_nodelay=True,
                                      buff_size=2**24)
                     for name, cls in (("grasps", array), ("grasp", PoseStamped),
                                       ("markers", MarkerArray), ("overlay", Image))]
        self.pubs = {
            "depth": rospy.Publisher(topics[0], Image, queue_size=10),
            "info": rospy.Publisher(topics[1], CameraInfo, queue_size=10),
            "rgb": rospy.Publisher(topics[2], Image, queue_size=10),
        }
        deadline = time.monotonic() + timeout
        while (any(p.get_num_connections() < 1 for p in self.pubs.values())
               or any(s.get_num_connections() < 1 for s in self.subs)):
            assert time.monotonic() < deadline, "the node did not connect"
            time.sleep(0.02)

    def _on(self, name):
        def callback(msg):
            with self.lock:
                header = msg.markers[-1].header if name == "markers" else msg.header
                self.got[name][header.stamp.to_nsec()] = msg
                if name == "grasps":
                    self.times[msg.header.stamp.to_nsec()] = time.perf_counter()
                self.lock.notify_all()
        return callback

    def publish(self, frame, stamp_ns, *, depth=None, info=None):
        from skelgrasp.ros import outputs

        header = self.b.header(stamp_ns, "camera_depth_optical_frame")
        if frame.rgb is not None:
            self.pubs["rgb"].publish(outputs.rgb_image(self.b, header, frame.rgb))
        self.pubs["info"].publish(info or outputs.camera_info(self.b, header, frame.intrinsics))
        sent = time.perf_counter()
        self.pubs["depth"].publish(depth or outputs.depth_image(self.b, header, frame.depth_m))
        return sent

    def wait(self, name, stamp_ns, timeout=WAIT_S):
        with self.lock:
            ok = self.lock.wait_for(lambda: stamp_ns in self.got[name], timeout)
        assert ok, f"no {name} for stamp {stamp_ns}"
        return self.got[name][stamp_ns]

    def close(self):
        for s in self.subs:
            s.unregister()
        for p in self.pubs.values():
            p.unregister()


def test_every_sample_frame_answered_as_detect_does(ros, tmp_path):
    from std_srvs.srv import Trigger

    from skelgrasp.ros import launch

    reference = folder_lines(tmp_path)
    with launch.node(ros, log=tmp_path / "node.log"):
        client = Client()
        for k, (_, frame) in enumerate(samples()):
            stamp = 1_700_000_000_000_000_000 + k * 100_000_000
            client.publish(frame, stamp)
            grasps = client.wait("grasps", stamp)
            pose = client.wait("grasp", stamp)
            markers = client.wait("markers", stamp)
            overlay = client.wait("overlay", stamp)
            record = json.loads(grasps.record)
            assert stable(record) == stable(reference[k])
            assert record["frame"] == f"/depth/image_raw@{stamp // 10**9}.{stamp % 10**9:09d}"
            assert grasps.header.frame_id == "camera_depth_optical_frame"
            assert grasps.base_frame_id == "" and grasps.reason == "grasp found"
            (g,) = grasps.grasps
            expected = reference[k]["grasp"]
            # The messages carry every digit; the JSON line only those that matter.
            assert [g.pose.position.x, g.pose.position.y, g.pose.position.z] == \
                pytest.approx(expected["position_m"], abs=JSON_M)
            assert [g.pose.orientation.x, g.pose.orientation.y, g.pose.orientation.z,
                    g.pose.orientation.w] == pytest.approx(expected["orientation_xyzw"],
                                                           abs=JSON_UNIT)
            assert [g.center_x_px, g.center_y_px, g.length_px, g.width_px] == pytest.approx(
                [*expected["center_px"], expected["length_px"], expected["width_px"]],
                abs=JSON_PX)
            assert g.angle_rad == pytest.approx(expected["angle_rad"], abs=JSON_RAD)
            assert g.opening_m == pytest.approx(expected["opening_m"], abs=JSON_M)
            assert g.object_index == expected["object_index"]
            assert pose.header.frame_id == "camera_depth_optical_frame"
            assert str(pose.pose) == str(g.pose)
            assert [m.action for m in markers.markers] == [3, 0, 0]
            assert all(m.header.stamp.to_nsec() == stamp for m in markers.markers)
            assert (overlay.encoding, overlay.height * overlay.step) == ("rgb8",
                                                                         len(overlay.data))
        answer = rospyx_call("/skelgrasp/detect", Trigger)
        assert answer.success
        assert stable(json.loads(answer.message)) == stable(reference[-1])
        client.close()


def rospyx_call(name, service_type):
    import rospy

    rospy.wait_for_service(name, WAIT_S)
    return rospy.ServiceProxy(name, service_type)()


def test_remapped_names_parameters_and_the_base_frame(ros, tmp_path):
    from skelgrasp.ros import launch

    pose_file = tmp_path / "cam.json"
    pose_file.write_text(json.dumps({"position_m": [0.5, 0.0, 1.0],
                                     "orientation_xyzw": [1.0, 0.0, 0.0, 0.0]}))
    remaps = ["depth/image_raw:=/cam/depth", "depth/camera_info:=/cam/info",
              "rgb/image_raw:=/cam/rgb", "__name:=picker", f"_camera_pose:={pose_file}",
              "_base_frame_id:=table", "_max_objects:=1", "_strategy:=centroid",
              "_gripper/max_opening_m:=0.09"]
    # The same settings on the command line, for detect's lines.
    config = tmp_path / "gripper.toml"
    config.write_text("[gripper]\nmax_opening_m = 0.09\n")
    lines = _detect_with(tmp_path, ["--strategy", "centroid", "--set", "max_objects=1",
                                    "--camera-pose", str(pose_file), "--config", str(config)])
    assert lines[1]["grasp"]["opening_m"] <= 0.09
    with launch.node(ros, remaps, log=tmp_path / "node.log", name="/picker"):
        client = Client(("/cam/depth", "/cam/info", "/cam/rgb"), node="/picker")
        _, frame = samples()[1]
        stamp = 1_700_000_001_000_000_000
        client.publish(frame, stamp)
        grasps = client.wait("grasps", stamp)
        pose = client.wait("grasp", stamp)
        client.close()
    record = json.loads(grasps.record)
    expected = stable(lines[1])
    for grasp in (expected["grasp"], *expected["grasps"]):
        grasp["base_frame"] = "table"
    assert stable(record) == expected
    assert record["strategy"] == "centroid"
    assert record["frame"].startswith("/cam/depth@")
    assert grasps.base_frame_id == "table" and pose.header.frame_id == "table"
    base = record["grasp"]["position_base_m"]
    assert [pose.pose.position.x, pose.pose.position.y, pose.pose.position.z] == \
        pytest.approx(base, abs=JSON_M)
    g = grasps.grasps[0]
    camera = np.array([g.pose.position.x, g.pose.position.y, g.pose.position.z])
    assert [pose.pose.position.x, pose.pose.position.y, pose.pose.position.z] == \
        pytest.approx([0.5 + camera[0], -camera[1], 1.0 - camera[2]], abs=1e-12)
    assert [g.pose_base.position.x, g.pose_base.position.y, g.pose_base.position.z] == \
        [pose.pose.position.x, pose.pose.position.y, pose.pose.position.z]


def _detect_with(tmp_path, argv):
    from helpers.ros import detect_lines

    from skelgrasp.samples import sample_frames

    code, lines = detect_lines([*sample_frames(), *argv], tmp_path, "with.jsonl")
    assert code == 0
    return lines


def _bad_messages(client, frame, stamp_ns):
    """The bad messages of one kind per call, cycling: (depth, info, what the log line says)."""
    from skelgrasp.ros import outputs

    b = client.b
    header = b.header(stamp_ns, "camera_depth_optical_frame")
    info = outputs.camera_info(b, header, frame.intrinsics)
    depth = outputs.depth_image(b, header, frame.depth_m)
    small = outputs.depth_image(b, header, frame.depth_m[::2, ::2])
    nan = outputs.depth_image(b, header, frame.depth_m)
    nan.encoding, nan.step = "32FC1", 4 * nan.width
    nan.data = np.full(frame.depth_m.shape, np.nan, dtype="<f4").tobytes()
    colour = outputs.rgb_image(b, header, frame.rgb)
    short = outputs.depth_image(b, header, frame.depth_m)
    short.data = short.data[:-1000]
    blind = outputs.camera_info(b, header, frame.intrinsics)
    blind.K = [0.0] * 9
    return [
        (colour, info, "encoding 'rgb8' is not a depth encoding"),
        (small, info, "is 320 x 240 pixels but its CameraInfo says 640 x 480"),
        (nan, info, "no valid depth"),
        (short, info, "bytes of data"),
        (depth, blind, "focal lengths must be positive"),
    ]


def _warnings(log):
    return [line for line in log.read_text().splitlines() if "[WARN]" in line]


def _wait_warnings(log, count):
    """Until the node has logged ``count`` warnings (it drops what comes faster than it
    reads: its queues hold the latest messages, as a camera's consumer should)."""
    deadline = time.monotonic() + WAIT_S
    while len(_warnings(log)) < count:
        assert time.monotonic() < deadline, _warnings(log)
        time.sleep(0.01)


def test_bad_messages_are_one_line_each_and_the_node_serves_on(ros, tmp_path):
    from skelgrasp.ros import launch

    reference = folder_lines(tmp_path)
    log = tmp_path / "node.log"
    (_, frame), = samples()[:1]
    with launch.node(ros, log=log):
        client = Client()
        bad = _bad_messages(client, frame, 1_700_000_100_000_000_000)
        for k, (depth, info, _) in enumerate(bad):
            stamp = 1_700_000_100_000_000_000 + k
            depth.header.stamp = info.header.stamp = client.b.header(stamp, "c").stamp
            client.pubs["info"].publish(info)
            client.pubs["depth"].publish(depth)
            _wait_warnings(log, k + 1)
        stamp = 1_700_000_200_000_000_000
        client.publish(frame, stamp)
        grasps = client.wait("grasps", stamp)
        assert stable(json.loads(grasps.record)) == stable(reference[0])
        client.close()
    warnings = _warnings(log)
    assert len(warnings) == len(bad), warnings
    for line, (_, _, problem), k in zip(warnings, bad, range(len(bad)), strict=True):
        assert problem in line and f"1700000100.00000000{k}" in line
    assert "Traceback" not in log.read_text()


class _Burst:
    """Publishes message groups, good and bad mixed, each with a stamp of its own, as fast as
    rospy takes them, on a thread, until stopped: whole frames, each bad message, a depth
    image whose CameraInfo never comes, a CameraInfo alone, colour alone."""

    def __init__(self, frames, topics=("/depth/image_raw", "/depth/camera_info",
                                       "/rgb/image_raw")):
        import rospy
        from sensor_msgs.msg import CameraInfo, Image

        from skelgrasp.ros import outputs

        self.b = outputs.Ros1Backend()
        self.pubs = {"depth": rospy.Publisher(topics[0], Image, queue_size=10),
                     "info": rospy.Publisher(topics[1], CameraInfo, queue_size=10),
                     "rgb": rospy.Publisher(topics[2], Image, queue_size=10)}
        header = self.b.header(0, "camera_depth_optical_frame")
        self.groups = []
        for frame in frames:
            self.groups.append({"rgb": outputs.rgb_image(self.b, header, frame.rgb),
                                "info": outputs.camera_info(self.b, header, frame.intrinsics),
                                "depth": outputs.depth_image(self.b, header, frame.depth_m)})
        for depth, info, _ in _bad_messages(self, frames[0], 0):
            self.groups.append({"info": info, "depth": depth})
        whole = self.groups[0]
        self.groups += [{"depth": whole["depth"]}, {"info": whole["info"]},
                        {"rgb": whole["rgb"]}]
        self.sent = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        import copy

        stamp = 1_700_002_000_000_000_000
        while not self.stop.is_set():
            group = self.groups[self.sent % len(self.groups)]
            stamp += 1_000_000
            for name in ("rgb", "info", "depth"):
                if name in group:
                    msg = copy.copy(group[name])
                    msg.header = self.b.header(stamp, "camera_depth_optical_frame")
                    self.pubs[name].publish(msg)
            self.sent += 1
            time.sleep(0.005)

    def start(self):
        self.thread.start()

    def finish(self):
        self.stop.set()
        self.thread.join(WAIT_S)
        for pub in self.pubs.values():
            pub.unregister()


def _until(condition, what, timeout=LOADED_S):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.05)


def _answer(client, frame, stamp, timeout=LOADED_S):
    """The node's GraspArray for ``frame``, published again under a new stamp every few
    seconds until one is answered (its queues keep the latest messages, so one frame in a
    stream can be dropped)."""
    deadline = time.monotonic() + timeout
    while True:
        client.publish(frame, stamp)
        with client.lock:
            client.lock.wait_for(lambda s=stamp: s in client.got["grasps"], 5.0)
            if stamp in client.got["grasps"]:
                return client.got["grasps"][stamp]
        assert time.monotonic() < deadline, "the node no longer answers"
        stamp += 1


def test_a_burst_while_the_node_detects_reaches_no_traceback(ros, tmp_path):
    """Good and bad messages mixed, as fast as they go: from before the node subscribes (its
    first callbacks race its start), on while it detects, with service calls in between,
    then a stop while frames are in flight. No traceback
    reaches its log, every warning is one line, and it answers correctly after the burst."""
    from std_srvs.srv import Trigger

    from skelgrasp.ros import launch
    from skelgrasp.ros.node import MATCH_WINDOW

    reference = folder_lines(tmp_path)
    frames = [f for _, f in samples()]
    log = tmp_path / "node.log"
    burst = _Burst(frames)
    # Enough rounds that the depth images without a CameraInfo overflow the node's window.
    rounds = MATCH_WINDOW + 8
    burst.start()
    try:
        with launch.node(ros, log=log):
            client = Client(timeout=LOADED_S)
            answers = []
            _until(lambda: burst.sent >= 3 * len(burst.groups) and len(client.got["grasps"]),
                   "the node answered no frame of the burst")
            for _ in range(3):
                answers.append(rospyx_call("/skelgrasp/detect", Trigger))
            # The node keeps the latest messages and drops the rest: on busy cores it may
            # read none of a round's bad ones, so the burst goes on until it has reported one.
            _until(lambda: burst.sent >= rounds * len(burst.groups)
                   and any("skelgrasp: " in line for line in _warnings(log)),
                   "the burst stalled, or its bad messages were not reported")
            burst.finish()
            assert burst.sent >= rounds * len(burst.groups)
            for answer in answers:
                assert "\n" not in answer.message
                assert answer.success == (json.loads(answer.message)["grasp"] is not None)

            # (One client throughout: rospy, asked in one process for a topic it has just
            # unregistered, at times never connects it again.)
            for k, frame in enumerate(frames):
                grasps = _answer(client, frame, 1_700_003_000_000_000_000 + k * 10**9)
                assert stable(json.loads(grasps.record)) == stable(reference[k])
            assert rospyx_call("/skelgrasp/detect", Trigger).success
            # Stopped while frames are in flight: the node closes its topics under them.
            stamp = 1_700_004_000_000_000_000
            for k in range(6):
                client.publish(frames[k % len(frames)], stamp + k)
            _until(lambda: any(stamp + k in client.got["grasps"] for k in range(6)),
                   "the node answered none of the last frames")
        client.close()
    finally:
        burst.finish()
    text = log.read_text()
    assert "Traceback" not in text and "bad callback" not in text, text[-3000:]
    # rospy's own warnings (a connection that went away) are its own; the node's name the
    # depth topic and the stamp of the message they are about.
    warnings = [line for line in _warnings(log) if "skelgrasp: " in line]
    assert warnings, "the bad messages were not reported"
    for line in warnings:
        assert "/depth/image_raw" in line, line
    assert "ready, waiting for /depth/image_raw" in text


class _Rospy:
    """The part of rospy a GraspNode logs through and asks whether it is shutting down."""

    def __init__(self):
        self.lines = []
        self.shutting_down = False
        self.core = self

    def is_shutdown_requested(self):
        return self.shutting_down

    def logwarn(self, fmt, *args):
        self.lines.append("WARN " + fmt % args)

    def loginfo(self, fmt, *args):
        self.lines.append("INFO " + fmt % args)

    def logerr(self, fmt, *args):
        self.lines.append("ERROR " + fmt % args)


def test_what_fails_inside_a_callback_is_one_line_and_never_raises(ros, monkeypatch):
    """A GraspNode's callbacks, called as rospy calls them, through each way they can fail:
    a publisher closed under it (in a shutdown: rospy closes the topics before is_shutdown
    turns true; and out of one), a detection that raises a many-line error, the service on
    such a detection, anything else. Each is one log line; none raises (rospy would log its
    traceback)."""
    import rospy

    from skelgrasp.config import DetectorConfig
    from skelgrasp.detector import GraspDetector
    from skelgrasp.ros import outputs
    from skelgrasp.ros.node import GraspNode, NodeSettings
    from skelgrasp.types import GripperSpec

    node = GraspNode(NodeSettings(DetectorConfig(), GripperSpec()))
    # Called directly below, not through the topics, which other tests publish on.
    for sub in (node.sub_depth, node.sub_info, node.sub_rgb):
        sub.unregister()
    node.service.shutdown()
    node.rospy = fake = _Rospy()
    b = outputs.Ros1Backend()
    (_, frame), = samples()[:1]
    stamps = iter(range(1_700_005_000_000_000_000, 1_700_006_000_000_000_000))

    def feed():
        fake.lines.clear()
        header = b.header(next(stamps), "c")
        assert node._on_info(outputs.camera_info(b, header, frame.intrinsics)) is None
        assert node._on_depth(outputs.depth_image(b, header, frame.depth_m)) is None
        assert all("\n" not in line for line in fake.lines)
        return fake.lines

    def closed(*_):
        raise rospy.ROSException("publish() to a closed topic")

    monkeypatch.setattr(node.pub_markers, "publish", closed)
    (line,) = feed()
    assert line.startswith("WARN skelgrasp: /depth/image_raw@1700005000.000000000: "
                           "publishing its results failed: ROSException: publish() to a "
                           "closed topic"), line
    fake.shutting_down = True
    (line,) = feed()
    assert line.startswith("INFO ") and "stopped by the shutdown" in line, line
    fake.shutting_down = False
    assert node.frames == 2 and node.bad == 0

    def broken(*_):
        raise RuntimeError("first line\nsecond line")

    monkeypatch.setattr(GraspDetector, "detect", broken)
    (line,) = feed()
    assert line.endswith(": RuntimeError: first line second line"), line
    fake.lines.clear()
    answer = node._on_detect(None)
    assert not answer.success and answer.message.endswith("RuntimeError: first line second "
                                                          "line")
    assert len(fake.lines) == 1 and "detect failed" in fake.lines[0]

    monkeypatch.setattr(node, "_keep", broken)
    fake.lines.clear()
    assert node._on_rgb(outputs.rgb_image(b, b.header(1, "c"), frame.rgb)) is None
    assert fake.lines == ["WARN skelgrasp: the rgb callback failed: RuntimeError: first line "
                          "second line"]


def _rss_kib(pid):
    with open(f"/proc/{pid}/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS:"))


@pytest.mark.slow
def test_soak_1000_frames_with_10_percent_bad(ros, tmp_path):
    from skelgrasp.ros import launch

    reference = folder_lines(tmp_path)
    frames = [f for _, f in samples()]
    log = tmp_path / "node.log"
    good, bad_count, rss = [], 0, {}
    with launch.node(ros, log=log) as process:
        client = Client()
        for k in range(1000):
            stamp = 1_700_001_000_000_000_000 + k * 1_000_000
            frame = frames[k % len(frames)]
            if k % 10 == 9:
                depth, info, _ = _bad_messages(client, frame, stamp)[bad_count % 5]
                bad_count += 1
                client.pubs["info"].publish(info)
                client.pubs["depth"].publish(depth)
                _wait_warnings(log, bad_count)
                continue
            client.publish(frame, stamp)
            grasps = client.wait("grasps", stamp)
            assert stable(json.loads(grasps.record)) == stable(reference[k % len(frames)])
            good.append(stamp)
            if len(good) % 100 == 0:
                rss[len(good)] = _rss_kib(process.pid)
            with client.lock:  # what is checked need not be kept
                for table in client.got.values():
                    table.clear()
        client.close()
        assert process.poll() is None
    assert len(good) == 900 and bad_count == 100
    assert len(_warnings(log)) == 100
    # Memory flat. The allocator moves RSS by +-10 MB from one sample to the next (measured
    # here), so the lowest of the late samples is compared with the lowest of the early ones;
    # a leak of even 5 % of a depth frame per frame (60 KB x 600 frames) would show.
    frame_kib = frames[0].depth_m.nbytes // 1024
    early = min(rss[n] for n in (100, 200, 300))
    late = min(rss[n] for n in (700, 800, 900))
    assert late - early < 0.05 * frame_kib * 600, rss


def test_node_error_paths_are_exit_2_and_one_line(ros, tmp_path):
    import subprocess
    import sys

    from skelgrasp.ros import launch

    def run(args, uri):
        done = subprocess.run([sys.executable, "-m", "skelgrasp.cli", "ros", *args],
                              env=launch.ros_env(uri), capture_output=True, text=True,
                              timeout=60)
        errors = [line for line in done.stderr.splitlines() if "error" in line]
        return done.returncode, errors, done.stderr

    nowhere = f"http://127.0.0.1:{launch.free_port()}/"
    code, errors, err = run([], nowhere)
    assert code == 2 and errors == [f"skelgrasp: error: no ROS master answers at {nowhere} "
                                    f"(start one with roscore, or set ROS_MASTER_URI)"], err
    code, errors, err = run(["_radius_m:=-0.01"], ros)
    assert code == 2 and errors == ["skelgrasp: error: config: radius_m must be positive, "
                                    "got -0.01"], err
    code, errors, err = run(["--camera-pose", str(tmp_path / "none.json")], ros)
    assert code == 2 and len(errors) == 1 and "none.json not found" in errors[0], err
    assert "Traceback" not in err


def test_ros_demo_plays_the_samples_through_the_node(tmp_path):
    import subprocess
    import sys

    require_ros()
    reference = folder_lines(tmp_path)
    done = subprocess.run([sys.executable, "-m", "skelgrasp.ros.demo"], capture_output=True,
                          text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("rosmaster at http://127.0.0.1:")
    for name, record in zip(("clutter", "isolated", "nonconvex"), reference, strict=True):
        (line,) = [x for x in lines if x.strip().startswith(f"{name}:")]
        x, y, z = record["grasp"]["position_m"]
        assert f"grasp at ({x:+.3f}, {y:+.3f}, {z:+.3f}) m" in line
    assert lines[-2] == "the node's log: ros_demo_out/node.log"
    assert lines[-1].startswith("done in")
    # The log stays, and says the node was ready (the bag played after that).
    log = (tmp_path / "ros_demo_out" / "node.log").read_text()
    assert "skelgrasp: ready, waiting for /camera/depth/image_raw" in log
    assert "Traceback" not in log


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_node_serves_the_live_view(ros, tmp_path):
    """``skelgrasp ros --view``: each frame in its depth image's frame and stamp, with the
    grasp the node publishes on ``~grasps``."""
    from helpers.optional import require

    require("foxglove", "needs the view extra (pip install 'skelgrasp[view]')")
    require("websockets", "needs the dev extra's websockets")
    from helpers.foxglove_client import FoxgloveClient

    from skelgrasp.outputs.liveview import TOPICS
    from skelgrasp.ros import launch

    port = free_port()
    # A name of its own: the parameters other tests left under /skelgrasp do not apply.
    with launch.node(ros, ["--view", "--view-port", str(port), "__name:=viewer"],
                     log=tmp_path / "node.log", name="/viewer"):
        with FoxgloveClient(f"ws://127.0.0.1:{port}") as view:
            view.subscribe([TOPICS["grasp"], TOPICS["scene"], TOPICS["timings"]])
            client = Client(node="/viewer")
            for k, (_, frame) in enumerate(samples()):
                stamp = 1_700_000_000_000_000_000 + k * 100_000_000
                client.publish(frame, stamp)
                record = json.loads(client.wait("grasps", stamp).record)
                got = {}
                while set(got) != {TOPICS["grasp"], TOPICS["scene"], TOPICS["timings"]}:
                    for message in view.receive(1):
                        if message.log_time_ns == stamp:
                            got[message.topic] = message.message
                pose = got[TOPICS["grasp"]]
                assert pose.frame_id == "camera_depth_optical_frame"
                assert pose.timestamp.seconds * 10**9 + pose.timestamp.nanos == stamp
                position = pose.pose.position
                assert [position.x, position.y, position.z] == pytest.approx(
                    record["grasp"]["position_m"], abs=JSON_M)
                (entity,) = got[TOPICS["scene"]].entities
                assert entity.frame_id == "camera_depth_optical_frame"
                assert got[TOPICS["timings"]]["timings_ms"] == record["timings_ms"]
            client.close()
