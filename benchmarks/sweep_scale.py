"""The cost of one simulator round and Ray's overhead per task, and what they make at scale.

Measures, on this machine:

* a round of the paper protocol (``skeleton``, seed 0: its first rounds of 8 isolated objects
  and of 10 objects in clutter), run in this process one after another: wall time per round;
* Ray's overhead per task at ``--cpus`` CPUs on a local Ray, with a round's real payload (its
  job and configuration out, its :class:`RoundResult` back) and no work: the CPU time a task
  costs beyond its round (the wall time of many such tasks times the CPUs, per task), and
  the round trip of one task alone; Ray's start-up;
* the same rounds through both executors (``local`` and ``ray``) at ``--cpus`` workers, end
  to end (each worker's first round loads MuJoCo, its GL context and the objects).

The target: Ray's overhead at most 10 % of a round at 2 CPUs. From the figures it projects
how long 100 seeds of the paper protocol (3 strategies: 75 rounds a seed) take on 1, 8 and
64 machines of ``--machine-cores`` cores (docs/scale.md). Writes
``benchmarks/results/sweep_scale.json`` and prints the figures.

    python benchmarks/sweep_scale.py [--rounds 3] [--cpus 2] [--echo-tasks 400]
                                     [--machine-cores 16] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from machine_info import cpu_name  # noqa: E402

from skelgrasp.sim.benchmark import (  # noqa: E402
    PAPER_PROTOCOL,
    BenchmarkConfig,
    plan_jobs,
    run_round,
)
from skelgrasp.sim.executors import LocalExecutor, RayExecutor  # noqa: E402
from skelgrasp.sim.objects import list_objects  # noqa: E402

SEEDS = 100
STRATEGIES = 3
MACHINES = (1, 8, 64)


def _echo(job, config, result):
    """A task with a round's payload both ways and no work."""
    return result


def _numbers(result):
    """A round's outcomes without its timings (which are measured)."""
    return [(a.outcome, a.object, a.grasp_xyz_m, a.closed_opening_m) for a in result.attempts]


def _machine() -> dict:
    import ray

    return {"cpu": cpu_name(), "cores": os.cpu_count(), "python": platform.python_version(),
            "ray": ray.__version__, "platform": platform.platform(),
            "load_avg_1min_start": os.getloadavg()[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3,
                        help="rounds measured per scenario (default 3)")
    parser.add_argument("--cpus", type=int, default=2, help="CPUs of the local Ray (default 2)")
    parser.add_argument("--echo-tasks", type=int, default=400,
                        help="payload-only tasks for the overhead (default 400)")
    parser.add_argument("--machine-cores", type=int, default=16,
                        help="cores of a cluster machine in the projection (default 16)")
    parser.add_argument("--out", default="benchmarks/results/sweep_scale.json")
    args = parser.parse_args()
    import ray

    record: dict = {"machine": _machine(), "cpus": args.cpus}
    config = BenchmarkConfig(strategies=("skeleton",), seed=0)
    names, _ = list_objects(config.object_set, config.mesh_scale, config.gripper_spec.max_opening_m)
    jobs = plan_jobs(config, names)
    chosen = []
    for plan in PAPER_PROTOCOL:
        chosen += [j for j in jobs if j.scenario == plan.scenario][:args.rounds]

    # A round, in this process (the first one also loads the objects: run one before).
    run_round(chosen[0], config)
    per_scenario: dict[str, list[float]] = {}
    results = []
    for job in chosen:
        t0 = time.perf_counter()
        result = run_round(job, config)
        per_scenario.setdefault(job.scenario, []).append(time.perf_counter() - t0)
        results.append(result)
        print(f"round {job.scenario} #{job.index}: {per_scenario[job.scenario][-1]:.2f} s, "
              f"{len(result.attempts)} attempts", flush=True)
    round_s = {s: {"median": statistics.median(v), "all": v} for s, v in per_scenario.items()}
    paper_seed_s = 5 * round_s["isolated"]["median"] + 20 * round_s["clutter"]["median"]
    mean_round_s = paper_seed_s / 25
    record["round_wall_s"] = round_s
    record["paper_protocol_seed_cpu_s"] = paper_seed_s

    # Ray's overhead per task, with a real payload.
    t0 = time.perf_counter()
    ray.init(num_cpus=args.cpus, include_dashboard=False, log_to_driver=False,
             object_store_memory=200 * 1024 ** 2)
    start_s = time.perf_counter() - t0
    echo = ray.remote(num_cpus=1, max_retries=0)(_echo)
    payload = [(chosen[k % len(chosen)], config, results[k % len(results)])
               for k in range(args.echo_tasks)]
    ray.get([echo.remote(*p) for p in payload[:4 * args.cpus]])  # the workers are up
    t0 = time.perf_counter()
    ray.get([echo.remote(*p) for p in payload])
    batch_s = time.perf_counter() - t0
    overhead_cpu_s = batch_s * args.cpus / len(payload)
    trips = []
    for p in payload[:50]:
        t0 = time.perf_counter()
        ray.get(echo.remote(*p))
        trips.append(time.perf_counter() - t0)
    ray.shutdown()
    record["ray"] = {
        "start_s": start_s,
        "overhead_per_task_cpu_s": overhead_cpu_s,
        "round_trip_one_task_median_s": statistics.median(trips),
        "echo_tasks": len(payload),
        "overhead_share_of_mean_round": overhead_cpu_s / mean_round_s,
        "overhead_share_of_isolated_round": overhead_cpu_s / round_s["isolated"]["median"],
        "target_share": 0.10,
    }

    # End to end: the same rounds on both executors, each from cold workers.
    tasks = [(job, config) for job in chosen]
    ends = {}
    for name, executor in (("local", LocalExecutor(args.cpus)),
                           ("ray", RayExecutor(args.cpus))):
        t0 = time.perf_counter()
        outcomes = dict(executor.run(run_round, tasks))
        ends[name] = time.perf_counter() - t0
        executor.close()
        assert all(not isinstance(o, str) for o in outcomes.values()), outcomes
        same = [_numbers(outcomes[k]) == _numbers(results[k]) for k in range(len(tasks))]
        print(f"{name}: {len(tasks)} rounds at {args.cpus} workers in {ends[name]:.1f} s "
              f"({sum(same)} rounds identical to the in-process ones, timings aside)",
              flush=True)
    record["end_to_end_s"] = {"rounds": len(tasks), "workers": args.cpus, **ends}

    # 100 seeds of the paper protocol, 3 strategies: 7500 rounds.
    rounds = SEEDS * STRATEGIES * 25
    cpu_s = SEEDS * STRATEGIES * paper_seed_s
    longest = max(max(v["all"]) for v in round_s.values())
    projection = {}
    for machines, cores in [(1, args.cpus)] + [(m, args.machine_cores) for m in MACHINES]:
        slots = machines * cores
        wall = start_s + (cpu_s + rounds * overhead_cpu_s) / slots + longest
        projection[f"{machines}x{cores}"] = {"machines": machines, "cores": cores,
                                             "wall_s": wall, "wall_h": wall / 3600}
    record["projection"] = {"seeds": SEEDS, "strategies": STRATEGIES, "rounds": rounds,
                            "cpu_s": cpu_s, "longest_round_s": longest, "runs": projection}
    record["machine"]["load_avg_1min_end"] = os.getloadavg()[0]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=2) + "\n")

    print(f"round (median): isolated {round_s['isolated']['median']:.2f} s, clutter "
          f"{round_s['clutter']['median']:.2f} s; a seed of the paper protocol "
          f"{paper_seed_s:.0f} CPU-s")
    print(f"Ray: start {start_s:.1f} s; overhead {1e3 * overhead_cpu_s:.2f} CPU-ms a task "
          f"({100 * record['ray']['overhead_share_of_mean_round']:.3f} % of a mean round, "
          f"target 10 %); one task's round trip {1e3 * statistics.median(trips):.1f} ms")
    for key, run in projection.items():
        print(f"100 seeds x 3 strategies on {key}: {run['wall_h']:.2f} h")
    print(f"written to {out}")


if __name__ == "__main__":
    main()
