"""The live view's cost per frame and the live loop's rate on a RealSense playback.

1. **Publish cost** (:class:`skelgrasp.outputs.liveview.LiveView`): for each embedded sample frame
   (640 x 480), the median over ``--runs`` calls of ``publish`` with nobody connected and
   with one Foxglove WebSocket client subscribed to every topic (in a process of its own,
   reading every message, as Foxglove would): the call alone (the overlay is drawn on the
   view's own thread) and the call followed by ``flush`` (until the overlay is sent too;
   the overlay's rate limit is lifted here, so that every call draws one);
   then a client subscribed to one topic at a time (that topic's cost), beside the frame's
   median detection time. The overhead is the call's cost over the detection's.
2. **Live loop rate**: ``skelgrasp live --realsense --playback`` on a recording of the samples
   repeated to ``--frames`` frames, written through librealsense's software device: the
   frames per second the command reports on its closing line (from its first frame to its
   last; the imports before are not counted), without and with ``--view`` (one client
   subscribed to every topic; the overlay at most 5 a second, the default), each
   ``--loop-runs`` times, alternated, the median reported; and the playback's own rate
   without detection.

Single-threaded (OpenMP, BLAS and OpenCV limited to one thread) as ``speed.py``. Writes
``benchmarks/results/live.json`` and prints a Markdown table.

    python benchmarks/live.py [--runs 30] [--frames 90] [--loop-runs 3] [--out FILE.json]
"""

from __future__ import annotations

import os

from machine_info import cpu_name, single_threaded

single_threaded()

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import re  # noqa: E402
import signal  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402

from skelgrasp.detector import GraspDetector  # noqa: E402
from skelgrasp.io import read_frame  # noqa: E402
from skelgrasp.outputs.liveview import BACKGROUND, TOPICS, LiveView  # noqa: E402
from skelgrasp.samples import sample_frames  # noqa: E402
from skelgrasp.sensors.realsense import RealSense, write_recording  # noqa: E402

cv2.setNumThreads(1)
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from helpers.foxglove_client import FoxgloveClient  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "live.json"
DONE = re.compile(r"done: (\d+) frames in ([\d.]+) s, ([\d.]+) frames/s")


class Drain:
    """A Foxglove client in a process of its own (as Foxglove is), subscribed to ``topics``,
    reading every message until closed; :meth:`close` returns how many it read."""

    def __init__(self, url: str, topics: list[str]) -> None:
        self.proc = subprocess.Popen([sys.executable, __file__, "--drain", url, *topics],
                                     stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout.readline().strip() == "subscribed"
        time.sleep(0.3)  # the subscription reaches the server

    def close(self) -> int:
        self.proc.send_signal(signal.SIGINT)
        out, _ = self.proc.communicate(timeout=30)
        return int(out.split()[-1])


def drain(url: str, topics: list[str]) -> None:
    """The client's side of :class:`Drain`: count messages until Ctrl-C (or the end)."""
    count = 0
    try:
        with FoxgloveClient(url) as client:
            client.subscribe(topics)
            print("subscribed", flush=True)
            while True:
                try:
                    raw = client.ws.recv(timeout=0.5)
                except TimeoutError:
                    continue
                count += isinstance(raw, bytes)
    except (KeyboardInterrupt, ConnectionError, OSError):
        pass
    except Exception as exc:  # the server went away: websockets' ConnectionClosed
        if "ConnectionClosed" not in type(exc).__name__:
            raise
    print(count, flush=True)


def _median_ms(call, runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        call()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def publish_costs(runs: int) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for folder in sample_frames():
        frame = read_frame(folder)
        detector = GraspDetector(frame.intrinsics)
        detections = [detector.detect(frame.depth_m, frame.rgb) for _ in range(runs)]
        detection = detections[-1]
        figures = {"detection_ms": statistics.median(d.timings_ms["total"]
                                                     for d in detections)}
        with LiveView(port=0, overlay_hz=None) as view:  # every overlay drawn: its cost
            def publish(view=view, frame=frame, detection=detection):
                view.publish(frame, detection, stamp_ns=time.time_ns(),
                             timings=detection.timings_ms)

            def flushed(view=view, publish=publish):
                publish()
                view.flush()

            figures["publish_no_client_ms"] = _median_ms(publish, runs)
            client = Drain(view.url, list(TOPICS.values()))
            figures["publish_all_topics_ms"] = _median_ms(publish, runs)
            figures["publish_all_topics_flushed_ms"] = _median_ms(flushed, runs)
            client.close()
            for name, topic in TOPICS.items():
                client = Drain(view.url, [topic])
                figures[f"publish_{name}_ms"] = _median_ms(
                    flushed if name in BACKGROUND else publish, runs)
                client.close()
        figures["overhead_all_topics_pct"] = (100 * figures["publish_all_topics_ms"]
                                              / figures["detection_ms"])
        out[folder.name] = figures
    return out


def _live(recording: Path, view: bool) -> dict[str, float]:
    command = [sys.executable, "-m", "skelgrasp.cli", "live", "--realsense", "--playback",
               str(recording), "--out", os.devnull]
    if view:
        command += ["--view", "--view-port", "0"]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    client = None
    if view:
        line = proc.stderr.readline()
        client = Drain(line.split("live view on ")[1].split()[0], list(TOPICS.values()))
    err = proc.stderr.read()
    proc.wait()
    received = client.close() if client is not None else None
    match = DONE.search(err)
    if proc.returncode != 0 or match is None:
        raise SystemExit(f"live failed ({proc.returncode}): {err}")
    frames, seconds, rate = int(match[1]), float(match[2]), float(match[3])
    result = {"frames": frames, "seconds": seconds, "frames_per_s": rate}
    if received is not None:
        result["messages_received"] = received
    return result


def live_rates(frames: int, repeats: int) -> dict[str, dict[str, object]]:
    samples = [read_frame(f) for f in sample_frames()]
    with tempfile.TemporaryDirectory() as tmp:
        recording = Path(tmp) / "samples.db3"
        write_recording(recording, (samples[i % len(samples)] for i in range(frames)))
        t0 = time.perf_counter()
        with RealSense(playback=recording) as camera:
            count = sum(1 for _ in camera.frames())
        playback = {"frames": count, "seconds": time.perf_counter() - t0,
                    "frames_per_s": count / (time.perf_counter() - t0)}
        runs: dict[str, list[dict[str, float]]] = {"live": [], "live_view": []}
        for _ in range(repeats):  # alternated, so that a busy spell hits both alike
            runs["live"].append(_live(recording, view=False))
            runs["live_view"].append(_live(recording, view=True))
        rates: dict[str, dict[str, object]] = {"playback_only": playback}
        for name, done in runs.items():
            rates[name] = {"frames": frames,
                           "frames_per_s": statistics.median(r["frames_per_s"] for r in done),
                           "runs": done}
        return rates


def machine() -> dict[str, object]:
    return {"cpu": cpu_name(), "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform(), "load_avg_1min_start": os.getloadavg()[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=30, help="publish calls per figure")
    parser.add_argument("--frames", type=int, default=90, help="frames in the recording")
    parser.add_argument("--loop-runs", type=int, default=3,
                        help="runs of each live loop (the median rate is reported)")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--drain", nargs="+", metavar=("URL", "TOPIC"),
                        help=argparse.SUPPRESS)  # the client process of Drain
    args = parser.parse_args()
    if args.drain:
        drain(args.drain[0], args.drain[1:])
        return
    if min(args.runs, args.frames, args.loop_runs) < 1:
        parser.error("--runs, --frames and --loop-runs must be at least 1")
    results = {"machine": machine(), "runs": args.runs,
               "publish": publish_costs(args.runs),
               "loop": live_rates(args.frames, args.loop_runs)}
    results["machine"]["load_avg_1min_end"] = os.getloadavg()[0]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")

    print("| frame | detection ms | publish, no client ms | publish, all topics ms | "
          "+ overlay drawn ms | overlay ms | depth ms | scene ms | overhead |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, f in results["publish"].items():
        print(f"| {name} | {f['detection_ms']:.1f} | {f['publish_no_client_ms']:.3f} | "
              f"{f['publish_all_topics_ms']:.2f} | {f['publish_all_topics_flushed_ms']:.1f} | "
              f"{f['publish_overlay_ms']:.1f} | {f['publish_depth_ms']:.2f} | "
              f"{f['publish_scene_ms']:.3f} | {f['overhead_all_topics_pct']:.0f} % |")
    print()
    print("| loop | frames | frames/s |")
    print("|---|---|---|")
    for name, f in results["loop"].items():
        print(f"| {name} | {f['frames']} | {f['frames_per_s']:.1f} |")
    print(f"\nwritten to {args.out}")


if __name__ == "__main__":
    main()
