"""``make ros-demo``: the node on a real ROS 1 master, fed the sample frames from a bag.

Starts ``rosmaster`` on a free loopback port, writes the sample frames as a ROS 1 bag,
starts ``skelgrasp ros`` with its inputs remapped to the bag's topics, waits until it is
ready (a few seconds, shown as it goes), plays the bag with Debian's ``rosbag play``, prints
each GraspArray received and stops everything. The node's and the master's logs stay in
``ros_demo_out/``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

OUT = Path("ros_demo_out")
REMAPS = ["depth/image_raw:=/camera/depth/image_raw",
          "depth/camera_info:=/camera/depth/camera_info",
          "rgb/image_raw:=/camera/rgb/image_raw"]
WAIT_S = 120.0
"""How long a started node may take to answer the bag's frames (it takes well under 1 s)."""


def _say(text: str) -> None:
    print(text, flush=True)


def _waiting_for_the_node(log: Path) -> Callable[[float], None]:
    def progress(seconds: float) -> None:
        _say(f"  the node is still starting after {seconds:.0f} s (see {log})")
    return progress


def run() -> int:
    """The demo; its exit status (1 where a frame got no GraspArray)."""
    from skelgrasp.io import read_frame
    from skelgrasp.ros import launch
    from skelgrasp.samples import sample_frames
    from skelgrasp.sensors.bags import write_frames_bag

    frames = [read_frame(p) for p in sample_frames()]
    names = [p.name for p in sample_frames()]
    OUT.mkdir(exist_ok=True)
    node_log, master_log = OUT / "node.log", OUT / "master.log"
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "samples.bag"
        stamps = write_frames_bag(bag, frames)
        with launch.master(master_log) as uri:
            _say(f"rosmaster at {uri}")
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
            _say(f"starting the skelgrasp node (its log: {node_log})")
            started = time.monotonic()
            with launch.node(uri, REMAPS, log=node_log,
                             progress=_waiting_for_the_node(node_log)):
                _say(f"skelgrasp node ready after {time.monotonic() - started:.1f} s; "
                     f"rosbag play {bag.name} ({len(stamps)} frames)")
                subprocess.run(["rosbag", "play", "--quiet", "-d", "1", str(bag)],
                               env=launch.ros_env(uri), check=True, stdout=subprocess.DEVNULL)
                done.wait(WAIT_S)
            rospy.signal_shutdown("demo done")
    for name, stamp in zip(names, stamps, strict=True):
        msg = got.get(stamp)
        if msg is None:
            _say(f"{name:>10}: no GraspArray received (see {node_log})")
            continue
        record = json.loads(msg.record)  # type: ignore[attr-defined]
        grasp = record["grasp"]
        where = (f"grasp at ({', '.join(f'{v:+.3f}' for v in grasp['position_m'])}) m, "
                 f"opening {grasp['opening_m']:.3f} m" if grasp else record["reason"])
        _say(f"{name:>10}: {where}  ({record['timings_ms']['total']:.1f} ms)")
    _say(f"the node's log: {node_log}")
    return 0 if len(got) == len(stamps) else 1


def main() -> int:
    """:func:`run`, then the wall-clock time it took, imports included."""
    start = time.monotonic()
    try:
        status = run()
    except (RuntimeError, subprocess.CalledProcessError, OSError) as err:
        # The first line: what failed; the logs kept say why.
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        print(f"ros-demo: error: {first} (the logs: {OUT}/)", file=sys.stderr)
        status = 1
    _say(f"done in {time.monotonic() - start:.1f} s")
    return status


if __name__ == "__main__":
    sys.exit(main())
