"""The speed benchmark script runs and writes its figures (it is not a timed test); the
detections checker tells a change that keeps every detection from one that does not."""

import json
import os
import subprocess
import sys
from pathlib import Path

from helpers.optional import require

from skelgrasp.clock import STEPS
from skelgrasp.samples import sample_frames

require("tqdm", "the benchmarks need the dev extra's tqdm")

SCRIPT = Path(__file__).parents[1] / "benchmarks" / "speed.py"
SAME = Path(__file__).parents[1] / "benchmarks" / "same_detections.py"
COMPARE = Path(__file__).parents[1] / "benchmarks" / "speed_compare.py"
REAL = Path(__file__).parent / "data" / "real"
HD = {"hd-rendered-clutter", "hd-arc-bin-input-1"}
PCD = {f"pcl/{p.stem}" for p in (REAL / "pcl").glob("*.pcd")}


def real_frames() -> set[str]:
    """Every real frame of tests/data/real, the PCD ones only where pypcd4 is installed."""
    names = {f"{folder}/{p.name.removesuffix('.depth.png')}"
             for folder in ("arc-bin", "arc-tote-dense", "pcl")
             for p in (REAL / folder).glob("*.depth.png")}
    try:
        import pypcd4  # noqa: F401
    except ImportError:
        return names
    return names | PCD


def bench(tmp_path: Path, *args: str) -> tuple[dict, str]:
    out = tmp_path / "speed.json"
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    result = subprocess.run(
        [sys.executable, str(SCRIPT), *args, "--runs", "2", "--reference-runs", "0",
         "--out", str(out)], capture_output=True, text=True, check=False, env=env)
    assert result.returncode == 0, result.stderr
    return json.loads(out.read_text()), result.stdout


def test_speed_benchmark_writes_per_step_medians_on_every_default_frame(tmp_path):
    figures, stdout = bench(tmp_path)
    samples = {p.name for p in sample_frames()}
    real = real_frames()
    assert samples == {"clutter", "isolated", "nonconvex"}
    assert len(real) >= 8
    assert set(figures["frames"]) == samples | real | HD
    for name in PCD - real:
        assert "pypcd4" in figures["skipped"][name]
    for name, entry in figures["frames"].items():
        assert set(STEPS) | {"total"} <= set(entry["skeleton"]["median_ms"]), name
        for strategy in ("centroid", "major_axis"):
            assert entry[strategy]["median_ms"]["total"] > 0, (name, strategy)
        assert "same" in entry["kdtree_same_grid"], name
        assert "reference_full_kdtree" not in entry, name  # --reference-runs 0
        assert entry["group"] == ("sample" if name in samples else
                                  "real" if name in real else "hd"), name
        assert f"| {name} |" in stdout
    for name in HD:
        assert figures["frames"][name]["size"] == [1280, 720]
        assert figures["frames"][name]["valid_depth_fraction"] > 0.5
    for name in samples | real:
        assert figures["frames"][name]["size"] == [640, 480]
    # The grid search and the paper's k-d tree on the same grid agree exactly.
    for name in samples:
        assert figures["frames"][name]["kdtree_same_grid"]["same"] is True, name

    summary = figures["summary"]
    assert summary["target_ms"] == 5 and summary["target_hd_ms"] == 8
    assert summary["frames"] == {"all": len(samples | real | HD), "real": len(real),
                                 "hd_1280x720": 2}
    totals = {n: e["skeleton"]["median_ms"]["total"] for n, e in figures["frames"].items()}
    medians = summary["median_of_median_totals_ms"]
    assert set(medians) == {"all", "real", "hd_1280x720"}
    assert min(totals.values()) <= medians["all"] <= max(totals.values())
    assert min(totals[n] for n in real) <= medians["real"] <= max(totals[n] for n in real)
    assert min(totals[n] for n in HD) <= medians["hd_1280x720"] <= max(totals[n] for n in HD)
    assert summary["max_median_total_ms"] == max(totals.values())
    assert totals[summary["max_median_total_frame"]] == max(totals.values())
    assert "median of the per-frame median totals" in stdout
    assert "max per-frame median total" in stdout
    assert figures["machine"]["threads"] == "1"
    assert figures["machine"]["cpu"]
    # Each frame is held to its own target: 8 ms at 1280 x 720, 5 ms otherwise.
    within = sum(t <= (8.0 if n in HD else 5.0) for n, t in totals.items())
    assert summary["frames_within_target"] == within


def test_speed_benchmark_takes_frame_folders_and_frame_names(tmp_path):
    folder = next(p for p in sample_frames() if p.name == "isolated")
    figures, stdout = bench(tmp_path, str(folder), "hd-arc-bin-input-1")
    assert list(figures["frames"]) == ["isolated", "hd-arc-bin-input-1"]
    assert figures["frames"]["isolated"]["group"] == "folder"
    assert figures["frames"]["hd-arc-bin-input-1"]["size"] == [1280, 720]
    assert figures["summary"]["frames"] == {"all": 2, "real": 0, "hd_1280x720": 1}
    assert figures["summary"]["median_of_median_totals_ms"]["real"] is None
    assert "| isolated |" in stdout


def test_the_same_detections_compare_equal_and_a_changed_one_is_named(tmp_path):
    saved = tmp_path / "before.json"
    run = [sys.executable, str(SAME)]
    assert subprocess.run([*run, "--save", str(saved)], capture_output=True, text=True,
                          check=False).returncode == 0
    before = json.loads(saved.read_text())
    # Every default frame (the PCD one where pypcd4 is installed), 3 strategies, top_k 1, 3.
    assert len(before) >= 6 * 13
    same = subprocess.run([*run, "--compare", str(saved)], capture_output=True, text=True,
                          check=False)
    assert same.returncode == 0, same.stdout + same.stderr
    assert f"{len(before)} detections compared, 0 differ" in same.stdout
    before["clutter skeleton top_k=1"]["grasps"][0][0] += 1.0
    del before["isolated centroid top_k=3"]["objects"][0]["best"]
    saved.write_text(json.dumps(before))
    changed = subprocess.run([*run, "--compare", str(saved)], capture_output=True,
                             text=True, check=False)
    assert changed.returncode == 1
    assert "differs: clutter skeleton top_k=1 (grasps)" in changed.stdout
    assert "differs: isolated centroid top_k=3 (objects)" in changed.stdout
    assert f"{len(before)} detections compared, 2 differ" in changed.stdout
    missing = subprocess.run([*run, "--compare", str(tmp_path / "none.json")],
                             capture_output=True, text=True, check=False)
    assert missing.returncode == 2 and "none.json: no such file" in missing.stderr


def test_two_trees_are_timed_side_by_side_and_a_commit_matches_itself(tmp_path):
    out = tmp_path / "compare.json"
    result = subprocess.run(
        [sys.executable, str(COMPARE), "HEAD", "--runs", "1", "--out", str(out)],
        capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    # HEAD's kernels are this checkout's, built by its install: that build serves both.
    assert "HEAD: the kernels are this tree's, its build copied" in result.stderr
    figures = json.loads(out.read_text())
    assert set(figures["frames"]) == {p.name for p in sample_frames()} | real_frames() | HD
    for name, entry in figures["frames"].items():
        # HEAD's own code, timed in another process: the same grasp, exactly.
        assert entry["same_grasp"] is True, name
        assert entry["HEAD"] > 0 and entry["this tree"] > 0, name
        assert f"| {name} |" in result.stdout
    assert figures["runs"] == 1
    assert figures["geometric_mean_ratio"] > 0
    assert "median of the per-frame medians" in result.stdout
    unknown = subprocess.run([sys.executable, str(COMPARE), "no-such-rev", "--out",
                              str(tmp_path / "x.json")], capture_output=True, text=True,
                             check=False)
    assert unknown.returncode == 1
    assert unknown.stderr.strip().startswith("speed_compare.py: no-such-rev:")
    assert "Traceback" not in unknown.stderr and not (tmp_path / "x.json").exists()


COPIED = """
import json, sys
sys.path.insert(0, sys.argv[1])
from pathlib import Path
from speed_compare import copied_kernels
print(json.dumps(copied_kernels(Path(sys.argv[2]), Path(sys.argv[3]))))
"""


def test_a_commit_takes_this_trees_build_only_where_its_kernels_are_the_same(tmp_path):
    import sysconfig

    suffix = sysconfig.get_config_var("EXT_SUFFIX")

    def tree(root: Path, kernel: str = "a", shared: str = "s", module: bool = True) -> Path:
        package = root / "src" / "skelgrasp" / "view"
        package.mkdir(parents=True)
        (root / "setup.py").write_text("setup()\n")
        (package / "_k.pyx").write_text(f"def k(): return '{kernel}'\n")
        (root / "src" / "skelgrasp" / "_s.pxd").write_text(f"# {shared}\n")
        if module:
            (package / f"_k{suffix}").write_bytes(b"built")
        return root

    def copied(commit: Path, ours: Path) -> bool:
        result = subprocess.run([sys.executable, "-c", COPIED, str(COMPARE.parent),
                                 str(commit), str(ours)], capture_output=True, text=True,
                                check=False)
        assert result.returncode == 0, result.stderr
        return json.loads(result.stdout)

    ours = tree(tmp_path / "ours")
    built = ours / "src" / "skelgrasp" / "view" / f"_k{suffix}"
    same = tree(tmp_path / "same", module=False)
    assert copied(same, ours)
    assert (same / "src" / "skelgrasp" / "view" / f"_k{suffix}").read_bytes() == b"built"
    # Another kernel, another shared declaration, another setup.py, a kernel more: built.
    assert not copied(tree(tmp_path / "kernel", kernel="b", module=False), ours)
    assert not copied(tree(tmp_path / "shared", shared="t", module=False), ours)
    other_setup = tree(tmp_path / "setup", module=False)
    (other_setup / "setup.py").write_text("setup(ext_modules=[])\n")
    assert not copied(other_setup, ours)
    more = tree(tmp_path / "more", module=False)
    (more / "src" / "skelgrasp" / "_m.pyx").write_text("\n")
    assert not copied(more, ours)
    for root in ("kernel", "shared", "setup", "more"):
        assert not list((tmp_path / root).rglob(f"*{suffix}"))
    # This tree's build older than a declaration it depends on (edited since): stale.
    stamp = built.stat().st_mtime
    os.utime(ours / "src" / "skelgrasp" / "_s.pxd", (stamp + 10, stamp + 10))
    assert not copied(tree(tmp_path / "stale", module=False), ours)
    built.unlink()
    assert not copied(tree(tmp_path / "unbuilt", module=False), ours)

