"""Sweeps: a grid or a seeded random search over detector and gripper parameters, times
scenarios, times seeds; each round is one task of an executor (:mod:`~skelgrasp.sim.executors`).

The sweep file (TOML)::

    [sweep]
    scenarios = ["isolated", "clutter"]
    rounds = 2            # per seed and scenario
    objects = 6
    seeds = [1, 2]
    strategy = "skeleton" # any of skelgrasp sim's, with a preset: skeleton@paper, oracle
    object_set = "ycb15"
    # config = "base.toml": the starting configuration, as --config reads it (relative
    # to this file); noise, mesh_scale, camera_tilt_deg, camera_height_m as in skelgrasp sim

    [grid]                # every combination, in the file's order
    "detector.depth_threshold_m" = [0.02, 0.03, 0.04]

or, instead of ``[grid]``, a seeded random search::

    [random]
    samples = 8
    seed = 0
    "detector.depth_threshold_m" = [0.02, 0.05]   # two numbers: uniform in [low, high]
    "detector.smooth_px" = [0, 3]                 # two integers: an integer in [low, high]
    "detector.fill" = ["flood", "polygon"]        # strings: one of them

A configuration's rounds with seed ``s`` in a scenario are exactly the rounds of
``skelgrasp sim --config best.toml --scenario SCENARIO --rounds R --objects K --seed s``
(the same round seeds, objects and scenes), so any row can be run again on its own. Each
round's result goes to ``DIR/rounds.jsonl`` as it finishes (:mod:`~skelgrasp.sim.store`);
the same sweep run again does only the rounds missing there.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from skelgrasp.config import PRESETS, DetectorConfig, apply_overrides, load_settings, read_toml
from skelgrasp.errors import InputError
from skelgrasp.sim.benchmark import (
    BenchmarkConfig,
    RoundJob,
    RoundResult,
    ScenarioPlan,
    check_view,
    plan_jobs,
    run_round,
)
from skelgrasp.sim.executors import Executor
from skelgrasp.sim.objects import list_objects
from skelgrasp.sim.planner import STRATEGIES
from skelgrasp.sim.scenes import SCENARIOS
from skelgrasp.sim.store import RoundStore, round_key
from skelgrasp.sim.world import cell_gripper
from skelgrasp.types import GripperSpec

SWEEP_KEYS = {
    "scenarios": list, "rounds": int, "objects": int, "seeds": list, "strategy": str,
    "object_set": str, "config": str, "noise": bool, "mesh_scale": float,
    "camera_tilt_deg": float, "camera_height_m": float,
}
"""The ``[sweep]`` table's keys and their types."""


@dataclass(frozen=True)
class Point:
    """One configuration of a sweep: the swept values and what they make."""

    index: int
    values: tuple[tuple[str, Any], ...]
    """``(key, value)`` for each swept parameter, in the sweep file's order."""
    detector: DetectorConfig
    gripper: GripperSpec

    def label(self) -> str:
        """``key=value, ...`` of the swept values, short, in the file's order."""
        return ", ".join(f"{k}={_short(v)}" for k, v in self.values)


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: what every round shares, and the configurations."""

    path: Path
    scenarios: tuple[str, ...]
    rounds: int
    objects: int
    seeds: tuple[int, ...]
    strategy: str
    parameters: tuple[str, ...]
    points: tuple[Point, ...]
    preset: str
    """The preset the configurations start from (written into ``best.toml``)."""
    base: BenchmarkConfig
    """Object set, noise and camera; its plans, seed, gripper and detectors are set per
    round (:func:`plan_tasks`)."""
    search: str
    """``grid`` or ``random``."""


@dataclass(frozen=True)
class SweepTask:
    """One round of one configuration."""

    key: str
    point: int
    job: RoundJob
    config: BenchmarkConfig


def _short(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _typed(table: dict[str, Any], key: str, kind: type, source: str) -> Any:
    value = table[key]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise InputError(f"{source}: [sweep] {key} must be a {kind.__name__}, got {value!r}")
    return value


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file (bad input: an :class:`InputError` naming the file).

    Every configuration is built (and checked) here, before any round runs."""
    path = Path(path)
    source = f"sweep file {path}"
    data = read_toml(path, "sweep file")
    unknown = sorted(set(data) - {"sweep", "grid", "random"})
    if unknown:
        raise InputError(f"{source}: unknown table(s) {', '.join(unknown)}; a sweep file has "
                         "[sweep] and [grid] or [random]")
    table = data.get("sweep")
    if not isinstance(table, dict):
        raise InputError(f"{source}: no [sweep] table")
    unknown = sorted(set(table) - set(SWEEP_KEYS))
    if unknown:
        raise InputError(f"{source}: unknown [sweep] key(s) {', '.join(unknown)}; known: "
                         f"{', '.join(SWEEP_KEYS)}")
    for key in ("scenarios", "rounds", "objects", "seeds"):
        if key not in table:
            raise InputError(f"{source}: [sweep] needs {key}")
    spec = {k: _typed(table, k, kind, source) for k, kind in SWEEP_KEYS.items() if k in table}
    scenarios = tuple(spec["scenarios"])
    if not scenarios or any(s not in SCENARIOS for s in scenarios):
        raise InputError(f"{source}: [sweep] scenarios must name some of "
                         f"{', '.join(SCENARIOS)}, got {list(scenarios)}")
    seeds = tuple(spec["seeds"])
    if not seeds or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0
                            for s in seeds):
        raise InputError(f"{source}: [sweep] seeds must be a list of integers >= 0, got "
                         f"{list(seeds)}")
    for key in ("rounds", "objects"):
        if spec[key] < 1:
            raise InputError(f"{source}: [sweep] {key} must be at least 1, got {spec[key]}")
    strategy = spec.get("strategy", "skeleton")
    name, _, preset = strategy.partition("@")
    if name not in STRATEGIES or (preset or "default") not in PRESETS:
        raise InputError(f"{source}: [sweep] strategy {strategy!r} is not one of "
                         f"{', '.join(STRATEGIES)} (each may take @{' or @'.join(PRESETS)})")
    config_file = path.parent / spec["config"] if "config" in spec else None
    detector, gripper = load_settings(config_file, preset=preset or None,
                                      gripper=cell_gripper(scenarios))
    if preset:
        named = preset
    elif config_file is not None:
        named = _file_preset(config_file)
    else:
        named = "default"

    searches = [k for k in ("grid", "random") if k in data]
    if len(searches) != 1:
        raise InputError(f"{source}: give one of [grid] or [random], got "
                         f"{' and '.join(f'[{k}]' for k in searches) or 'neither'}")
    search = searches[0]
    if not isinstance(data[search], dict):
        raise InputError(f"{source}: [{search}] must be a table")
    draws = (_grid(data["grid"], source) if search == "grid"
             else _random(dict(data["random"]), source))
    parameters = tuple(draws[0]) if draws else ()
    points = []
    for index, values in enumerate(draws):
        try:
            point_detector, point_gripper = apply_overrides(detector, gripper, values)
        except InputError as err:
            raise InputError(f"{source}: configuration {index + 1} "
                             f"({', '.join(f'{k}={_short(v)}' for k, v in values.items())}): "
                             f"{err}") from None
        points.append(Point(index, tuple(values.items()), point_detector, point_gripper))
    base = BenchmarkConfig(
        strategies=(strategy,), object_set=spec.get("object_set", "ycb15"),
        mesh_scale=spec.get("mesh_scale", 1.0), noise=spec.get("noise", True),
        camera_tilt_deg=spec.get("camera_tilt_deg", 0.0),
        camera_height_m=spec.get("camera_height_m", 0.8))
    if not base.mesh_scale > 0:
        raise InputError(f"{source}: [sweep] mesh_scale must be positive")
    check_view(base)
    return Sweep(path=path, scenarios=scenarios, rounds=spec["rounds"], objects=spec["objects"],
                 seeds=seeds, strategy=strategy, parameters=parameters, points=tuple(points),
                 preset=named, base=base, search=search)


def _file_preset(path: Path) -> str:
    data = read_toml(path)
    table = data.get("detector", data)
    return str(table.get("preset", "default")) if isinstance(table, dict) else "default"


def _grid(table: dict[str, Any], source: str) -> list[dict[str, Any]]:
    """Every combination of the ``[grid]``'s value lists, the last key varying fastest."""
    if not table:
        raise InputError(f"{source}: [grid] names no parameter")
    for key, values in table.items():
        if not isinstance(values, list) or not values:
            raise InputError(f"{source}: [grid] {key} must be a non-empty list of values")
    keys = list(table)
    return [dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(table[k] for k in keys))]


def _random(table: dict[str, Any], source: str) -> list[dict[str, Any]]:
    """``samples`` draws from the ``[random]`` ranges, by a generator seeded with ``seed``."""
    samples, seed = table.pop("samples", None), table.pop("seed", 0)
    if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
        raise InputError(f"{source}: [random] needs samples, an integer >= 1")
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise InputError(f"{source}: [random] seed must be an integer")
    if not table:
        raise InputError(f"{source}: [random] names no parameter")
    draws: list[Callable[[np.random.Generator], Any]] = []
    for key, spec in table.items():
        numbers = (isinstance(spec, list) and len(spec) == 2
                   and all(isinstance(v, int | float) and not isinstance(v, bool) for v in spec))
        if numbers and spec[0] <= spec[1]:
            low, high = spec
            if isinstance(low, int) and isinstance(high, int):
                draws.append(lambda rng, lo=low, hi=high: int(rng.integers(lo, hi + 1)))
            else:
                # To 6 digits, so that the value in the table and best.toml is the value run.
                draws.append(lambda rng, lo=low, hi=high: float(f"{rng.uniform(lo, hi):.6g}"))
        elif isinstance(spec, list) and spec and all(isinstance(v, str) for v in spec):
            draws.append(lambda rng, options=tuple(spec): options[int(rng.integers(len(options)))])
        else:
            raise InputError(f"{source}: [random] {key} must be [low, high] (numbers) or a "
                             f"list of strings, got {spec!r}")
    rng = np.random.default_rng(seed)
    keys = list(table)
    return [{k: draw(rng) for k, draw in zip(keys, draws, strict=True)} for _ in range(samples)]


def plan_tasks(sweep: Sweep) -> list[SweepTask]:
    """Every round of the sweep, configuration by configuration.

    A configuration's rounds in a scenario with a seed are those of a benchmark with that
    scenario, seed, gripper and detector configuration (:func:`plan_jobs`): the round seeds
    depend on the seed, scenario and index only, never on the executor or its workers.
    """
    names_by_width: dict[float, list[str]] = {}
    tasks = []
    for point in sweep.points:
        width = point.gripper.max_opening_m
        if width not in names_by_width:
            names_by_width[width] = list_objects(sweep.base.object_set, sweep.base.mesh_scale,
                                                 width)[0]
        for scenario in sweep.scenarios:
            for seed in sweep.seeds:
                config = replace(sweep.base, plans=(ScenarioPlan(scenario, sweep.rounds,
                                                                 sweep.objects),),
                                 seed=seed, gripper=point.gripper,
                                 detectors={sweep.strategy: point.detector})
                for job in plan_jobs(config, names_by_width[width]):
                    tasks.append(SweepTask(round_key(config, job), point.index, job, config))
    return tasks


def wilson(successes: int, trials: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval (95 % by default) of a success rate; ``(0, 1)`` for no trials.

    Parameters
    ----------
    successes : int
        The successes.
    trials : int
        The trials.
    z : float
        The normal quantile of the interval (1.96: 95 %).

    Returns
    -------
    low, high : float
        The interval's bounds, in [0, 1].
    """
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    denominator = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class FailedRound:
    """A round that raised on every try: it is reported, never dropped."""

    point: int
    job: RoundJob
    reason: str


def collect(tasks: list[SweepTask], store: RoundStore
            ) -> tuple[dict[int, list[RoundResult]], list[FailedRound]]:
    """Each configuration's finished rounds (invalid ones included: the report counts them),
    and the rounds that only failed.

    Returns
    -------
    results : dict of int to list of RoundResult
        Per configuration index, its finished rounds.
    failed : list of FailedRound
        The rounds that failed on every try.
    """
    results: dict[int, list[RoundResult]] = {}
    failed = []
    for task in tasks:
        state = store.state(task.key)
        if state.result is not None:
            results.setdefault(task.point, []).append(state.result)
        elif state.tries:
            failed.append(FailedRound(task.point, task.job, state.reason))
    return results, failed


def run_sweep(sweep: Sweep, tasks: list[SweepTask], store: RoundStore, executor: Executor,
              progress: bool = True,
              on_point: Callable[[Point, list[RoundResult]], str] | None = None) -> None:
    """Run every task the store does not have yet, recording each try as it finishes.

    A try that fails (an exception, or a physics blow-up) is run once more, in a second
    pass. ``on_point`` makes the line printed when a configuration's last round finishes.

    Parameters
    ----------
    sweep : Sweep
        The sweep.
    tasks : list of SweepTask
        Its rounds.
    store : RoundStore
        Where each try is recorded (the tries it has are not run again).
    executor : Executor
        Runs the rounds.
    progress : bool
        Show a progress bar.
    on_point : callable, optional
        ``on_point(point, results) -> line``.
    """
    from tqdm import tqdm

    todo = [t for t in tasks if not store.state(t.key).done]
    left = {p.index: 0 for p in sweep.points}
    for task in todo:
        left[task.point] += 1
    # Rounds per second always (tqdm turns a slow rate into seconds per round otherwise).
    bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), unit="round", desc="sweep",
               dynamic_ncols=True, disable=not progress, smoothing=0.05,
               bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}, "
                          "{rate_noinv_fmt}]")
    try:
        while todo:
            for k, outcome in executor.run(run_round, [(t.job, t.config) for t in todo]):
                task = todo[k]
                state = store.add(task.key, task.point, outcome)
                if not state.done:
                    continue
                bar.update()
                left[task.point] -= 1
                if left[task.point] == 0 and on_point is not None:
                    point = sweep.points[task.point]
                    mine = [store.state(t.key).result for t in tasks if t.point == point.index]
                    line = on_point(point, [r for r in mine if r is not None])
                    if progress:
                        bar.write(line)
                    else:
                        print(line, flush=True)
            todo = [t for t in todo if not store.state(t.key).done]
    finally:
        bar.close()
