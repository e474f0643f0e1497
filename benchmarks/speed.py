"""Speed of the detector per pipeline step, against a full-resolution k-d tree reference.

Runs every strategy single-threaded on 640 x 480 frames (the embedded samples by default),
reports the median over repeated runs per step, the peak memory, and, in the same run,
the paper's straightforward implementation: a k-d tree radius search on the full-resolution
cloud, whose grasp the fast one is compared with. Writes ``benchmarks/results/speed.json``.

    OMP_NUM_THREADS=1 python benchmarks/speed.py [FRAME_DIR ...] [--runs 30]
"""

from __future__ import annotations

import os

# Single-threaded before NumPy and OpenCV load: the figures are per core.
for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from skelgrasp import DetectorConfig, GraspDetector  # noqa: E402
from skelgrasp.cli import sample_frames  # noqa: E402
from skelgrasp.detector import STEPS  # noqa: E402
from skelgrasp.io import Frame, read_frame  # noqa: E402
from skelgrasp.steps.rectangles import fold_angle  # noqa: E402
from skelgrasp.strategies import STRATEGIES  # noqa: E402
from skelgrasp.types import Detection  # noqa: E402

cv2.setNumThreads(1)
RESULTS = Path(__file__).parent / "results" / "speed.json"


def machine() -> dict[str, object]:
    """What the figures were measured on."""
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "opencv": cv2.__version__,
            "threads": os.environ.get("OMP_NUM_THREADS"), "platform": platform.platform()}


def timed(detector: GraspDetector, frame: Frame, runs: int, warmup: int = 3
          ) -> tuple[Detection, dict[str, float], float]:
    """The detection, per-step medians (ms) and the p90 of the total over ``runs``."""
    for _ in range(warmup):
        detector.detect(frame.depth_m)
    timings = []
    for _ in range(runs):
        detection = detector.detect(frame.depth_m)
        timings.append(detection.timings_ms)
    medians = {k: statistics.median(t[k] for t in timings) for k in (*STEPS, "total")}
    totals = sorted(t["total"] for t in timings)
    return detection, medians, totals[min(len(totals) - 1, math.ceil(0.9 * len(totals)) - 1)]


def grasp_summary(detection: Detection) -> dict[str, object] | None:
    if detection.grasp is None:
        return None
    rect = detection.grasp.rect
    return {"center_px": list(rect.center_px), "angle_rad": rect.angle_rad,
            "position_m": list(detection.grasp.pose.position_m)}


def compare(fast: Detection, reference: Detection) -> dict[str, object]:
    """How far the fast grasp lies from the reference's: centre (px), angle (deg)."""
    if fast.grasp is None or reference.grasp is None:
        return {"both_found": False, "same": fast.grasp == reference.grasp}
    a, b = fast.grasp.rect, reference.grasp.rect
    return {
        "both_found": True,
        "same": fast.grasp == reference.grasp,
        "centre_px": math.hypot(a.center_px[0] - b.center_px[0],
                                a.center_px[1] - b.center_px[1]),
        "angle_deg": abs(math.degrees(float(fold_angle(a.angle_rad - b.angle_rad)))),
    }


def run(frames: list[Path], runs: int, reference_runs: int) -> dict[str, object]:
    results: dict[str, object] = {"machine": machine(), "runs": runs, "frames": {}}
    loaded = [read_frame(p) for p in frames]
    work = len(loaded) * (len(STRATEGIES) + 1 + (1 if reference_runs else 0))
    bar = tqdm(total=work, desc="speed", unit="step")
    fast: dict[str, Detection] = {}
    for path, frame in zip(frames, loaded, strict=True):
        entry: dict[str, object] = {"size": [frame.intrinsics.width, frame.intrinsics.height]}
        for name in STRATEGIES:
            detection, medians, p90 = timed(GraspDetector(frame.intrinsics, strategy=name),
                                            frame, runs)
            entry[name] = {"median_ms": medians, "p90_total_ms": p90,
                           "grasp": grasp_summary(detection), "reason": detection.reason}
            if name == "skeleton":
                fast[path.name] = detection
            bar.update()
        # The same steps with the paper's k-d tree on the same grid: identical by design.
        kdtree = GraspDetector(frame.intrinsics, config=DetectorConfig(neighbour_search="kdtree"))
        detection, medians, _ = timed(kdtree, frame, max(3, runs // 10), warmup=1)
        entry["kdtree_same_grid"] = {"median_ms": medians, **compare(fast[path.name], detection)}
        bar.update()
        results["frames"][path.name] = entry
    # Before the reference runs, which need far more memory than the detector itself.
    results["peak_rss_mb_fast"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    for path, frame in zip(frames, loaded, strict=True) if reference_runs else ():
        entry = results["frames"][path.name]
        full = GraspDetector(frame.intrinsics, config=DetectorConfig(
            stride_px=1, neighbour_search="kdtree"))
        detection, medians, _ = timed(full, frame, reference_runs, warmup=0)
        entry["reference_full_kdtree"] = {
            "median_ms": medians, "grasp": grasp_summary(detection),
            "speedup": medians["total"] / entry["skeleton"]["median_ms"]["total"],
            **compare(fast[path.name], detection)}
        bar.update()
    bar.close()
    return results


def table(results: dict[str, object]) -> str:
    """A Markdown table of the per-step medians of the skeleton strategy, and the rest."""
    header = ["frame", *STEPS, "total", "p90", "centroid", "major_axis", "k-d tree (full res)",
              "speed-up", "grasp vs reference"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, entry in results["frames"].items():
        fast = entry["skeleton"]["median_ms"]
        ref = entry.get("reference_full_kdtree")
        delta = "n/a"
        if ref and ref["both_found"]:
            delta = f"{ref['centre_px']:.1f} px, {ref['angle_deg']:.1f} deg"
        elif ref:
            delta = "one found none"
        row = [name, *(f"{fast[s]:.2f}" for s in STEPS), f"**{fast['total']:.2f}**",
               f"{entry['skeleton']['p90_total_ms']:.2f}",
               f"{entry['centroid']['median_ms']['total']:.2f}",
               f"{entry['major_axis']['median_ms']['total']:.2f}",
               f"{ref['median_ms']['total']:.0f}" if ref else "-",
               f"{ref['speedup']:.0f}x" if ref else "-", delta]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("frames", nargs="*", type=Path, help="frame folders (default: samples)")
    parser.add_argument("--runs", type=int, default=30, help="timed runs per frame (>= 20)")
    parser.add_argument("--reference-runs", type=int, default=1,
                        help="runs of the full-resolution k-d tree reference (0: skip)")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    started = time.time()
    results = run(args.frames or sample_frames(), args.runs, args.reference_runs)
    results["wall_s"] = time.time() - started
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(table(results))
    print(f"\npeak RSS (fast detector): {results['peak_rss_mb_fast']:.0f} MB; "
          f"machine: {results['machine']['cpu']}, {results['machine']['threads']} thread(s)")
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
