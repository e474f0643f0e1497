"""Speed of the detector per pipeline step, on rendered, real and 1280 x 720 frames.

Runs every strategy single-threaded (OpenMP, BLAS and OpenCV limited to one thread) and
reports, per frame, the median over repeated runs of every step, the p90 of the total, and
the peak memory. The target is a median total of at most 5 ms per frame on one core (8 ms
for a 1280 x 720 frame); a
summary gives the median of the per-frame median totals over all frames, over the real
frames and over the 1280 x 720 frames, and the largest per-frame median. Writes
``benchmarks/results/speed.json`` and prints a Markdown table. The timed runs go round by
round: each round runs every frame with every strategy once, so that a machine whose speed
drifts (a shared one) slows every frame alike rather than the frames that ran at the time.

The default frames, each identified by its name:

* ``clutter``, ``isolated``, ``nonconvex``: the three rendered 640 x 480 samples shipped in
  the package (``src/skelgrasp/data/samples``, Kinect-like noise).
* ``arc-bin/...`` and ``pcl/...``: every real frame of ``tests/data/real`` (see its README).
  ``arc-bin/input-K`` and ``arc-bin/background-K`` are RealSense SR300 depth PNGs (depth
  scale 10000) with a 3 x 3 camera matrix; ``pcl/*.depth.png`` come with an
  ``.intrinsics.json`` that holds their depth scale; ``pcl/milk_cartoon_all_small_clorox`` is
  an organised PCD, read only where ``pypcd4`` is installed (``skelgrasp[clouds]``), and
  otherwise left out (the JSON names it under ``skipped``).
* ``hd-rendered-clutter``: 1280 x 720, the objects of the test renderer's clutter pile
  ``clutter_scene(0)`` (``skelgrasp.synthetic``) ray-cast for a RealSense D435-like camera
  (fx = fy = 920, cx = 639.5, cy = 359.5) over the table at 0.8 m, with the renderer's
  Kinect-like noise (``add_noise``, seed 0).
* ``hd-arc-bin-input-1``: 1280 x 720, the real ``arc-bin/input-1`` cropped to 640 x 360 around
  its centre and upsampled 2x with nearest neighbour; fx and fy doubled, cx and cy shifted by
  the crop and then mapped as ``(c + 0.5) * 2 - 0.5``.

Every frame also runs the same steps with the paper's k-d tree on the same grid
(``kdtree_same_grid``, which must give the same grasp). The paper's straightforward
implementation, a k-d tree radius search on the full-resolution cloud, takes about half a
minute per 640 x 480 frame: it runs only on the embedded samples (and on frame folders of at
most 640 x 480 named on the command line), never with ``--reference-runs 0``.

    OMP_NUM_THREADS=1 python benchmarks/speed.py [FRAME ...] [--runs 30] [--reference-runs 1]
                                                 [--out FILE.json] [--list]

The machine record names the C compiler the kernels were built with (``compiler``, as
Python's ``sysconfig`` has it; ``setup.py`` adds its own flags).

A FRAME is a frame folder (``depth.png`` + ``intrinsics.json``, as for ``skelgrasp detect``)
or the name of a default frame; without any, all default frames run.
"""

from __future__ import annotations

import os

from machine_info import cpu_name, single_threaded

single_threaded()  # before NumPy and OpenCV load: the figures are per core

import argparse  # noqa: E402
import gc  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import sysconfig  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from skelgrasp import DetectorConfig, GraspDetector  # noqa: E402
from skelgrasp.clock import STEPS  # noqa: E402
from skelgrasp.io import Frame, read_frame, read_frame_files  # noqa: E402
from skelgrasp.samples import sample_frames  # noqa: E402
from skelgrasp.steps.rectangles import fold_angle  # noqa: E402
from skelgrasp.strategies import STRATEGIES  # noqa: E402
from skelgrasp.types import CameraIntrinsics, Detection, Grasp  # noqa: E402

cv2.setNumThreads(1)
ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).parent / "results" / "speed.json"
REAL = ROOT / "tests" / "data" / "real"
TARGET_MS = 5.0
"""The target: a median total of at most this per frame, on one core."""
TARGET_HD_MS = 8.0
"""The target for a 1280 x 720 frame."""
REFERENCE_MAX_PIXELS = 640 * 480
"""Largest frame the full-resolution k-d tree reference runs on (about 30 s at this size)."""
HD = CameraIntrinsics(width=1280, height=720, fx=920.0, fy=920.0, cx=639.5, cy=359.5)
"""A RealSense D435-like depth camera at 1280 x 720."""
GROUPS = {"sample": "embedded samples", "real": "real frames", "hd": "1280 x 720 frames",
          "folder": "frame folders"}


@dataclass(frozen=True)
class BenchFrame:
    """A frame to time: its name, its group (see :data:`GROUPS`), and what it is."""

    name: str
    group: str
    about: str
    load: Callable[[], Frame]


# --------------------------------------------------------------------------- frames


def _sr300(folder: str, stem: str, intrinsics: str) -> Frame:
    """An ARC SR300 frame of ``tests/data/real/folder`` (depth in 0.1 mm)."""
    return read_frame_files(REAL / folder / f"{stem}.depth.png", REAL / folder / intrinsics,
                            depth_scale=10000, source=f"{folder}/{stem}")


def _arc_bin(stem: str) -> Frame:
    return _sr300("arc-bin", stem, f"camera-{stem.rsplit('-', 1)[1]}.intrinsics.txt")


def _pcl_png(stem: str) -> Frame:
    return read_frame_files(REAL / "pcl" / f"{stem}.depth.png",
                            REAL / "pcl" / f"{stem}.intrinsics.json", source=f"pcl/{stem}")


def _pcd(path: Path) -> Frame:
    from skelgrasp.io import frame_from_cloud

    return frame_from_cloud(path)


def _hd_rendered_clutter() -> Frame:
    from skelgrasp.synthetic import add_noise, clutter_scene, render

    scene = add_noise(render(clutter_scene(0).objects, HD, table_z=0.8), seed=0)
    return Frame(depth_m=scene.depth.astype(np.float32), intrinsics=HD, rgb=None,
                 source="hd-rendered-clutter")


def _hd_arc_bin_input_1() -> Frame:
    frame = _arc_bin("input-1")
    c = frame.intrinsics
    h, w = 360, 640
    top, left = (c.height - h) // 2, (c.width - w) // 2
    crop = frame.depth_m[top:top + h, left:left + w]
    depth = np.repeat(np.repeat(crop, 2, axis=0), 2, axis=1)
    intrinsics = CameraIntrinsics(width=2 * w, height=2 * h, fx=2 * c.fx, fy=2 * c.fy,
                                  cx=(c.cx - left + 0.5) * 2 - 0.5,
                                  cy=(c.cy - top + 0.5) * 2 - 0.5)
    return Frame(depth_m=np.ascontiguousarray(depth), intrinsics=intrinsics, rgb=None,
                 source="hd-arc-bin-input-1")


def _has_pypcd4() -> bool:
    try:
        import pypcd4  # noqa: F401
    except ImportError:
        return False
    return True


def default_frames() -> tuple[list[BenchFrame], dict[str, str]]:
    """The default frame set, and the frames left out with why."""
    frames = [BenchFrame(p.name, "sample", "rendered 640 x 480 sample (embedded)",
                         lambda p=p: read_frame(p)) for p in sample_frames()]
    skipped: dict[str, str] = {}
    for png in sorted((REAL / "arc-bin").glob("*.depth.png")):
        stem = png.name.removesuffix(".depth.png")
        frames.append(BenchFrame(f"arc-bin/{stem}", "real", "RealSense SR300, tote",
                                 lambda s=stem: _arc_bin(s)))
    for png in sorted((REAL / "arc-tote-dense").glob("*.depth.png")):
        stem = png.name.removesuffix(".depth.png")
        frames.append(BenchFrame(f"arc-tote-dense/{stem}", "real",
                                 "RealSense SR300, dense tote" if stem == "test-image"
                                 else "RealSense SR300, the same tote empty",
                                 lambda s=stem: _sr300("arc-tote-dense", s,
                                                          "test-camera-intrinsics.txt")))
    for png in sorted((REAL / "pcl").glob("*.depth.png")):
        stem = png.name.removesuffix(".depth.png")
        frames.append(BenchFrame(f"pcl/{stem}", "real", "PCL test data, depth PNG",
                                 lambda s=stem: _pcl_png(s)))
    for pcd in sorted((REAL / "pcl").glob("*.pcd")):
        name = f"pcl/{pcd.stem}"
        if not _has_pypcd4():
            skipped[name] = "pypcd4 not installed (pip install 'skelgrasp[clouds]')"
            continue
        frames.append(BenchFrame(name, "real", "PCL test data, organised PCD",
                                 lambda p=pcd: _pcd(p)))
    if not REAL.is_dir():
        skipped["real frames"] = f"{REAL} not found"
    frames.append(BenchFrame(
        "hd-rendered-clutter", "hd",
        "clutter_scene(0) re-rendered at 1280 x 720, fx = fy = 920, table at 0.8 m, noise",
        _hd_rendered_clutter))
    if (REAL / "arc-bin" / "input-1.depth.png").is_file():
        frames.append(BenchFrame(
            "hd-arc-bin-input-1", "hd",
            "arc-bin/input-1, centre 640 x 360 upsampled 2x (nearest) to 1280 x 720",
            _hd_arc_bin_input_1))
    else:
        skipped["hd-arc-bin-input-1"] = "arc-bin/input-1 not found"
    return frames, skipped


def chosen_frames(args: list[str]) -> tuple[list[BenchFrame], dict[str, str]]:
    """The default frames, or those named: frame folders or names of default frames."""
    defaults, skipped = default_frames()
    if not args:
        return defaults, skipped
    by_name = {f.name: f for f in defaults}
    chosen = []
    for arg in args:
        path = Path(arg)
        if path.is_dir():
            chosen.append(BenchFrame(path.name, "folder", f"frame folder {path}",
                                     lambda p=path: read_frame(p)))
        elif arg in by_name:
            chosen.append(by_name[arg])
        else:
            reason = skipped.get(arg, "neither a frame folder nor a default frame's name")
            raise SystemExit(f"speed.py: {arg}: {reason} (see --list)")
    return chosen, {}


# --------------------------------------------------------------------------- timing


def machine() -> dict[str, object]:
    """What the figures were measured on."""
    return {"cpu": cpu_name(), "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "opencv": cv2.__version__,
            "compiler": sysconfig.get_config_var("CC"),
            "threads": os.environ.get("OMP_NUM_THREADS"), "opencv_threads": cv2.getNumThreads(),
            "platform": platform.platform(), "load_avg_1min_start": _load()}


def _load() -> float | None:
    """The 1-minute load average: other processes on the cores inflate the figures."""
    try:
        return os.getloadavg()[0]
    except OSError:
        return None


def _reset_peak_rss() -> bool:
    """Start the peak resident memory afresh (Linux), so that loading and rendering the
    frames does not count; whether it could."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


def _peak_rss_mb(reset: bool) -> float:
    if reset:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def timed(detector: GraspDetector, frame: Frame, runs: int, warmup: int = 3
          ) -> tuple[Detection, dict[str, float], float]:
    """The detection, per-step medians (ms) and the p90 of the total over ``runs`` in a
    row (the k-d tree and reference runs, a few per frame)."""
    for _ in range(warmup):
        detector.detect(frame.depth_m)
    detections = [detector.detect(frame.depth_m) for _ in range(runs)]
    return (detections[-1], *_statistics([d.timings_ms for d in detections]))


def interleaved(detectors: list[tuple[GraspDetector, Frame]], runs: int, warmup: int = 3, *,
                bar: tqdm) -> list[dict[str, object]]:
    """Each detector's last grasp and reason and its timings over ``runs`` rounds, every round
    running every detector once: a machine that slows for a minute slows every frame's
    runs alike, not the frames that happened to run then."""
    for detector, frame in detectors:
        for _ in range(warmup):
            detector.detect(frame.depth_m)
    timings: list[list[dict[str, float]]] = [[] for _ in detectors]
    # Only the grasp and the reason are kept: the detections' views would count in the
    # peak memory, which is the detector's.
    last: list[tuple[Grasp | None, str]] = [(None, "")] * len(detectors)
    for _ in range(runs):
        for i, (detector, frame) in enumerate(detectors):
            detection = detector.detect(frame.depth_m)
            last[i] = (detection.grasp, detection.reason)
            timings[i].append(detection.timings_ms)
        bar.update()
    out = []
    for i in range(len(detectors)):
        medians, p90 = _statistics(timings[i])
        out.append({"grasp": last[i][0], "reason": last[i][1], "median_ms": medians,
                    "p90_total_ms": p90})
    return out


def _statistics(timings: list[dict[str, float]]) -> tuple[dict[str, float], float]:
    """Per-step medians and the p90 of the total."""
    medians = {k: statistics.median(t.get(k, 0.0) for t in timings) for k in (*STEPS, "total")}
    totals = sorted(t["total"] for t in timings)
    return medians, totals[min(len(totals) - 1, math.ceil(0.9 * len(totals)) - 1)]


def grasp_summary(grasp: Grasp | None) -> dict[str, object] | None:
    if grasp is None:
        return None
    rect = grasp.rect
    return {"center_px": list(rect.center_px), "angle_rad": rect.angle_rad,
            "position_m": list(grasp.pose.position_m)}


def compare(fast: Grasp | None, reference: Grasp | None) -> dict[str, object]:
    """How far the fast grasp lies from the reference's: centre (px), angle (deg)."""
    if fast is None or reference is None:
        return {"both_found": False, "same": fast == reference}
    a, b = fast.rect, reference.rect
    return {
        "both_found": True,
        "same": fast == reference,
        "centre_px": math.hypot(a.center_px[0] - b.center_px[0],
                                a.center_px[1] - b.center_px[1]),
        "angle_deg": abs(math.degrees(float(fold_angle(a.angle_rad - b.angle_rad)))),
    }


def wants_reference(frame: BenchFrame, loaded: Frame) -> bool:
    """The full-resolution reference: the samples, and small frame folders named."""
    c = loaded.intrinsics
    return frame.group == "sample" or (
        frame.group == "folder" and c.width * c.height <= REFERENCE_MAX_PIXELS)


def run(frames: list[BenchFrame], runs: int, reference_runs: int,
        skipped: dict[str, str] | None = None) -> dict[str, object]:
    results: dict[str, object] = {"machine": machine(), "runs": runs, "target_ms": TARGET_MS,
                                  "frames": {}, "skipped": dict(skipped or {})}
    loaded = [f.load() for f in frames]
    gc.collect()
    reset = _reset_peak_rss()
    referenced = [reference_runs > 0 and wants_reference(f, frame)
                  for f, frame in zip(frames, loaded, strict=True)]
    work = runs + len(loaded) + sum(referenced)
    bar = tqdm(total=work, desc="speed", unit="step")
    bar.set_postfix_str(f"{len(loaded)} frames x {len(STRATEGIES)} strategies, round by round")
    jobs = [(bench, frame, name) for bench, frame in zip(frames, loaded, strict=True)
            for name in STRATEGIES]
    measured = interleaved(
        [(GraspDetector(frame.intrinsics, strategy=name), frame) for _, frame, name in jobs],
        runs, bar=bar)
    fast: dict[str, Grasp | None] = {}
    for (bench, frame, name), m in zip(jobs, measured, strict=True):
        entry = results["frames"].setdefault(bench.name, {
            "group": bench.group, "about": bench.about,
            "size": [frame.intrinsics.width, frame.intrinsics.height],
            "valid_depth_fraction": float(np.mean(frame.depth_m > 0))})
        entry[name] = {"median_ms": m["median_ms"], "p90_total_ms": m["p90_total_ms"],
                       "grasp": grasp_summary(m["grasp"]), "reason": m["reason"]}
        if name == "skeleton":
            fast[bench.name] = m["grasp"]
    for bench, frame in zip(frames, loaded, strict=True):
        bar.set_postfix_str(f"{bench.name} (k-d tree)")
        # The same steps with the paper's k-d tree on the same grid: identical by design.
        kdtree = GraspDetector(frame.intrinsics, config=DetectorConfig(neighbour_search="kdtree"))
        detection, medians, _ = timed(kdtree, frame, max(3, runs // 10), warmup=1)
        results["frames"][bench.name]["kdtree_same_grid"] = {
            "median_ms": medians, **compare(fast[bench.name], detection.grasp)}
        bar.update()
    # Before the reference runs, which need far more memory than the detector itself.
    results["peak_rss_mb_fast"] = _peak_rss_mb(reset)
    results["peak_rss_excludes_loading"] = reset
    for bench, frame, ref in zip(frames, loaded, referenced, strict=True):
        if not ref:
            continue
        bar.set_postfix_str(f"{bench.name} (reference)")
        entry = results["frames"][bench.name]
        full = GraspDetector(frame.intrinsics, config=DetectorConfig(
            stride_px=1, neighbour_search="kdtree"))
        detection, medians, _ = timed(full, frame, reference_runs, warmup=0)
        entry["reference_full_kdtree"] = {
            "median_ms": medians, "grasp": grasp_summary(detection.grasp),
            "speedup": medians["total"] / entry["skeleton"]["median_ms"]["total"],
            **compare(fast[bench.name], detection.grasp)}
        bar.update()
    bar.close()
    results["machine"]["load_avg_1min_end"] = _load()
    results["summary"] = summary(results)
    return results


def summary(results: dict[str, object]) -> dict[str, object]:
    """Medians of the per-frame median totals (skeleton strategy) over groups of frames."""
    frames = results["frames"]
    totals = {name: e["skeleton"]["median_ms"]["total"] for name, e in frames.items()}
    groups = {
        "all": list(totals),
        "real": [n for n, e in frames.items() if e["group"] == "real"],
        "hd_1280x720": [n for n, e in frames.items() if e["size"] == [1280, 720]],
    }
    worst = max(totals, key=totals.get) if totals else None
    target = {n: TARGET_HD_MS if frames[n]["size"] == [1280, 720] else TARGET_MS
              for n in totals}
    return {
        "target_ms": TARGET_MS,
        "target_hd_ms": TARGET_HD_MS,
        "median_of_median_totals_ms": {
            g: statistics.median(totals[n] for n in names) if names else None
            for g, names in groups.items()},
        "frames": {g: len(names) for g, names in groups.items()},
        "max_median_total_ms": totals[worst] if worst else None,
        "max_median_total_frame": worst,
        "frames_within_target": sum(t <= target[n] for n, t in totals.items()),
        "all_within_target": bool(totals) and all(t <= target[n] for n, t in totals.items()),
    }


# --------------------------------------------------------------------------- report


def table(results: dict[str, object]) -> str:
    """A Markdown table of the per-step medians of the skeleton strategy, and the rest."""
    header = ["frame", "size", *STEPS, "total", "p90", "centroid", "major_axis",
              "k-d tree same grid", "k-d tree (full res)", "speed-up", "grasp vs reference"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, entry in results["frames"].items():
        fast = entry["skeleton"]["median_ms"]
        same = entry["kdtree_same_grid"]
        ref = entry.get("reference_full_kdtree")
        delta = "-"
        if ref and ref["both_found"]:
            delta = f"{ref['centre_px']:.1f} px, {ref['angle_deg']:.1f} deg"
        elif ref:
            delta = "same (none)" if ref["same"] else "one found none"
        row = [name, "x".join(map(str, entry["size"])),
               *(f"{fast.get(s, 0.0):.2f}" for s in STEPS), f"**{fast['total']:.2f}**",
               f"{entry['skeleton']['p90_total_ms']:.2f}",
               f"{entry['centroid']['median_ms']['total']:.2f}",
               f"{entry['major_axis']['median_ms']['total']:.2f}",
               f"{same['median_ms']['total']:.1f} ({'same' if same['same'] else 'DIFFERS'})",
               f"{ref['median_ms']['total']:.0f}" if ref else "-",
               f"{ref['speedup']:.0f}x" if ref else "-", delta]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def summary_lines(results: dict[str, object]) -> list[str]:
    s = results["summary"]

    def fig(group: str) -> str:
        value = s["median_of_median_totals_ms"][group]
        n = s["frames"][group]
        return f"{value:.2f} ms ({n} frames)" if value is not None else "n/a (0 frames)"

    lines = [
        f"median of the per-frame median totals: all {fig('all')}, real {fig('real')}, "
        f"1280x720 {fig('hd_1280x720')}",
        f"max per-frame median total: {s['max_median_total_ms']:.2f} ms "
        f"({s['max_median_total_frame']}); target <= {TARGET_MS:.0f} ms per frame "
        f"({TARGET_HD_MS:.0f} ms at 1280x720) on one core: met on "
        f"{s['frames_within_target']} of {s['frames']['all']} frames",
    ]
    for name, why in results.get("skipped", {}).items():
        lines.append(f"left out: {name}: {why}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("frames", nargs="*", metavar="FRAME",
                        help="frame folders or default frames' names (default: all default "
                             "frames, see --list)")
    parser.add_argument("--runs", type=int, default=30, help="timed runs per frame (>= 20)")
    parser.add_argument("--reference-runs", type=int, default=1,
                        help="runs of the full-resolution k-d tree reference, on the embedded "
                             "samples only (0: skip)")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--list", action="store_true", help="list the default frames and exit")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error(f"--runs must be at least 1, got {args.runs}")
    frames, skipped = chosen_frames(args.frames)
    if args.list:
        for f in frames:
            print(f"{f.name}\t{f.group}\t{f.about}")
        for name, why in skipped.items():
            print(f"{name}\tleft out\t{why}")
        return
    started = time.time()
    results = run(frames, args.runs, args.reference_runs, skipped)
    results["wall_s"] = time.time() - started
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(table(results))
    print()
    for line in summary_lines(results):
        print(line)
    rss = "excluding" if results["peak_rss_excludes_loading"] else "including"
    print(f"peak RSS (fast detector, {rss} loading the frames): "
          f"{results['peak_rss_mb_fast']:.0f} MB; machine: {results['machine']['cpu']}, "
          f"{results['machine']['threads']} thread(s), {results['machine']['cores']} cores")
    m = results["machine"]
    if m["load_avg_1min_start"] is not None:
        busy = max(m["load_avg_1min_start"], m["load_avg_1min_end"] or 0) > (m["cores"] or 1)
        print(f"load average (1 min) at start and end: {m['load_avg_1min_start']:.2f}, "
              f"{m['load_avg_1min_end']:.2f}" + (" (busier than the cores: the figures are "
                                                 "inflated)" if busy else ""))
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
