"""The speed benchmark script runs and writes its figures (it is not a timed test)."""

import json
import os
import subprocess
import sys
from pathlib import Path

from skelgrasp.cli import sample_frames
from skelgrasp.detector import STEPS

SCRIPT = Path(__file__).parents[1] / "benchmarks" / "speed.py"
REAL = Path(__file__).parent / "data" / "real"
HD = {"hd-rendered-clutter", "hd-arc-bin-input-1"}
PCD = {f"pcl/{p.stem}" for p in (REAL / "pcl").glob("*.pcd")}


def real_frames() -> set[str]:
    """Every real frame of tests/data/real, the PCD ones only where pypcd4 is installed."""
    names = {f"{folder}/{p.name.removesuffix('.depth.png')}"
             for folder in ("arc-bin", "pcl") for p in (REAL / folder).glob("*.depth.png")}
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
    assert summary["target_ms"] == 10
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


def test_speed_benchmark_takes_frame_folders_and_frame_names(tmp_path):
    folder = next(p for p in sample_frames() if p.name == "isolated")
    figures, stdout = bench(tmp_path, str(folder), "hd-arc-bin-input-1")
    assert list(figures["frames"]) == ["isolated", "hd-arc-bin-input-1"]
    assert figures["frames"]["isolated"]["group"] == "folder"
    assert figures["frames"]["hd-arc-bin-input-1"]["size"] == [1280, 720]
    assert figures["summary"]["frames"] == {"all": 2, "real": 0, "hd_1280x720": 1}
    assert figures["summary"]["median_of_median_totals_ms"]["real"] is None
    assert "| isolated |" in stdout
