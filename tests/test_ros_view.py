"""``skelgrasp ros --view``: the node on a real rosmaster serves the live view, each frame in
its depth image's frame and stamp, with the grasp the node publishes on ``~grasps``."""

import json
import socket

import pytest
from helpers.optional import require
from helpers.ros import samples
from test_ros_node import Client, ros  # noqa: F401 - ros is the rosmaster fixture

pytestmark = [pytest.mark.ros, pytest.mark.filterwarnings("ignore:notifyAll:DeprecationWarning")]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_node_serves_the_live_view(ros, tmp_path):  # noqa: F811 - the fixture
    require("foxglove", "needs the view extra (pip install 'skelgrasp[view]')")
    require("websockets", "needs the dev extra's websockets")
    from helpers.foxglove_client import FoxgloveClient

    from skelgrasp.liveview import TOPICS
    from skelgrasp.ros import launch

    port = free_port()
    with launch.node(ros, ["--view", "--view-port", str(port)], log=tmp_path / "node.log"):
        with FoxgloveClient(f"ws://127.0.0.1:{port}") as view:
            view.subscribe([TOPICS["grasp"], TOPICS["scene"], TOPICS["timings"]])
            client = Client()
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
