"""What a sweep writes: ``sweep.csv``, ``sweep.md``, ``sweep.json``, ``best.toml`` and plots.

``sweep.csv`` has one row per configuration and scenario: the swept values (one column per
swept key, named as in the sweep file), ``scenario``, ``attempts``, ``successes``,
``success_rate``, ``ci_low``, ``ci_high`` (the Wilson 95 % interval of the success rate) and
``cleared_rate``. ``sweep.md`` adds failures by reason, the detector's median latency and
the rounds that failed; ``sweep.json`` holds all of it. The best configuration (highest
success rate over all its scenarios' attempts; ties: the higher interval's low end, then the
first) goes to ``best.toml``, which ``skelgrasp sim --config`` and ``skelgrasp detect
--config`` read. ``success_<KEY>.png`` plots the success rate against each swept parameter.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from skelgrasp.config import settings_toml
from skelgrasp.sim.benchmark import RoundResult
from skelgrasp.sim.episode import FAILURES
from skelgrasp.sim.report import summarise
from skelgrasp.sim.sweep import FailedRound, Point, Sweep, wilson

COLUMNS = ("scenario", "attempts", "successes", "success_rate", "ci_low", "ci_high",
           "cleared_rate")
"""``sweep.csv``'s columns after the swept values."""


def point_rows(sweep: Sweep, point: Point, results: list[RoundResult],
               failed: list[FailedRound]) -> list[dict[str, Any]]:
    """One row per scenario of one configuration.

    Parameters
    ----------
    sweep : Sweep
        The sweep.
    point : Point
        The configuration.
    results : list of RoundResult
        Its finished rounds.
    failed : list of FailedRound
        The rounds that failed (any configuration's; its own are counted).

    Returns
    -------
    list of dict
        Per scenario: attempts, successes, success rate and its Wilson interval, cleared rate,
        failures, latency (milliseconds).
    """
    stats = summarise(results)
    rows = []
    for scenario in sweep.scenarios:
        s = stats.get(scenario, {}).get("strategies", {}).get(sweep.strategy)
        attempts = s["attempts"] if s else 0
        successes = s["successes"] if s else 0
        low, high = wilson(successes, attempts)
        rows.append({
            "point": point.index, "values": dict(point.values), "scenario": scenario,
            "attempts": attempts, "successes": successes,
            "success_rate": successes / attempts if attempts else 0.0,
            "ci_low": low, "ci_high": high,
            "cleared_rate": s["cleared_rate"] if s else 0.0,
            "objects": s["objects"] if s else 0, "cleared": s["cleared"] if s else 0,
            "failures": s["failures"] if s else dict.fromkeys(FAILURES, 0),
            "latency_ms_median": s["latency_ms_median"] if s else 0.0,
            "rounds": s["rounds"] if s else 0,
            "invalid_rounds": s["invalid_rounds"] if s else 0,
            "failed_rounds": sum(f.point == point.index and f.job.scenario == scenario
                                 for f in failed),
        })
    return rows


def point_line(sweep: Sweep, point: Point, results: list[RoundResult]) -> str:
    """The line printed when a configuration is complete.

    Parameters
    ----------
    sweep : Sweep
        The sweep.
    point : Point
        The configuration.
    results : list of RoundResult
        Its finished rounds.

    Returns
    -------
    str
    """
    cells = []
    for row in point_rows(sweep, point, results, []):
        cells.append(f"{row['scenario']} {100 * row['success_rate']:.1f} % "
                     f"({row['successes']}/{row['attempts']}, 95 % CI "
                     f"{100 * row['ci_low']:.0f}-{100 * row['ci_high']:.0f}), cleared "
                     f"{100 * row['cleared_rate']:.0f} %")
    return (f"config {point.index + 1}/{len(sweep.points)} {point.label()}: "
            + "; ".join(cells))


def best_point(sweep: Sweep, rows: list[dict[str, Any]]) -> Point:
    """The configuration with the highest success rate over all its attempts."""
    def score(point: Point) -> tuple[float, float, int]:
        mine = [r for r in rows if r["point"] == point.index]
        attempts = sum(r["attempts"] for r in mine)
        successes = sum(r["successes"] for r in mine)
        return (successes / attempts if attempts else 0.0, wilson(successes, attempts)[0],
                -point.index)

    return max(sweep.points, key=score)


def _value(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def write_csv(path: Path, sweep: Sweep, rows: list[dict[str, Any]]) -> None:
    """``sweep.csv``: one line per configuration and scenario.

    Parameters
    ----------
    path : Path
        The file to write.
    sweep : Sweep
        The sweep (its swept parameters are the first columns).
    rows : list of dict
        Every configuration's rows (:func:`point_rows`); rates as shares, not percent.
    """
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow([*sweep.parameters, *COLUMNS])
        for r in rows:
            writer.writerow([*(_value(r["values"][k]) for k in sweep.parameters), r["scenario"],
                             r["attempts"], r["successes"], f"{r['success_rate']:.4f}",
                             f"{r['ci_low']:.4f}", f"{r['ci_high']:.4f}",
                             f"{r['cleared_rate']:.4f}"])


def shorten(reason: str, limit: int = 300) -> str:
    """A failure's reason on one line of at most ``limit`` characters."""
    return reason if len(reason) <= limit else reason[:limit - 3] + "..."


def _pct(value: float) -> str:
    return f"{100 * value:.1f} %"


def markdown(sweep: Sweep, rows: list[dict[str, Any]], failed: list[FailedRound],
             best: Point, wall_s: float, rounds_s: float) -> str:
    """``sweep.md``: the sweep's table, its best configuration and the failed rounds.

    Parameters
    ----------
    sweep : Sweep
        The sweep.
    rows : list of dict
        Every configuration's rows (:func:`point_rows`).
    failed : list of FailedRound
        The rounds that failed on every try.
    best : Point
        The best configuration (:func:`best_point`).
    wall_s : float, seconds
        This run's wall time.
    rounds_s : float, seconds
        The rounds' wall time, summed (theirs, whichever run ran them).

    Returns
    -------
    str
        Markdown text.
    """
    lines = [f"# Sweep `{sweep.path.name}`", "",
             f"{sweep.search} search, {len(sweep.points)} configurations of `{sweep.strategy}` "
             f"x {', '.join(sweep.scenarios)} x seeds {', '.join(map(str, sweep.seeds))}, "
             f"{sweep.rounds} round(s) of {sweep.objects} objects per seed and scenario; "
             f"object set `{sweep.base.object_set}`, depth noise "
             f"{'on' if sweep.base.noise else 'off'}; {rounds_s:.0f} s of rounds (this run "
             f"{wall_s:.0f} s).", "",
             "| " + " | ".join(sweep.parameters) + " | scenario | success (95 % CI) | cleared | "
             + " | ".join(FAILURES) + " | latency | invalid | failed |",
             "|" + "---|" * (len(sweep.parameters) + 6 + len(FAILURES))]
    for r in rows:
        values = " | ".join(_value(r["values"][k]) for k in sweep.parameters)
        failures = " | ".join(str(r["failures"][f]) for f in FAILURES)
        lines.append(
            f"| {values} | {r['scenario']} | {_pct(r['success_rate'])} "
            f"({r['successes']}/{r['attempts']}; {_pct(r['ci_low'])} - {_pct(r['ci_high'])}) | "
            f"{r['cleared']}/{r['objects']} ({_pct(r['cleared_rate'])}) | {failures} | "
            f"{r['latency_ms_median']:.0f} ms | {r['invalid_rounds']} | {r['failed_rounds']} |")
    lines += ["", f"Best: {best.label()} (`best.toml`)."]
    if failed:
        lines += ["", "## Rounds that failed on both tries", ""]
        lines += [f"- configuration {f.point + 1}, {f.job.scenario} round seed {f.job.seed}, "
                  f"round {f.job.index}: {shorten(f.reason)}" for f in failed]
        lines += ["", "(The whole reasons are in `sweep.json`.)"]
    return "\n".join(lines) + "\n"


def plot(out: Path, sweep: Sweep, rows: list[dict[str, Any]]) -> list[Path]:
    """``success_<KEY>.png`` per swept parameter: success rate and its interval against the
    parameter's values, one series per scenario (each value's other parameters pooled).

    Parameters
    ----------
    out : Path
        The output folder.
    sweep : Sweep
        The sweep.
    rows : list of dict
        Every configuration's rows (:func:`point_rows`).

    Returns
    -------
    list of Path
        The pictures written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for key in sweep.parameters:
        fig, ax = plt.subplots(figsize=(5.5, 3.5))
        values = list(dict.fromkeys(r["values"][key] for r in rows))
        numeric = all(isinstance(v, int | float) for v in values)
        if numeric:
            values = sorted(values)
        for k, scenario in enumerate(sweep.scenarios):
            rates, lows, highs = [], [], []
            for value in values:
                mine = [r for r in rows if r["scenario"] == scenario and r["values"][key] == value]
                n = sum(r["attempts"] for r in mine)
                s = sum(r["successes"] for r in mine)
                low, high = wilson(s, n)
                rates.append(100 * s / n if n else np.nan)
                lows.append(100 * low)
                highs.append(100 * high)
            x = (np.asarray(values, dtype=float) if numeric
                 else np.arange(len(values)) + 0.08 * (k - (len(sweep.scenarios) - 1) / 2))
            rates_a = np.asarray(rates)
            error = np.abs(np.stack([rates_a - np.asarray(lows), np.asarray(highs) - rates_a]))
            ax.errorbar(x, rates_a, yerr=error, marker="o", capsize=3, label=scenario,
                        linestyle="-" if numeric and sweep.search == "grid" else "none")
        if not numeric:
            ax.set_xticks(np.arange(len(values)), [str(v) for v in values])
        elif sweep.search == "grid":
            ax.set_xticks(values, [_value(v) for v in values])
        ax.set_xlabel(key)
        ax.set_ylabel("grasp success rate (%)")
        ax.set_ylim(0, 100)
        ax.set_title(f"{sweep.strategy}: success (Wilson 95 % interval)", fontsize=9)
        ax.legend(fontsize=8, loc="lower right")
        fig.tight_layout()
        path = out / f"success_{key.replace('.', '_')}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths


def write_sweep_report(out: Path, sweep: Sweep, results: dict[int, list[RoundResult]],
                       failed: list[FailedRound], wall_s: float) -> dict[str, Any]:
    """Write every output into ``out``; returns the ``sweep.json`` content.

    Parameters
    ----------
    out : Path
        The output folder, made if missing.
    sweep : Sweep
        The sweep.
    results : dict of int to list of RoundResult
        Per configuration index, its finished rounds.
    failed : list of FailedRound
        The rounds that failed on every try.
    wall_s : float, seconds
        This run's wall time.
    """
    out.mkdir(parents=True, exist_ok=True)
    rows = [row for point in sweep.points
            for row in point_rows(sweep, point, results.get(point.index, []), failed)]
    best = best_point(sweep, rows)
    write_csv(out / "sweep.csv", sweep, rows)
    rounds_s = sum(r.wall_s for mine in results.values() for r in mine)
    (out / "sweep.md").write_text(markdown(sweep, rows, failed, best, wall_s, rounds_s))
    header = (f"# The best configuration of sweep {sweep.path.name}: {best.label()}\n"
              f"# (skelgrasp sim --config best.toml, skelgrasp detect --config best.toml)\n")
    (out / "best.toml").write_text(header + settings_toml(best.detector, best.gripper,
                                                          sweep.preset))
    plot(out, sweep, rows)
    document = {
        "sweep": {"file": str(sweep.path), "search": sweep.search,
                  "scenarios": list(sweep.scenarios), "rounds": sweep.rounds,
                  "objects": sweep.objects, "seeds": list(sweep.seeds),
                  "strategy": sweep.strategy, "object_set": sweep.base.object_set,
                  "noise": sweep.base.noise, "parameters": list(sweep.parameters),
                  "wall_time_s": round(wall_s, 1), "rounds_wall_time_s": round(rounds_s, 1)},
        "rows": rows,
        "best": {"point": best.index, "values": dict(best.values)},
        "failed_rounds": [{"point": f.point, "scenario": f.job.scenario, "seed": f.job.seed,
                           "round": f.job.index, "reason": f.reason} for f in failed],
    }
    (out / "sweep.json").write_text(json.dumps(document, indent=2) + "\n")
    return document
