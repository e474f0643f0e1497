"""Where rounds run: this machine's process pool (``local``) or Ray tasks (``ray``).

An executor calls a function (a round: :func:`~skelgrasp.sim.benchmark.run_round`) on each
task, a tuple of its arguments, and yields ``(index, outcome)`` as the calls finish, in any
order: what the function returned, or a one-line reason when it raised (an exception in a
planner, a worker that died). A round is a pure function of its arguments, so the numbers
do not depend on the executor or on the number of workers. This is the simulator's one
process pool: :func:`~skelgrasp.sim.benchmark.run_benchmark` and the sweeps both run here.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any, Literal, Protocol, TypeVar, get_args

from skelgrasp.errors import InputError

ExecutorName = Literal["local", "ray"]
EXECUTORS: tuple[ExecutorName, ...] = get_args(ExecutorName)
Result = TypeVar("Result")
Task = tuple[Any, ...]
"""The arguments of one call (picklable, for a process or a Ray task)."""


class Executor(Protocol):
    """Runs rounds: :meth:`run` yields ``(index, outcome)`` as they finish, :meth:`close`
    releases what the executor holds."""

    def run(self, work: Callable[..., Result], tasks: Sequence[Task]
            ) -> Iterator[tuple[int, Result | str]]:
        """``work(*task)`` for every task, yielding ``(index into tasks, outcome)`` as each
        finishes; the outcome is the result, or the reason (a string) the call raised.

        Yields
        ------
        index : int
            The task's index in ``tasks``, in the order the tasks finish.
        outcome : result or str
            What ``work`` returned, or why it raised.
        """

    def close(self) -> None: ...


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


class LocalExecutor:
    """Rounds in ``workers`` spawned processes on this machine (1: in this process).

    With ``raise_errors`` a call that raises ends the run with its own exception (and
    traceback) instead of yielding its reason: a benchmark run stops at a bug, a sweep
    records the failed round and goes on.
    """

    def __init__(self, workers: int | None = None, *, raise_errors: bool = False) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)
        self.raise_errors = raise_errors

    def run(self, work: Callable[..., Result], tasks: Sequence[Task]
            ) -> Iterator[tuple[int, Result | str]]:
        """In this process for one worker or one task, else in spawned processes."""
        if self.workers == 1 or len(tasks) == 1:
            for index, task in enumerate(tasks):
                yield index, self._outcome(lambda task=task: work(*task))
            return
        # Spawned workers import the package afresh, which sets MUJOCO_GL before MuJoCo.
        with ProcessPoolExecutor(min(self.workers, len(tasks)),
                                 mp_context=get_context("spawn")) as pool:
            futures = {pool.submit(work, *task): k for k, task in enumerate(tasks)}
            for future in as_completed(futures):
                yield futures[future], self._outcome(future.result)

    def _outcome(self, call: Callable[[], Result]) -> Result | str:
        try:
            return call()
        except Exception as exc:  # a call that raised, or a worker that died
            if self.raise_errors:
                raise
            return _reason(exc)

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
        self._started = False
        self._remotes: dict[Callable[..., Any], Any] = {}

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
        self._started = True

    def run(self, work: Callable[..., Result], tasks: Sequence[Task]
            ) -> Iterator[tuple[int, Result | str]]:
        """As Ray tasks of one CPU each, started on the first call (no retries in Ray)."""
        ray = self._ray
        if not self._started:
            self._start()
        if work not in self._remotes:
            # No retries inside Ray: a failed round is recorded and retried by the sweep.
            self._remotes[work] = ray.remote(num_cpus=1, max_retries=0)(work)
        remote = self._remotes[work]
        pending = {remote.remote(*task): k for k, task in enumerate(tasks)}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                index = pending.pop(ref)
                try:
                    outcome: Result | str = ray.get(ref)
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
    """The executor called ``name`` (one of :data:`EXECUTORS`).

    Parameters
    ----------
    name : {"local", "ray"}
        The executor.
    workers : int, optional
        How many rounds at once; None: the executor's default.
    address : str, optional
        A Ray cluster's address (``ray`` only).

    Returns
    -------
    Executor
    """
    if name == "local":
        if address is not None:
            raise InputError("--address goes with --executor ray")
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(workers, address)
    raise InputError(f"unknown executor {name!r}; choose from {', '.join(EXECUTORS)}")
