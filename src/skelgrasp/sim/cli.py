"""The ``skelgrasp sim`` subcommand: run the simulated pick-and-place benchmark.

``skelgrasp sim [--protocol paper | --scenario isolated|clutter|bin|pile --rounds N
--objects K] [--strategy skeleton,skeleton@paper,centroid,major_axis,oracle]
[--config FILE.toml] [--set KEY=VALUE ...] [--object-set ycb15|ycb|pybullet|pile|DIR]
[--sensor kinect|primesense|phoxi|d435] [--seed S] [--camera-tilt DEG] [--camera-height M]
[--workers W] [--executor local|ray [--address ADDR]] [--out DIR] [--save-frames]`` writes
``results.json``, ``attempts.csv``, ``summary.md``, ``success_rate.png`` and
``per_object.png`` (and ``frames/``) into ``DIR``.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from pathlib import Path

from skelgrasp.config import (
    PRESETS,
    DetectorConfig,
    apply_overrides,
    load_settings,
    parse_overrides,
)
from skelgrasp.errors import InputError
from skelgrasp.sim.benchmark import PAPER_PROTOCOL, BenchmarkConfig, ScenarioPlan, run_benchmark
from skelgrasp.sim.objects import MeshError
from skelgrasp.sim.planner import STRATEGIES
from skelgrasp.sim.report import config_record, write_report
from skelgrasp.sim.scenes import SCENARIOS
from skelgrasp.sim.sensors import SENSOR_NAMES, SENSORS
from skelgrasp.sim.world import cell_gripper
from skelgrasp.types import WSG50, GripperSpec

DEFAULT_OBJECTS = {"isolated": 8, "clutter": 10, "bin": 10, "pile": 20}
"""Objects per round when ``--objects`` is not given: as many as fit apart, a dense pile, a
bin of them, and a tote heaped full."""
DEFAULT_OBJECT_SET = {"pile": "pile"}
"""The object set of a scenario when ``--object-set`` is not given (else ``ycb15``): the pile
has flat packages beside the YCB objects."""
MAX_TILT_DEG = 60.0
"""Largest ``--camera-tilt``: beyond it the camera looks past the table at the floor."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``sim`` options to ``parser``."""
    parser.add_argument("--protocol", choices=["paper"],
                        help="the paper's protocol: 5 isolated rounds and 20 clutter rounds")
    parser.add_argument("--scenario", choices=SCENARIOS, default="isolated",
                        help="scenario when no --protocol is given (default isolated)")
    parser.add_argument("--rounds", type=int, default=1, help="rounds (default 1)")
    parser.add_argument("--objects", type=int, default=None,
                        help="objects per round (default 8 isolated, 10 clutter, 10 bin, "
                             "20 pile)")
    parser.add_argument("--strategy", default="skeleton",
                        help="comma-separated strategies: " + ",".join(STRATEGIES)
                        + "; each may name a detector preset, e.g. skeleton@paper (the paper "
                          "as published), skeleton (the default preset or --config's); "
                          "oracle is skeleton on the true segmentation and noise-free depth"
                        + " (default skeleton)")
    parser.add_argument("--config", metavar="FILE.toml",
                        help="TOML file with [detector] parameters and a [gripper] table, as "
                             "skelgrasp detect reads it; a strategy's @preset wins over its "
                             "preset")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                        help="override one parameter, e.g. --set detector.depth_threshold_m="
                             "0.04 or --set gripper.max_opening_m=0.09 (repeatable)")
    parser.add_argument("--object-set", default=None, metavar="SET",
                        help="ycb15 (default), ycb, pybullet, pile (ycb15 and flat packages; "
                             "the pile scenario's default), or a directory of OBJ/STL files")
    parser.add_argument("--sensor", choices=SENSOR_NAMES, default=None,
                        help="the depth sensor: its resolution, focal length, depth noise and "
                             "dropouts (default: a Kinect v1 with the Kinect-like noise alone)")
    parser.add_argument("--mesh-scale", type=float, default=1.0,
                        help="scale of a directory's meshes to metres (default 1)")
    parser.add_argument("--camera-tilt", type=float, default=0.0, metavar="DEG",
                        help="tilt the view camera by DEG about the table's x axis, still "
                        "centred on the table centre (default 0: looking straight down)")
    parser.add_argument("--camera-height", type=float, default=0.8, metavar="M",
                        help="height of the view camera above the table (default 0.8)")
    parser.add_argument("--seed", type=int, default=0, help="seed of every scene (default 0)")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes, or CPUs of a local Ray (default: all cores)")
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help="local: a process pool on this machine (default); ray: rounds as "
                             "Ray tasks (pip install 'skelgrasp[ray]')")
    parser.add_argument("--address", metavar="ADDR",
                        help="with --executor ray: a running Ray cluster (auto, HOST:6379, "
                             "ray://HOST:10001); default: a local Ray with --workers CPUs")
    parser.add_argument("--out", default="sim_out", metavar="DIR",
                        help="output directory (default sim_out)")
    parser.add_argument("--save-frames", action="store_true",
                        help="save every attempt's RGB-D frame and detection overlay")
    parser.add_argument("--no-noise", action="store_true", help="turn the depth noise off")


def config_from_args(args: argparse.Namespace) -> BenchmarkConfig:
    """The benchmark the arguments describe; :class:`InputError` for bad values."""
    strategies = tuple(s.strip() for s in args.strategy.split(",") if s.strip())
    unknown = [s for s in strategies if s.partition("@")[0] not in STRATEGIES]
    if not strategies or unknown:
        raise InputError(f"unknown strategy {', '.join(unknown) or '(none)'}; "
                         f"choose from {', '.join(STRATEGIES)}")
    presets = [s for s in strategies if (s.partition("@")[2] or "default") not in PRESETS]
    if presets:
        raise InputError(f"unknown preset in {', '.join(presets)}; a strategy takes "
                         f"@{' or @'.join(PRESETS)}")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    if not args.mesh_scale > 0:
        raise InputError(f"--mesh-scale must be positive, got {args.mesh_scale}")
    if not abs(args.camera_tilt) <= MAX_TILT_DEG:
        raise InputError(f"--camera-tilt must lie within +-{MAX_TILT_DEG:g} degrees, "
                         f"got {args.camera_tilt}")
    if not 0.3 <= args.camera_height <= 3.0:
        raise InputError(f"--camera-height must lie within 0.3 - 3 m, got {args.camera_height}")
    if args.protocol == "paper":
        plans = PAPER_PROTOCOL
        object_set = args.object_set or "ycb15"
    else:
        object_set = args.object_set or DEFAULT_OBJECT_SET.get(args.scenario, "ycb15")
        if args.rounds < 1:
            raise InputError(f"--rounds must be at least 1, got {args.rounds}")
        objects = args.objects if args.objects is not None else DEFAULT_OBJECTS[args.scenario]
        if objects < 1:
            raise InputError(f"--objects must be at least 1, got {objects}")
        plans = (ScenarioPlan(args.scenario, args.rounds, objects),)
    out = Path(args.out)
    detectors, gripper = strategy_settings(
        strategies, args.config, args.set,
        gripper=cell_gripper(plan.scenario for plan in plans))
    camera = {} if args.sensor is None else {"camera": SENSORS[args.sensor].camera}
    return BenchmarkConfig(plans=plans, strategies=strategies, object_set=object_set,
                           detectors=detectors, gripper=gripper, sensor=args.sensor, **camera,
                           mesh_scale=args.mesh_scale, seed=args.seed, noise=not args.no_noise,
                           frames_dir=out / "frames" if args.save_frames else None,
                           camera_tilt_deg=args.camera_tilt, camera_height_m=args.camera_height)


def strategy_settings(strategies: tuple[str, ...], config_file: str | None,
                      overrides: list[str], *, gripper: GripperSpec = WSG50
                      ) -> tuple[dict[str, DetectorConfig], GripperSpec]:
    """Each strategy's detector configuration and the gripper: the file (or the defaults),
    from the strategy's own preset where it names one, with the overrides on top.

    Parameters
    ----------
    strategies : tuple of str
        Strategy names, each with an optional ``@preset``.
    config_file : str, optional
        The TOML settings file; None: the defaults.
    overrides : list of str
        ``--set NAME=VALUE`` items (:func:`~skelgrasp.config.apply_overrides`).
    gripper : GripperSpec
        The cell's gripper, which the file's ``[gripper]`` table and the overrides change
        (:func:`~skelgrasp.sim.world.cell_gripper`).

    Returns
    -------
    detectors : dict of str to DetectorConfig
        Each strategy's configuration.
    gripper : GripperSpec
        The gripper (the file's, with the overrides).
    """
    changes = parse_overrides(overrides)
    detectors = {}
    chosen = gripper
    for strategy in strategies:
        preset = strategy.partition("@")[2] or None
        config, file_gripper = load_settings(config_file, preset=preset, gripper=gripper)
        detectors[strategy], chosen = apply_overrides(config, file_gripper, changes)
    return detectors, chosen


def run(args: argparse.Namespace) -> int:
    """Run the benchmark the arguments describe; returns the exit code."""
    config = config_from_args(args)
    workers = args.workers or os.cpu_count() or 1
    executor = None
    if args.executor == "ray" or args.address is not None:
        from skelgrasp.sim.executors import make_executor

        executor = make_executor(args.executor, args.workers, args.address)
        if config.frames_dir is not None:
            # Ray's workers do not run in this directory.
            config = replace(config, frames_dir=config.frames_dir.resolve())
    plans = ", ".join(f"{p.scenario} {p.rounds} x {p.objects}" for p in config.plans)
    print(f"sim: {plans}; strategies {', '.join(config.strategies)}; objects "
          f"{config.object_set}; seed {config.seed}; camera tilt {config.camera_tilt_deg:g} deg, "
          f"height {config.camera_height_m:g} m; sensor {config.sensor or 'default'}; "
          f"{workers} workers"
          + (f" (Ray{' at ' + args.address if args.address else ''})" if executor else "")
          + (f"; config {args.config}" if args.config else "")
          + "".join(f"; --set {pair}" for pair in args.set), flush=True)
    start = time.perf_counter()
    try:
        results, skipped = run_benchmark(config, workers, executor=executor)
    except MeshError as exc:
        # An unreadable object set is bad input; any other error of the run is a bug and
        # keeps its traceback.
        raise InputError(str(exc)) from exc
    finally:
        if executor is not None:
            executor.close()
    out = Path(args.out)
    record = config_record(config, workers, skipped, time.perf_counter() - start)
    document = write_report(out, record, results)
    for scenario, block in document["scenarios"].items():
        for name, s in block["strategies"].items():
            failures = ", ".join(f"{n} {f}" for f, n in s["failures"].items() if n) or "none"
            print(f"{scenario:>8} {name:>10}: {100 * s['success_rate']:5.1f} % "
                  f"({s['successes']}/{s['attempts']}), cleared {s['cleared']}/{s['objects']} "
                  f"({100 * s['cleared_rate']:.1f} %), {s['picks_per_hour']:.0f} picks/h; "
                  f"failures: {failures}")
    for skip in skipped:
        print(f"skipped {skip.name}: {skip.reason}")
    print(f"results written to {out}/ in {record['wall_time_s']:.0f} s")
    return 0
