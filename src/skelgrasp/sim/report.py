"""What a benchmark writes: ``results.json``, ``attempts.csv``, ``summary.md``, plots, frames.

``results.json`` = ``{"config": {...}, "scenarios": {SCENARIO: {"strategies": {NAME: {...}}}}}``
with, per strategy: attempts, successes, success_rate, objects, cleared, cleared_rate,
by_object, failures (count per reason), latency_ms_median, motion_s, picks_per_hour and
invalid_rounds. Rates are fractions in [0, 1]; attempts of invalid rounds (physics
blow-ups) are left out of them. ``picks_per_hour`` is successes per hour of the arm's
motion (``Attempt.motion_s``, every attempt's, failures included).
"""

from __future__ import annotations

import csv
import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from skelgrasp.sim.benchmark import BenchmarkConfig, RoundResult, iter_attempts
from skelgrasp.sim.episode import FAILURES, SUCCESS
from skelgrasp.sim.objects import Skipped
from skelgrasp.sim.scenes import SCENARIOS

PAPER = {"isolated": {"skeleton": 0.8816}, "clutter": {"skeleton": 0.7703}}
"""The paper's grasp accuracy (Section IV-D-1); it gives no figures for the baselines."""


def _rate(num: int, den: int) -> float:
    return num / den if den else 0.0


def summarise(results: list[RoundResult]) -> dict[str, Any]:
    """The ``scenarios`` part of ``results.json``."""
    out: dict[str, Any] = {}
    for scenario in SCENARIOS:
        mine = [r for r in results if r.job.scenario == scenario]
        if not mine:
            continue
        strategies: dict[str, Any] = {}
        for strategy in dict.fromkeys(r.job.strategy for r in mine):
            rounds = [r for r in mine if r.job.strategy == strategy]
            valid = [r for r in rounds if r.valid]
            attempts = [a for _, a in iter_attempts(valid)]
            successes = sum(a.outcome == SUCCESS for a in attempts)
            by_object: dict[str, dict[str, Any]] = {}
            for r in valid:
                for name in r.objects:
                    entry = by_object.setdefault(name, {"placed": 0, "cleared": 0, "attempts": 0,
                                                        "successes": 0})
                    entry["placed"] += 1
                    entry["cleared"] += r.cleared.count(name) > 0
            for a in attempts:
                if a.object in by_object:
                    by_object[a.object]["attempts"] += 1
                    by_object[a.object]["successes"] += a.outcome == SUCCESS
            for entry in by_object.values():
                entry["success_rate"] = _rate(entry["successes"], entry["attempts"])
            non_convex = {n for r in valid for n in r.non_convex}
            by_shape = {}
            for shape, members in (("non_convex", non_convex),
                                   ("convex", set(by_object) - non_convex)):
                count = {k: sum(by_object[n][k] for n in members)
                         for k in ("placed", "cleared", "attempts", "successes")}
                by_shape[shape] = {**count,
                                   "success_rate": _rate(count["successes"], count["attempts"]),
                                   "cleared_rate": _rate(count["cleared"], count["placed"])}
            objects = sum(len(r.objects) for r in valid)
            cleared = sum(len(r.cleared) for r in valid)
            latencies = [a.latency_ms for a in attempts]
            motion_s = sum(a.motion_s for a in attempts)
            strategies[strategy] = {
                "rounds": len(rounds),
                "attempts": len(attempts),
                "successes": successes,
                "success_rate": _rate(successes, len(attempts)),
                "objects": objects,
                "cleared": cleared,
                "cleared_rate": _rate(cleared, objects),
                "by_object": dict(sorted(by_object.items())),
                "by_shape": by_shape,
                "failures": {f: sum(a.outcome == f for a in attempts) for f in FAILURES},
                "latency_ms_median": float(np.median(latencies)) if latencies else 0.0,
                "motion_s": round(motion_s, 3),
                "picks_per_hour": round(_rate(3600 * successes, motion_s), 1),
                "invalid_rounds": len(rounds) - len(valid),
                "invalid": [f"round {r.job.index}: {r.end}" for r in rounds if not r.valid],
            }
        out[scenario] = {"strategies": strategies}
    return out


def config_record(config: BenchmarkConfig, workers: int, skipped: tuple[Skipped, ...],
                  wall_s: float) -> dict[str, Any]:
    """The ``config`` part of ``results.json``: what fixes the numbers, and the run's cost.

    Parameters
    ----------
    config : BenchmarkConfig
        What fixes the numbers.
    workers : int
        The processes the run used.
    skipped : tuple of Skipped
        The meshes left out.
    wall_s : float, seconds
        The run's wall time.

    Returns
    -------
    dict
        JSON-ready: the config's fields, ``workers``, ``wall_time_s`` and ``skipped_meshes``.
    """
    record = asdict(config)
    record["plans"] = [asdict(p) for p in config.plans]
    record["gripper"] = asdict(config.gripper_spec)
    record["frames_dir"] = str(config.frames_dir) if config.frames_dir else None
    record.update(workers=workers, wall_time_s=round(wall_s, 1),
                  skipped_meshes=[asdict(s) for s in skipped])
    return record


def write_csv(path: Path, results: list[RoundResult]) -> None:
    """One row per attempt."""
    columns = ["scenario", "strategy", "round", "round_valid", "round_end", "attempt", "outcome",
               "object", "latency_ms", "sim_time_s", "wall_time_s", "motion_s", "grasp_x_m",
               "grasp_y_m", "grasp_z_m", "grasp_yaw_rad", "opening_m", "closed_opening_m",
               "detail", "approach_tilt_deg"]
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        for r, a in iter_attempts(results):
            xyz = a.grasp_xyz_m or ("", "", "")
            writer.writerow([
                r.job.scenario, r.job.strategy, r.job.index, int(r.valid), r.end, a.index,
                a.outcome, a.object, f"{a.latency_ms:.2f}", f"{a.sim_time_s:.3f}",
                f"{a.wall_time_s:.3f}", f"{a.motion_s:.3f}",
                *(f"{v:.4f}" if v != "" else "" for v in xyz),
                "" if a.grasp_yaw_rad is None else f"{a.grasp_yaw_rad:.4f}",
                "" if a.opening_m is None else f"{a.opening_m:.4f}",
                "" if a.closed_opening_m is None else f"{a.closed_opening_m:.4f}", a.detail,
                "" if a.approach_tilt_deg is None else f"{a.approach_tilt_deg:.2f}",
            ])


def _pct(value: float) -> str:
    return f"{100 * value:.1f} %"


def summary_markdown(scenarios: dict[str, Any], config: dict[str, Any]) -> str:
    """The paper's table beside ours, then failures and per-object success."""
    lines = ["# Simulated pick-and-place benchmark", "",
             f"Object set `{config['object_set']}`, seed {config['seed']}, depth noise "
             f"{'on' if config['noise'] else 'off'}, camera tilt "
             f"{config.get('camera_tilt_deg', 0.0):g} deg at "
             f"{config.get('camera_height_m', 0.8):g} m above the table, sensor "
             f"{config.get('sensor') or 'default (Kinect-like noise)'}, "
             f"{config['workers']} workers, {config['wall_time_s']:.0f} s.", "",
             "## Grasp success rate (successful grasps / attempts)", "",
             "| scenario | strategy | paper | ours | attempts | cleared | picks per hour "
             "| latency (median) |",
             "|---|---|---|---|---|---|---|---|"]
    for scenario, block in scenarios.items():
        for name, s in block["strategies"].items():
            paper = PAPER.get(scenario, {}).get(name)
            lines.append(
                f"| {scenario} | {name} | {_pct(paper) if paper else '-'} | "
                f"{_pct(s['success_rate'])} ({s['successes']}/{s['attempts']}) | {s['attempts']} "
                f"| {s['cleared']}/{s['objects']} ({_pct(s['cleared_rate'])}) | "
                f"{s['picks_per_hour']:.0f} | {s['latency_ms_median']:.0f} ms |")
    lines += ["", "## Convex and non-convex objects", "",
              "| scenario | strategy | success, convex | success, non-convex | cleared, convex "
              "| cleared, non-convex |", "|---|---|---|---|---|---|"]
    for scenario, block in scenarios.items():
        for name, s in block["strategies"].items():
            shapes = [s["by_shape"][k] for k in ("convex", "non_convex")]
            cells = [f"{_pct(b['success_rate'])} ({b['successes']}/{b['attempts']})"
                     for b in shapes]
            cells += [f"{_pct(b['cleared_rate'])} ({b['cleared']}/{b['placed']})" for b in shapes]
            lines.append(f"| {scenario} | {name} | " + " | ".join(cells) + " |")
    lines += ["", "## Failures", "", "| scenario | strategy | " + " | ".join(FAILURES)
              + " | invalid rounds |", "|---|---|" + "---|" * (len(FAILURES) + 1)]
    for scenario, block in scenarios.items():
        for name, s in block["strategies"].items():
            counts = " | ".join(str(s["failures"][f]) for f in FAILURES)
            lines.append(f"| {scenario} | {name} | {counts} | {s['invalid_rounds']} |")
    # skeleton beside the oracle of its preset: the same selection, perfect perception.
    gaps = [(scenario, name, stats, block["strategies"][oracle])
            for scenario, block in scenarios.items()
            for name, stats in block["strategies"].items()
            if name.partition("@")[0] == "skeleton"
            and (oracle := "oracle" + name[len("skeleton"):]) in block["strategies"]]
    if gaps:
        lines += ["", "## Perception and physics (against the oracle)", "",
                  "The oracle is `skeleton` (of the same preset) on the true segmentation "
                  "and noise-free depth: its misses are selection and physics; `skeleton`'s "
                  "distance to it is what is left to gain in perception.", "",
                  "| scenario | strategy | success | oracle | left to perception | "
                  "left to selection and physics | oracle's failures |",
                  "|---|---|---|---|---|---|---|"]
        for scenario, name, s, oracle in gaps:
            failures = ", ".join(f"{n} {f}" for f, n in oracle["failures"].items() if n) or "-"
            lines.append(f"| {scenario} | {name} | {_pct(s['success_rate'])} | "
                         f"{_pct(oracle['success_rate'])} | "
                         f"{100 * (oracle['success_rate'] - s['success_rate']):+.1f} points | "
                         f"{100 * (1 - oracle['success_rate']):.1f} points | {failures} |")
    for scenario, block in scenarios.items():
        names = list(block["strategies"])
        objects = sorted({o for s in block["strategies"].values() for o in s["by_object"]})
        lines += ["", f"## Per object, {scenario} (successes / attempts)", "",
                  "| object | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
        for obj in objects:
            cells = []
            for name in names:
                e = block["strategies"][name]["by_object"].get(obj)
                cells.append(f"{e['successes']}/{e['attempts']}" if e else "-")
            lines.append(f"| {obj} | " + " | ".join(cells) + " |")
    if config["skipped_meshes"]:
        lines += ["", "## Meshes left out", ""]
        lines += [f"- {s['name']}: {s['reason']}" for s in config["skipped_meshes"]]
    return "\n".join(lines) + "\n"


def plot(scenarios: dict[str, Any], out: Path) -> None:
    """``success_rate.png`` (per strategy and scenario) and ``per_object.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(n for b in scenarios.values() for n in b["strategies"]))
    fig, ax = plt.subplots(figsize=(6, 3.5))
    width = 0.8 / max(len(names), 1)
    for k, name in enumerate(names):
        rates = [100 * b["strategies"].get(name, {}).get("success_rate", 0.0)
                 for b in scenarios.values()]
        ax.bar(np.arange(len(scenarios)) + k * width, rates, width, label=name)
    for j, scenario in enumerate(scenarios):
        paper = PAPER.get(scenario, {}).get("skeleton")
        if paper:
            ax.hlines(100 * paper, j - width / 2, j + width / 2, colors="k", linestyles="--",
                      label="paper (skeleton)" if j == 0 else None)
    ax.set_xticks(np.arange(len(scenarios)) + width * (len(names) - 1) / 2, list(scenarios))
    ax.set_ylabel("grasp success rate (%)")
    ax.set_ylim(0, 100)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "success_rate.png", dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(scenarios), figsize=(6 * len(scenarios), 5), squeeze=False)
    for ax, (scenario, block) in zip(axes[0], scenarios.items(), strict=True):
        objects = sorted({o for s in block["strategies"].values() for o in s["by_object"]})
        for k, name in enumerate(names):
            rows = block["strategies"].get(name, {}).get("by_object", {})
            rates = [100 * rows[o]["success_rate"] if o in rows else 0.0 for o in objects]
            ax.barh(np.arange(len(objects)) + k * width, rates, width, label=name)
        ax.set_yticks(np.arange(len(objects)) + width * (len(names) - 1) / 2, objects,
                      fontsize=7)
        ax.set_xlabel("success rate (%)")
        ax.set_xlim(0, 100)
        ax.set_title(scenario)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "per_object.png", dpi=120)
    plt.close(fig)


def write_report(out: Path, config: dict[str, Any], results: list[RoundResult]) -> dict[str, Any]:
    """Write every output into ``out`` and return the ``results.json`` content.

    Parameters
    ----------
    out : Path
        The output folder, made if missing.
    config : dict
        The ``config`` record (:func:`config_record`).
    results : list of RoundResult
        Every round.

    Returns
    -------
    dict
        ``{"config": ..., "scenarios": ...}``, as written.
    """
    out.mkdir(parents=True, exist_ok=True)
    scenarios = summarise(results)
    document = {"config": config, "scenarios": scenarios}
    (out / "results.json").write_text(json.dumps(document, indent=2) + "\n")
    write_csv(out / "attempts.csv", results)
    (out / "summary.md").write_text(summary_markdown(scenarios, config))
    plot(scenarios, out)
    return document
