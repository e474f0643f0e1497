"""The ``skelgrasp sweep`` subcommand: a benchmark sweep over configurations.

``skelgrasp sweep SWEEP.toml [--out DIR] [--executor local|ray] [--address ADDR]
[--workers W] [--no-progress]`` writes ``rounds.jsonl`` (every round as it finishes),
``sweep.csv``, ``sweep.md``, ``sweep.json``, ``best.toml`` and ``success_*.png`` into ``DIR``
(:mod:`~skelgrasp.sim.sweep`, :mod:`~skelgrasp.sim.sweep_report`). Run again, it does only
the rounds missing from ``rounds.jsonl``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from skelgrasp.errors import InputError
from skelgrasp.sim.executors import EXECUTORS, make_executor
from skelgrasp.sim.objects import MeshError
from skelgrasp.sim.store import RoundStore
from skelgrasp.sim.sweep import collect, load_sweep, plan_tasks, run_sweep
from skelgrasp.sim.sweep_report import point_line, shorten, write_sweep_report


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``sweep`` options to ``parser``."""
    parser.add_argument("sweep_file", metavar="SWEEP.toml",
                        help="[sweep] (scenarios, rounds, objects, seeds, strategy, "
                             "object_set, ...) and [grid] or [random] over detector.NAME and "
                             "gripper.NAME")
    parser.add_argument("--out", default="sweep_out", metavar="DIR",
                        help="output directory (default sweep_out); a rerun into it does only "
                             "what is missing")
    parser.add_argument("--executor", choices=EXECUTORS, default="local",
                        help="local: a process pool on this machine (default); ray: Ray tasks "
                             "(pip install 'skelgrasp[ray]')")
    parser.add_argument("--address", metavar="ADDR",
                        help="with --executor ray: a running Ray cluster (auto, HOST:6379, "
                             "ray://HOST:10001); default: a local Ray with --workers CPUs")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (local) or CPUs of the local Ray (default: all "
                             "cores); the numbers do not depend on it")
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bar (the line per configuration stays)")


def run(args: argparse.Namespace) -> int:
    """Run the sweep the arguments describe; returns the exit code."""
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    sweep = load_sweep(args.sweep_file)
    executor = make_executor(args.executor, args.workers, args.address)
    try:
        tasks = plan_tasks(sweep)
    except MeshError as exc:
        raise InputError(str(exc)) from exc
    out = Path(args.out)
    store = RoundStore(out / "rounds.jsonl")
    have = sum(store.state(t.key).done for t in tasks)
    workers = args.workers or os.cpu_count() or 1
    where = (f"Ray at {args.address}" if args.address
             else f"{args.executor} executor, {workers} workers")
    print(f"sweep: {len(sweep.points)} configurations x {', '.join(sweep.scenarios)} x "
          f"{len(sweep.seeds)} seeds x {sweep.rounds} rounds of {sweep.objects} = "
          f"{len(tasks)} rounds of {sweep.strategy}; {where}", flush=True)
    if have:
        print(f"resuming: {have} of {len(tasks)} rounds already in {store.path}", flush=True)
    start = time.perf_counter()
    try:
        run_sweep(sweep, tasks, store, executor, progress=not args.no_progress,
                  on_point=lambda point, results: point_line(sweep, point, results))
    finally:
        executor.close()
    results, failed = collect(tasks, store)
    document = write_sweep_report(out, sweep, results, failed, time.perf_counter() - start)
    for f in failed:
        print(f"failed twice: configuration {f.point + 1}, {f.job.scenario} round seed "
              f"{f.job.seed}, round {f.job.index}: {shorten(f.reason)}")
    best = sweep.points[document["best"]["point"]]
    print(f"best: {best.label()}; results written to {out}/ "
          f"({len(tasks) - have} rounds run in {time.perf_counter() - start:.0f} s)")
    return 0
