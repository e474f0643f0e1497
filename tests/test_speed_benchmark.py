"""The speed benchmark script runs and writes its figures (it is not a timed test)."""

import json
import os
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).parents[1] / "benchmarks" / "speed.py"


def test_speed_benchmark_writes_per_step_medians(tmp_path):
    out = tmp_path / "speed.json"
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    result = subprocess.run(
        [sys.executable, str(SCRIPT), "--runs", "2", "--reference-runs", "0", "--out", str(out)],
        capture_output=True, text=True, check=False, env=env)
    assert result.returncode == 0, result.stderr
    figures = json.loads(out.read_text())
    assert set(figures["frames"]) == {"clutter", "isolated", "nonconvex"}
    entry = figures["frames"]["clutter"]
    assert {"cloud", "boundary", "contour", "selection", "total"} <= set(
        entry["skeleton"]["median_ms"])
    # The grid search and the paper's k-d tree on the same grid agree exactly.
    assert entry["kdtree_same_grid"]["same"] is True
    assert figures["machine"]["threads"] == "1"
    assert "| clutter |" in result.stdout
