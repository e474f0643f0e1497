"""``make ros-demo``: the node on a real ROS 1 master, fed the sample frames from a bag.

Starts ``rosmaster`` on a free loopback port, writes the sample frames as a ROS 1 bag,
starts ``skelgrasp ros`` with its inputs remapped to the bag's topics, plays the bag with
Debian's ``rosbag play``, prints each GraspArray received and stops everything.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from skelgrasp.bags import write_frames_bag
from skelgrasp.cli import sample_frames
from skelgrasp.io import read_frame
from skelgrasp.ros import launch

REMAPS = ["depth/image_raw:=/camera/depth/image_raw",
          "depth/camera_info:=/camera/depth/camera_info",
          "rgb/image_raw:=/camera/rgb/image_raw"]
WAIT_S = 60.0


def main() -> int:
    frames = [read_frame(p) for p in sample_frames()]
    names = [p.name for p in sample_frames()]
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "samples.bag"
        stamps = write_frames_bag(bag, frames)
        with launch.master() as uri:
            print(f"rosmaster at {uri}")
            os.environ.update(launch.ros_env(uri))
            import rospy

            from skelgrasp.ros.definitions import ros1_classes

            rospy.init_node("skelgrasp_demo", anonymous=True, disable_signals=True)
            got: dict[int, object] = {}
            done = threading.Event()

            def on_grasps(msg: object) -> None:
                stamp = msg.header.stamp.to_nsec()  # type: ignore[attr-defined]
                got[stamp] = msg
                if len(got) == len(stamps):
                    done.set()

            rospy.Subscriber("/skelgrasp/grasps", ros1_classes()["skelgrasp_msgs/GraspArray"],
                             on_grasps, tcp_nodelay=True)
            with launch.node(uri, REMAPS, log=Path(tmp) / "node.log"):
                print(f"skelgrasp node up; rosbag play {bag.name} ({len(stamps)} frames)")
                subprocess.run(["rosbag", "play", "--quiet", "-d", "1", str(bag)],
                               env=launch.ros_env(uri), check=True, stdout=subprocess.DEVNULL)
                done.wait(WAIT_S)
            rospy.signal_shutdown("demo done")
    for name, stamp in zip(names, stamps, strict=True):
        msg = got.get(stamp)
        if msg is None:
            print(f"{name:>10}: no GraspArray received")
            continue
        record = json.loads(msg.record)  # type: ignore[attr-defined]
        grasp = record["grasp"]
        where = (f"grasp at ({', '.join(f'{v:+.3f}' for v in grasp['position_m'])}) m, "
                 f"opening {grasp['opening_m']:.3f} m" if grasp else record["reason"])
        print(f"{name:>10}: {where}  ({record['timings_ms']['total']:.1f} ms)")
    return 0 if len(got) == len(stamps) else 1


if __name__ == "__main__":
    start = time.monotonic()
    status = main()
    print(f"done in {time.monotonic() - start:.1f} s")
    sys.exit(status)
