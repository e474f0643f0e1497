"""The benchmark: independent rounds over scenarios and strategies, run by a process pool.

A round is a pure function of its :class:`RoundJob`: the job's seed fixes the objects drawn,
the scene and the depth noise, and is the same for every strategy, so every strategy meets
the same scenes and the numbers do not depend on the number of workers.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skelgrasp.config import DetectorConfig, preset_config
from skelgrasp.errors import InputError
from skelgrasp.sim.episode import Attempt, Episode, FrameRecord, MotionParams
from skelgrasp.sim.executors import Executor, LocalExecutor
from skelgrasp.sim.frames import save_frame
from skelgrasp.sim.objects import ObjectModel, Skipped, list_objects, load_object_set
from skelgrasp.sim.planner import Planner, make_planner
from skelgrasp.sim.scenes import SCENARIOS
from skelgrasp.sim.sensors import SensorName, sensor_model
from skelgrasp.sim.world import TOTE_SCENARIOS, CellLayout, cell_gripper
from skelgrasp.types import KINECT_V1, CameraIntrinsics, GripperSpec


@dataclass(frozen=True)
class ScenarioPlan:
    """``rounds`` rounds of ``objects`` objects each in ``scenario``."""

    scenario: str
    rounds: int
    objects: int


PAPER_PROTOCOL = (ScenarioPlan("isolated", 5, 8), ScenarioPlan("clutter", 20, 10))
"""The paper's 5 rounds of isolated objects and 20 rounds in clutter (Section IV-D)."""
CLUTTER_REMOVAL = ("pile",)
"""Scenarios run by the field's clutter-removal protocol (VGN, GIGA): picking goes on until
the bin is empty or 3 attempts in a row fail, a frame without a grasp being one of them."""


@dataclass(frozen=True)
class BenchmarkConfig:
    """Everything that fixes a benchmark's numbers."""

    plans: tuple[ScenarioPlan, ...] = PAPER_PROTOCOL
    strategies: tuple[str, ...] = ("skeleton", "centroid", "major_axis")
    object_set: str = "ycb15"
    mesh_scale: float = 1.0
    seed: int = 0
    noise: bool = True
    gripper: GripperSpec | None = None
    """The gripper chosen (metres, newtons); None: the cell's (:attr:`gripper_spec`)."""
    camera: CameraIntrinsics = KINECT_V1
    motion: MotionParams = field(default_factory=MotionParams)
    camera_tilt_deg: float = 0.0
    """Tilt of the view camera about the table's x axis (:class:`CellLayout`)."""
    camera_height_m: float = 0.8
    """Height of the view camera above the table (:class:`CellLayout`)."""
    sensor: SensorName | None = None
    """The depth sensor's noise and dropouts (:mod:`skelgrasp.sim.sensors`; None: the
    Kinect-like noise alone). Its image is :attr:`camera`, which ``--sensor`` sets to the
    sensor's."""
    frames_dir: Path | None = None
    """Where every attempt's frame and overlay go (``--save-frames``); None saves nothing."""
    detectors: dict[str, DetectorConfig] = field(default_factory=dict)
    """The detector configuration of each strategy (``--config``, ``--set``); a strategy not
    in it runs its preset's (:func:`strategy_config`)."""

    @property
    def gripper_spec(self) -> GripperSpec:
        """The gripper the rounds run: :attr:`gripper`, or where none is chosen the cell's,
        :func:`~skelgrasp.sim.world.cell_gripper` of the plans' scenarios (the WSG-50 on the
        table, longer fingers over the pick bin). Derived when asked, so that a copy with
        other plans (``dataclasses.replace``) gets their cell's gripper."""
        if self.gripper is not None:
            return self.gripper
        return cell_gripper(plan.scenario for plan in self.plans)


@dataclass(frozen=True)
class RoundJob:
    """One round: which scenario, strategy and objects, and the seed of its randomness."""

    scenario: str
    strategy: str
    index: int
    seed: int
    objects: tuple[str, ...]


@dataclass(frozen=True)
class RoundResult:
    """A finished round; ``valid`` is False when the physics blew up (see ``end``)."""

    job: RoundJob
    objects: tuple[str, ...]
    """The objects actually placed (a broken mesh or no room leaves some out)."""
    cleared: tuple[str, ...]
    non_convex: tuple[str, ...]
    """The placed objects that are non-convex (:attr:`ObjectModel.non_convex`)."""
    attempts: tuple[Attempt, ...]
    end: str
    skipped: tuple[Skipped, ...]
    wall_s: float

    @property
    def valid(self) -> bool:
        return not self.end.startswith("invalid")


def _round_seed(seed: int, scenario: str, index: int) -> int:
    sequence = np.random.SeedSequence([seed, SCENARIOS.index(scenario), index])
    return int(sequence.generate_state(1, np.uint64)[0] >> 1)


def strategy_config(config: BenchmarkConfig, strategy: str) -> DetectorConfig:
    """The detector configuration ``strategy`` runs with in this benchmark."""
    if strategy in config.detectors:
        return config.detectors[strategy]
    return preset_config(strategy.partition("@")[2] or "default")


def layout_of(config: BenchmarkConfig) -> CellLayout:
    """The cell the benchmark's rounds run in (the camera's pose)."""
    return CellLayout(camera_height_m=config.camera_height_m,
                      camera_tilt_deg=config.camera_tilt_deg)


def check_view(config: BenchmarkConfig) -> None:
    """:class:`ValueError` unless the camera sees the table centre and not the tote."""
    layout = layout_of(config)
    T_camera_world = np.linalg.inv(layout.T_world_camera)
    camera = config.camera
    for corner in layout.tote_corners_m():
        x, y, z = T_camera_world[:3, :3] @ corner + T_camera_world[:3, 3]
        u, v = camera.fx * x / z + camera.cx, camera.fy * y / z + camera.cy
        if z > 0 and 0 <= u < camera.width and 0 <= v < camera.height:
            raise InputError(f"the place tote would be in the camera's view at tilt "
                             f"{config.camera_tilt_deg:g} deg and height "
                             f"{config.camera_height_m:g} m")


def plan_jobs(config: BenchmarkConfig, names: list[str]) -> list[RoundJob]:
    """The rounds of a benchmark, strategy by strategy over the same seeds and objects."""
    if not names:
        raise InputError(f"object set {config.object_set!r} has no usable object")
    jobs = []
    for plan in config.plans:
        for index in range(plan.rounds):
            seed = _round_seed(config.seed, plan.scenario, index)
            rng = np.random.default_rng(seed)
            # Without replacement while the set lasts; a round bigger than the set repeats.
            order = np.concatenate([rng.permutation(len(names))
                                    for _ in range(-(-plan.objects // len(names)))])
            objects = tuple(names[k] for k in order[:plan.objects])
            jobs += [RoundJob(plan.scenario, s, index, seed, objects) for s in config.strategies]
    return jobs


# ------------------------------------------------------------------------------- workers

_OBJECTS: dict[tuple[str, float, str], ObjectModel | Skipped] = {}
_PLANNERS: dict[tuple[str, GripperSpec, DetectorConfig], Planner] = {}
"""The process's planners by strategy, gripper and configuration (a sweep's rounds in one
worker run many configurations)."""


def _objects(config: BenchmarkConfig, names: tuple[str, ...]) -> tuple[list[ObjectModel],
                                                                      list[Skipped]]:
    """The round's objects, loaded once per process (a skipped mesh stays skipped)."""
    key = (config.object_set, config.mesh_scale)
    missing = sorted({n for n in names if (*key, n) not in _OBJECTS})
    if missing:
        loaded = load_object_set(config.object_set, config.mesh_scale, names=missing)
        for obj in loaded.objects:
            _OBJECTS[(*key, obj.name)] = obj
        for skip in loaded.skipped:
            _OBJECTS[(*key, skip.name)] = skip
    found = [_OBJECTS[(*key, n)] for n in names]
    skipped = {s.name: s for s in found if isinstance(s, Skipped)}
    return [o for o in found if isinstance(o, ObjectModel)], list(skipped.values())


def run_round(
    job: RoundJob, config: BenchmarkConfig, planner: Planner | None = None
) -> RoundResult:
    """Build the round's world, lay out the scene and run attempts until the round ends.

    Parameters
    ----------
    job : RoundJob
        The round: scenario, strategy, objects and seed.
    config : BenchmarkConfig
        What fixes the benchmark's numbers.
    planner : Planner, optional
        The grasp planner; None: the strategy's own (:func:`~skelgrasp.sim.planner.make_planner`).

    Returns
    -------
    RoundResult
        The round's attempts and how it ended (``valid`` False after a physics blow-up).
    """
    from skelgrasp.sim.camera import Camera
    from skelgrasp.sim.gripper import GripperDriver, PhysicsBlowup
    from skelgrasp.sim.scenes import place
    from skelgrasp.sim.world import build_world

    wall0 = time.perf_counter()
    objects, skipped = _objects(config, job.objects)
    gripper = config.gripper_spec
    if planner is None:
        settings = strategy_config(config, job.strategy)
        key = (job.strategy, gripper, settings)
        if key not in _PLANNERS:
            _PLANNERS[key] = make_planner(job.strategy, gripper, settings)
        planner = _PLANNERS[key]
    world = build_world(objects, gripper, config.camera, layout_of(config),
                        pick_bin=job.scenario in TOTE_SCENARIOS)
    camera = Camera(world, noise=config.noise, sensor=sensor_model(config.sensor))
    rng = np.random.default_rng(job.seed)
    on_frame: Callable[[FrameRecord], None] | None = None
    if config.frames_dir is not None:
        folder = config.frames_dir / job.scenario / job.strategy

        def on_frame(record: FrameRecord) -> None:
            save_frame(folder / f"r{job.index:03d}_a{record.index:02d}", record,
                       world.layout, config.camera, gripper, planner)

    try:
        try:
            placed = place(GripperDriver(world), job.scenario, rng)
        except PhysicsBlowup as exc:
            return RoundResult(job, (), (), (), (), f"invalid: while settling: {exc}",
                               tuple(skipped), time.perf_counter() - wall0)
        episode = Episode(world, planner, camera, config.motion, on_frame)
        if job.scenario in CLUTTER_REMOVAL:
            # At most 2 failures before each success and 3 after the last: the bound is
            # never what ends such a round.
            attempts, end = episode.run(rng, max_attempts=3 * len(placed) + 3,
                                        no_grasp_ends=False)
        else:
            attempts, end = episode.run(rng, max_attempts=2 * len(placed) + 3)
    finally:
        camera.close()
    names = tuple(world.objects[i].name for i in placed)
    cleared = tuple(world.objects[i].name for i in episode.cleared)
    non_convex = tuple(sorted({world.objects[i].name for i in placed
                               if world.objects[i].non_convex}))
    return RoundResult(job, names, cleared, non_convex, tuple(attempts), end, tuple(skipped),
                       time.perf_counter() - wall0)


def run_benchmark(
    config: BenchmarkConfig,
    workers: int | None = None,
    planners: dict[str, Planner] | None = None,
    progress: bool = True,
    executor: Executor | None = None,
) -> tuple[list[RoundResult], tuple[Skipped, ...]]:
    """Run every round; returns the results in job order and the meshes left out.

    A round that raises ends the run.

    Parameters
    ----------
    config
        The benchmark: scenarios, strategies, objects, camera, gripper, seed.
    workers
        This machine's worker processes when no ``executor`` is given (default: all cores;
        1: in this process).
    planners
        Planners by strategy name (a peer detector, say); names not in it are built-in
        strategies.
    progress
        Show a progress bar on stderr.
    executor
        Where the rounds run (a :class:`~skelgrasp.sim.executors.RayExecutor`, say: built-in
        strategies only); None: this machine's pool of ``workers``.
    """
    check_view(config)
    names, skipped = list_objects(config.object_set, config.mesh_scale,
                                  config.gripper_spec.max_opening_m)
    planners = planners or {}
    jobs = plan_jobs(config, names)
    for strategy in config.strategies:
        if strategy not in planners:
            make_planner(strategy, config.gripper_spec)  # fails early on an unknown name
    workers = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
    results: dict[RoundJob, RoundResult] = {}
    bar = _progress(len(jobs), progress)
    if executor is not None and planners:
        raise ValueError("an executor runs built-in strategies only")
    pool = executor or LocalExecutor(workers, raise_errors=True)
    tasks = [(job, config, planners.get(job.strategy)) for job in jobs]
    for k, outcome in pool.run(run_round, tasks):
        if isinstance(outcome, str):
            raise RuntimeError(f"{jobs[k].scenario} round {jobs[k].index} of "
                               f"{jobs[k].strategy}: {outcome}")
        results[jobs[k]] = outcome
        _advance(bar, outcome)
    if bar is not None:
        bar.close()
    return [results[job] for job in jobs], tuple(skipped)


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="round", desc="sim", dynamic_ncols=True)


def _advance(bar, result: RoundResult) -> None:
    if bar is None:
        return
    job = result.job
    wins = sum(a.outcome == "success" for a in result.attempts)
    bar.set_postfix_str(f"{job.scenario} {job.strategy} #{job.index}: "
                        f"{wins}/{len(result.attempts)} ok, {result.end}", refresh=False)
    bar.update()


def iter_attempts(results: list[RoundResult]) -> Iterator[tuple[RoundResult, Attempt]]:
    """Every attempt with the round it belongs to, in order."""
    for result in results:
        for attempt in result.attempts:
            yield result, attempt

