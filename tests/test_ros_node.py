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
                 node="/skelgrasp"):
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
        deadline = time.monotonic() + WAIT_S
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
            assert [g.pose.position.x, g.pose.position.y, g.pose.position.z] == \
                expected["position_m"]
            assert [g.pose.orientation.x, g.pose.orientation.y, g.pose.orientation.z,
                    g.pose.orientation.w] == expected["orientation_xyzw"]
            assert (g.center_x_px, g.center_y_px, g.angle_rad, g.length_px, g.width_px) == (
                *expected["center_px"], expected["angle_rad"], expected["length_px"],
                expected["width_px"])
            assert g.opening_m == expected["opening_m"]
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
    assert [pose.pose.position.x, pose.pose.position.y, pose.pose.position.z] == base
    camera = np.array(record["grasp"]["position_m"])
    assert base == pytest.approx([0.5 + camera[0], -camera[1], 1.0 - camera[2]], abs=1e-12)
    g = grasps.grasps[0]
    assert [g.pose_base.position.x, g.pose_base.position.y, g.pose_base.position.z] == base


def _detect_with(tmp_path, argv):
    from helpers.ros import detect_lines

    from skelgrasp.cli import sample_frames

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
                          text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("rosmaster at http://127.0.0.1:")
    for name, record in zip(("clutter", "isolated", "nonconvex"), reference, strict=True):
        (line,) = [x for x in lines if x.strip().startswith(f"{name}:")]
        x, y, z = record["grasp"]["position_m"]
        assert f"grasp at ({x:+.3f}, {y:+.3f}, {z:+.3f}) m" in line
    assert lines[-1].startswith("done in")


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

    from skelgrasp.liveview import TOPICS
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
                assert [position.x, position.y, position.z] == record["grasp"]["position_m"]
                (entity,) = got[TOPICS["scene"]].entities
                assert entity.frame_id == "camera_depth_optical_frame"
                assert got[TOPICS["timings"]]["timings_ms"] == record["timings_ms"]
            client.close()
