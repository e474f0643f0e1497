"""Where rounds run: this machine's process pool (``local``) or Ray tasks (``ray``).

An executor takes ``(job, config)`` pairs and yields ``(index, outcome)`` as rounds finish,
in any order: the :class:`~skelgrasp.sim.benchmark.RoundResult`, or a one-line reason when
the round raised (an exception in a planner, a worker that died). A round is a pure function
of its pair, so the numbers do not depend on the executor or on the number of workers.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Literal, Protocol, get_args

from skelgrasp.errors import InputError
from skelgrasp.sim.benchmark import BenchmarkConfig, RoundJob, RoundResult, run_round

ExecutorName = Literal["local", "ray"]
EXECUTORS: tuple[ExecutorName, ...] = get_args(ExecutorName)
Outcome = RoundResult | str
Task = tuple[RoundJob, BenchmarkConfig]


class Executor(Protocol):
    """Runs rounds: :meth:`run` yields ``(index, outcome)`` as they finish, :meth:`close`
    releases what the executor holds."""

    def run(self, tasks: Sequence[Task]) -> Iterator[tuple[int, Outcome]]: ...

    def close(self) -> None: ...


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


class LocalExecutor:
    """Rounds in ``workers`` spawned processes on this machine (1: in this process)."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)

    def run(self, tasks: Sequence[Task]) -> Iterator[tuple[int, Outcome]]:
        if self.workers == 1 or len(tasks) == 1:
            for index, (job, config) in enumerate(tasks):
                try:
                    outcome: Outcome = run_round(job, config)
                except Exception as exc:  # a failed round is recorded, the sweep goes on
                    outcome = _reason(exc)
                yield index, outcome
            return
        # Spawned workers import the package afresh, which sets MUJOCO_GL before MuJoCo.
        with ProcessPoolExecutor(min(self.workers, len(tasks)),
                                 mp_context=get_context("spawn")) as pool:
            futures = {pool.submit(run_round, job, config): k
                       for k, (job, config) in enumerate(tasks)}
            for future in as_completed(futures):
                try:
                    outcome = future.result()
                except Exception as exc:  # a round that raised, or a worker that died
                    outcome = _reason(exc)
                yield futures[future], outcome

    def close(self) -> None:
        """Nothing to release: each :meth:`run` has its own pool."""


class RayExecutor:
    """Rounds as Ray tasks (one CPU each): on a local Ray with ``workers`` CPUs, or on the
    running cluster at ``address`` (``auto``, ``ray://HOST:10001``, ``HOST:6379``), whose
    nodes have skelgrasp with the ``sim`` extra installed."""

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        try:
            import ray
        except ImportError as err:
            raise InputError(f"--executor ray needs the ray extra (pip install "
                             f"'skelgrasp[ray]'): {err}") from None
        self._ray = ray
        self.address = address
        self.workers = workers
        self._remote = None

    def _start(self) -> None:
        ray = self._ray
        if not ray.is_initialized():
            if self.address:
                try:
                    ray.init(address=self.address, log_to_driver=False)
                except ConnectionError as err:
                    raise InputError(f"no Ray cluster at {self.address}: {err}") from None
            else:
                # Ray's memory monitor kills the tasks of a local Ray when the machine runs
                # low on memory, whoever uses it (on a shared machine: someone else's job);
                # the system's own limits stay. A cluster keeps its own setting.
                os.environ.setdefault("RAY_memory_monitor_refresh_ms", "0")
                ray.init(num_cpus=self.workers or os.cpu_count() or 1, include_dashboard=False,
                         log_to_driver=False, object_store_memory=200 * 1024 ** 2)
        # No retries inside Ray: a failed round is recorded and retried by the sweep.
        self._remote = ray.remote(num_cpus=1, max_retries=0)(run_round)

    def run(self, tasks: Sequence[Task]) -> Iterator[tuple[int, Outcome]]:
        ray = self._ray
        if self._remote is None:
            self._start()
        pending = {self._remote.remote(job, config): k for k, (job, config) in enumerate(tasks)}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                index = pending.pop(ref)
                try:
                    outcome: Outcome = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:
                    outcome = _reason(exc.cause if exc.cause is not None else exc)
                except ray.exceptions.RayError as exc:  # a worker or node that died
                    outcome = _reason(exc)
                yield index, outcome

    def close(self) -> None:
        if self._ray.is_initialized():
            self._ray.shutdown()


def make_executor(name: str, workers: int | None = None, address: str | None = None
                  ) -> Executor:
    """The executor called ``name`` (one of :data:`EXECUTORS`)."""
    if name == "local":
        if address is not None:
            raise InputError("--address goes with --executor ray")
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(workers, address)
    raise InputError(f"unknown executor {name!r}; choose from {', '.join(EXECUTORS)}")
