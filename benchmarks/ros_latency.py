"""Latency of the ROS 1 node beyond detection: from publishing a depth frame to its GraspArray.

Starts a real ``rosmaster`` on a free loopback port and ``skelgrasp ros`` as its own process,
then publishes every sample frame (``src/skelgrasp/data/samples``, 640 x 480 ``16UC1`` depth
with its ``CameraInfo``; colour left out, as a depth-only camera would) ``--runs`` times,
one at a time, waiting for each answer. Per frame it takes the time from the depth image's
``publish()`` call to the GraspArray's arrival in this process's callback, and subtracts the
detector's own total (``timings_ms.total`` of the frame's JSON record, measured inside the
node): what is left is transport both ways, (de)serialisation, decoding, matching the image
to its CameraInfo and building the messages. The target is a median of at most 5 ms.

Reports the median and p90 of both figures over all frames, and per sample frame; writes
``benchmarks/results/ros_latency.json``.

    python benchmarks/ros_latency.py [--runs 30] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

TARGET_MS = 5.0
STAMP0 = 1_700_000_000_000_000_000


def _quantile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def measure(runs: int) -> dict:
    from skelgrasp.io import read_frame
    from skelgrasp.ros import launch
    from skelgrasp.samples import sample_frames

    frames = [(p.name, read_frame(p)) for p in sample_frames()]
    with tempfile.TemporaryDirectory() as tmp, launch.master() as uri:
        os.environ.update(launch.ros_env(uri))
        import rospy
        from sensor_msgs.msg import CameraInfo, Image

        from skelgrasp.ros import outputs
        from skelgrasp.ros.definitions import ros1_classes

        rospy.init_node("skelgrasp_latency", anonymous=True, disable_signals=True)
        arrived: dict[int, tuple[float, object]] = {}
        cond = threading.Condition()

        def on_grasps(msg: object) -> None:
            now = time.perf_counter()
            with cond:
                arrived[msg.header.stamp.to_nsec()] = (now, msg)  # type: ignore[attr-defined]
                cond.notify_all()

        with launch.node(uri, log=Path(tmp) / "node.log"):
            sub = rospy.Subscriber("/skelgrasp/grasps",
                                   ros1_classes()["skelgrasp_msgs/GraspArray"], on_grasps,
                                   tcp_nodelay=True)
            depth_pub = rospy.Publisher("/depth/image_raw", Image, queue_size=2)
            info_pub = rospy.Publisher("/depth/camera_info", CameraInfo, queue_size=2)
            while min(sub.get_num_connections(), depth_pub.get_num_connections(),
                      info_pub.get_num_connections()) < 1:
                time.sleep(0.02)
            b = outputs.Ros1Backend()
            rows = []
            for run in range(runs + 1):
                for k, (name, frame) in enumerate(frames):
                    stamp = STAMP0 + (run * len(frames) + k) * 1_000_000
                    header = b.header(stamp, "camera_depth_optical_frame")
                    depth = outputs.depth_image(b, header, frame.depth_m)
                    info_pub.publish(outputs.camera_info(b, header, frame.intrinsics))
                    sent = time.perf_counter()
                    depth_pub.publish(depth)
                    with cond:
                        if not cond.wait_for(lambda s=stamp: s in arrived, 30.0):
                            raise RuntimeError(f"no GraspArray for {name} run {run}")
                        received, msg = arrived.pop(stamp)
                    if run == 0:
                        continue  # warm-up: first connections, the detectors' first frames
                    latency = (received - sent) * 1e3
                    detect = json.loads(msg.record)["timings_ms"]["total"]  # type: ignore
                    rows.append({"frame": name, "latency_ms": latency, "detect_ms": detect,
                                 "overhead_ms": latency - detect})
        rospy.signal_shutdown("benchmark done")

    def summary(selected: list[dict]) -> dict:
        return {key: {"median": round(statistics.median(r[key] for r in selected), 3),
                      "p90": round(_quantile([r[key] for r in selected], 0.9), 3)}
                for key in ("latency_ms", "detect_ms", "overhead_ms")}

    overall = summary(rows)
    return {
        "benchmark": "ros_latency",
        "what": "publish of a 640 x 480 16UC1 depth Image (CameraInfo first) to the "
                "GraspArray received, less the detector's own total; rosmaster and the "
                "node on 127.0.0.1",
        "runs_per_frame": runs,
        "frames": len(rows),
        "target_overhead_median_ms": TARGET_MS,
        "meets_target": overall["overhead_ms"]["median"] <= TARGET_MS,
        "overall": overall,
        "per_frame": {name: summary([r for r in rows if r["frame"] == name])
                      for name, _ in frames},
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpus": os.cpu_count(), "processor": platform.processor() or "unknown"},
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=30, help="repeats per sample frame")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" /
                                             "ros_latency.json"))
    args = parser.parse_args(argv)
    result = measure(args.runs)
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    print("| frame | latency median ms | detection median ms | beyond detection median "
          "(p90) ms |")
    print("|---|---|---|---|")
    for name, row in [*result["per_frame"].items(), ("all", result["overall"])]:
        print(f"| {name} | {row['latency_ms']['median']:.2f} | {row['detect_ms']['median']:.2f}"
              f" | {row['overhead_ms']['median']:.2f} ({row['overhead_ms']['p90']:.2f}) |")
    verdict = "meets" if result["meets_target"] else "misses"
    print(f"median beyond detection {result['overall']['overhead_ms']['median']:.2f} ms "
          f"{verdict} the {TARGET_MS:g} ms target; written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
