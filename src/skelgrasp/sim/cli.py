"""The ``skelgrasp sim`` subcommand: run the simulated pick-and-place benchmark.

``skelgrasp sim [--protocol paper | --scenario isolated|clutter --rounds N --objects K]
[--strategy skeleton,centroid,major_axis] [--object-set ycb15|ycb|pybullet|DIR] [--seed S]
[--workers W] [--out DIR] [--save-frames]`` writes ``results.json``, ``attempts.csv``,
``summary.md``, ``success_rate.png`` and ``per_object.png`` (and ``frames/``) into ``DIR``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from skelgrasp.errors import InputError
from skelgrasp.sim.benchmark import PAPER_PROTOCOL, BenchmarkConfig, ScenarioPlan, run_benchmark
from skelgrasp.sim.objects import MeshError
from skelgrasp.sim.planner import STRATEGIES
from skelgrasp.sim.report import config_record, write_report
from skelgrasp.sim.scenes import SCENARIOS

DEFAULT_OBJECTS = {"isolated": 8, "clutter": 10}
"""Objects per round when ``--objects`` is not given: as many as fit apart, and a dense pile."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``sim`` options to ``parser``."""
    parser.add_argument("--protocol", choices=["paper"],
                        help="the paper's protocol: 5 isolated rounds and 20 clutter rounds")
    parser.add_argument("--scenario", choices=SCENARIOS, default="isolated",
                        help="scenario when no --protocol is given (default isolated)")
    parser.add_argument("--rounds", type=int, default=1, help="rounds (default 1)")
    parser.add_argument("--objects", type=int, default=None,
                        help="objects per round (default 8 isolated, 10 clutter)")
    parser.add_argument("--strategy", default="skeleton",
                        help="comma-separated strategies: " + ",".join(STRATEGIES)
                        + " (default skeleton)")
    parser.add_argument("--object-set", default="ycb15", metavar="SET",
                        help="ycb15 (default), ycb, pybullet, or a directory of OBJ/STL files")
    parser.add_argument("--mesh-scale", type=float, default=1.0,
                        help="scale of a directory's meshes to metres (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of every scene (default 0)")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (default: all cores)")
    parser.add_argument("--out", default="sim_out", metavar="DIR",
                        help="output directory (default sim_out)")
    parser.add_argument("--save-frames", action="store_true",
                        help="save every attempt's RGB-D frame and detection overlay")
    parser.add_argument("--no-noise", action="store_true", help="turn the depth noise off")


def config_from_args(args: argparse.Namespace) -> BenchmarkConfig:
    """The benchmark the arguments describe; :class:`InputError` for bad values."""
    strategies = tuple(s.strip() for s in args.strategy.split(",") if s.strip())
    unknown = [s for s in strategies if s not in STRATEGIES]
    if not strategies or unknown:
        raise InputError(f"unknown strategy {', '.join(unknown) or '(none)'}; "
                         f"choose from {', '.join(STRATEGIES)}")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    if not args.mesh_scale > 0:
        raise InputError(f"--mesh-scale must be positive, got {args.mesh_scale}")
    if args.protocol == "paper":
        plans = PAPER_PROTOCOL
    else:
        if args.rounds < 1:
            raise InputError(f"--rounds must be at least 1, got {args.rounds}")
        objects = args.objects if args.objects is not None else DEFAULT_OBJECTS[args.scenario]
        if objects < 1:
            raise InputError(f"--objects must be at least 1, got {objects}")
        plans = (ScenarioPlan(args.scenario, args.rounds, objects),)
    out = Path(args.out)
    return BenchmarkConfig(plans=plans, strategies=strategies, object_set=args.object_set,
                           mesh_scale=args.mesh_scale, seed=args.seed, noise=not args.no_noise,
                           frames_dir=out / "frames" if args.save_frames else None)


def run(args: argparse.Namespace) -> int:
    """Run the benchmark the arguments describe; returns the exit code."""
    config = config_from_args(args)
    os.environ.setdefault("MUJOCO_GL", "egl")
    workers = args.workers or os.cpu_count() or 1
    start = time.perf_counter()
    try:
        results, skipped = run_benchmark(config, workers)
    except (MeshError, ValueError) as exc:
        raise InputError(str(exc)) from exc
    out = Path(args.out)
    record = config_record(config, workers, skipped, time.perf_counter() - start)
    document = write_report(out, record, results)
    for scenario, block in document["scenarios"].items():
        for name, s in block["strategies"].items():
            print(f"{scenario:>8} {name:>10}: {100 * s['success_rate']:5.1f} % "
                  f"({s['successes']}/{s['attempts']}), cleared {s['cleared']}/{s['objects']}")
    for skip in skipped:
        print(f"skipped {skip.name}: {skip.reason}")
    print(f"results written to {out}/ in {record['wall_time_s']:.0f} s")
    return 0
