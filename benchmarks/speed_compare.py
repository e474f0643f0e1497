"""Speed of this tree against another commit, on the same machine at the same time.

``speed.py``'s figures follow the machine: a shared one changes speed by up to 2x within
minutes, so two commits timed one after the other are not comparable. This script times
both side by side. A worker process for each tree (the other commit's ``src`` taken with
``git archive``) holds a detector for every default frame of ``speed.py`` (``skeleton``,
default configuration); the workers run one detection each in turn, frame by frame, round
after round, the first of each pair alternating. It prints both medians per frame, the
median over the frames, the geometric mean over the frames of the ratio of the two, and
whether each frame's grasp is the same (an exact comparison of its rectangle and position),
and writes ``benchmarks/results/speed_compare.json``. Two copies of one commit agree to
within about 2 % per frame and 1.5 % on the median here.

    OMP_NUM_THREADS=1 python benchmarks/speed_compare.py REV [--runs 30] [--out FILE.json]

The other commit must have ``speed.py``'s frame readers (any commit since the real frames
were added); its Cython kernels are built (Cython from the ``dev`` extra) into the temporary
copy before the timing starts (an older commit's numba loops, where numba is installed,
compile in the untimed detections). Where the commit's kernels are this tree's (the same
``_*.pyx``, ``_*.pxd`` and ``setup.py``) and this tree's build of them is fresh, that build
is copied in place of a second one of the same files (it says so).
"""

from __future__ import annotations

import os

from machine_info import cpu_name, single_threaded

single_threaded()  # before NumPy and OpenCV load: the figures are per core

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import shutil  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import sysconfig  # noqa: E402
import tarfile  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from io import BytesIO  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).parent / "results" / "speed_compare.json"
WARMUP = 2
"""Untimed detections per frame and worker before the rounds (caches, compiled loops)."""
PIN_ENV = "SPEED_COMPARE_CPU"
"""Both workers run on this one CPU (Linux): the cores of a shared machine differ in speed
by more than the changes measured (10 % and more, measured here), and each worker would
otherwise keep to a core of its own."""


def worker() -> None:
    """One tree's side: a detector per default frame, one timed detection per request."""
    if PIN_ENV in os.environ:
        os.sched_setaffinity(0, {int(os.environ[PIN_ENV])})
    import cv2
    from speed import default_frames

    from skelgrasp import GraspDetector

    cv2.setNumThreads(1)
    frames, _ = default_frames()
    loaded = [f.load() for f in frames]
    detectors = [GraspDetector(frame.intrinsics) for frame in loaded]
    for detector, frame in zip(detectors, loaded, strict=True):
        for _ in range(WARMUP):
            detector.detect(frame.depth_m)
    print(json.dumps([f.name for f in frames]), flush=True)
    for line in sys.stdin:
        i = int(line)
        start = time.perf_counter()
        detection = detectors[i].detect(loaded[i].depth_m)
        ms = (time.perf_counter() - start) * 1e3
        grasp = detection.grasp
        key = None if grasp is None else [*grasp.rect.center_px, grasp.rect.angle_rad,
                                          grasp.rect.length_px, *grasp.pose.position_m]
        print(json.dumps({"ms": ms, "grasp": key}), flush=True)


class Worker:
    """A worker process for the tree whose package is in ``src``."""

    def __init__(self, src: Path) -> None:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(src), str(Path(__file__).parent)]))
        if hasattr(os, "sched_getaffinity"):
            env[PIN_ENV] = str(max(os.sched_getaffinity(0)))
        self.process = subprocess.Popen(
            [sys.executable, __file__, "--worker"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, text=True, env=env, cwd=ROOT)
        line = self.process.stdout.readline()
        if not line:
            raise SystemExit(f"speed_compare.py: the worker for {src} did not start")
        self.frames: list[str] = json.loads(line)

    def detect(self, i: int) -> dict[str, object]:
        self.process.stdin.write(f"{i}\n")
        self.process.stdin.flush()
        return json.loads(self.process.stdout.readline())

    def close(self) -> None:
        self.process.stdin.close()
        self.process.wait()


def archived_src(rev: str, into: Path) -> Path:
    """The ``src`` folder of commit ``rev``, extracted under ``into``, its compiled kernels
    (``_*.pyx``, where the commit has them) built in place with its own ``setup.py``."""
    listed = subprocess.run(["git", "-C", str(ROOT), "ls-tree", "--name-only", rev,
                             "setup.py", "pyproject.toml"], capture_output=True, text=True,
                            check=False).stdout.split()
    result = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev, "src",
                             *listed], capture_output=True, check=False)
    if result.returncode != 0:
        raise SystemExit(f"speed_compare.py: {rev}: {result.stderr.decode().strip()}")
    with tarfile.open(fileobj=BytesIO(result.stdout)) as tar:
        tar.extractall(into, filter="data")
    if "setup.py" in listed and any((into / "src").rglob("_*.pyx")):
        if copied_kernels(into):
            print(f"speed_compare.py: {rev}: the kernels are this tree's, its build copied",
                  file=sys.stderr)
            return into / "src"
        built = subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--inplace"],
                               cwd=into, capture_output=True, text=True, check=False)
        if built.returncode != 0:
            raise SystemExit(f"speed_compare.py: {rev}: its kernels do not build: "
                             f"{built.stderr.strip().splitlines()[-1:]}")
    return into / "src"


def copied_kernels(into: Path, tree: Path = ROOT) -> bool:
    """Whether the extracted commit at ``into`` has this ``tree``'s kernels (the same
    ``setup.py``, ``_*.pyx`` and ``_*.pxd`` files) and the tree's build of them is fresh
    (each module newer than its ``_*.pyx`` and every ``_*.pxd``, as the build's own test
    has it); if so, the tree's modules are copied beside the commit's sources, in place of
    a build of the same files."""
    theirs, ours = into / "src", tree / "src"
    if (into / "setup.py").read_bytes() != (tree / "setup.py").read_bytes():
        return False
    sources = {p.relative_to(ours): p for pattern in ("_*.pyx", "_*.pxd")
               for p in ours.rglob(pattern)}
    if {p.relative_to(theirs) for pattern in ("_*.pyx", "_*.pxd")
            for p in theirs.rglob(pattern)} != set(sources) or any(
            (theirs / name).read_bytes() != path.read_bytes()
            for name, path in sources.items()):
        return False
    suffix = sysconfig.get_config_var("EXT_SUFFIX")
    shared = max((p.stat().st_mtime for p in ours.rglob("_*.pxd")), default=0.0)
    modules = {pyx: pyx.with_name(pyx.stem + suffix) for pyx in ours.rglob("_*.pyx")}
    if not all(module.is_file()
               and module.stat().st_mtime > max(pyx.stat().st_mtime, shared)
               for pyx, module in modules.items()):
        return False
    for module in modules.values():
        shutil.copyfile(module, theirs / module.relative_to(ours))
    return True


def compare(rev: str, runs: int) -> dict[str, object]:
    from tqdm import tqdm

    with tempfile.TemporaryDirectory() as tmp:
        workers = {rev: Worker(archived_src(rev, Path(tmp))), "this tree": Worker(ROOT / "src")}
        frames = workers["this tree"].frames
        if workers[rev].frames != frames:
            raise SystemExit(f"speed_compare.py: {rev} reads other default frames")
        times = {name: [[] for _ in frames] for name in workers}
        grasps: dict[str, list[object]] = {name: [None] * len(frames) for name in workers}
        order = list(workers)
        for r in tqdm(range(runs), desc="rounds", unit="round"):
            for i in range(len(frames)):
                for name in order if (r + i) % 2 == 0 else order[::-1]:
                    reply = workers[name].detect(i)
                    times[name][i].append(reply["ms"])
                    grasps[name][i] = reply["grasp"]
        for w in workers.values():
            w.close()
    medians = {name: [statistics.median(t) for t in per] for name, per in times.items()}
    return {
        "machine": {"cpu": cpu_name(), "cores": os.cpu_count(),
                    "python": platform.python_version()},
        "rev": rev, "runs": runs,
        "frames": {frame: {name: medians[name][i] for name in workers}
                   | {"same_grasp": grasps[rev][i] == grasps["this tree"][i]}
                   for i, frame in enumerate(frames)},
        "median_of_median_totals_ms": {name: statistics.median(m)
                                       for name, m in medians.items()},
        # The change frame by frame, summarised: the median over frames can move by
        # which frames happen to sit in the middle.
        "geometric_mean_ratio": statistics.geometric_mean(
            new / old for new, old in zip(medians["this tree"], medians[rev], strict=True)),
    }


def table(results: dict[str, object]) -> str:
    rev = results["rev"]
    lines = [f"| frame | {rev} | this tree | change | same grasp |", "|---|---|---|---|---|"]
    for frame, entry in results["frames"].items():
        old, new = entry[rev], entry["this tree"]
        lines.append(f"| {frame} | {old:.2f} | {new:.2f} | {100 * (new - old) / old:+.1f} % | "
                     f"{'yes' if entry['same_grasp'] else 'no'} |")
    summary = results["median_of_median_totals_ms"]
    lines.append(f"\nmedian of the per-frame medians: {rev} {summary[rev]:.2f} ms, this tree "
                 f"{summary['this tree']:.2f} ms ({results['runs']} rounds); this tree's time over "
                 f"{rev}'s, geometric mean over the frames: {results['geometric_mean_ratio']:.3f}")
    return "\n".join(lines)


def main() -> None:
    if sys.argv[1:] == ["--worker"]:
        worker()
        return
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rev", help="the commit to compare with (e.g. HEAD~3, a hash)")
    parser.add_argument("--runs", type=int, default=30, help="rounds (default 30)")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be at least 1")
    results = compare(args.rev, args.runs)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1) + "\n")
    print(table(results))
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
