"""Simulated pick-and-place benchmark (MuJoCo) reproducing the paper's experiment (Section IV).

Needs the ``sim`` extra (``pip install skelgrasp[sim]``) and ``MUJOCO_GL=egl`` for offscreen
rendering. Modules, one concept each: :mod:`~skelgrasp.sim.objects` (meshes to physics
objects), :mod:`~skelgrasp.sim.world` (the cell), :mod:`~skelgrasp.sim.camera` (RGB-D and
segmentation), :mod:`~skelgrasp.sim.gripper` (motions), :mod:`~skelgrasp.sim.scenes`
(isolated and clutter layouts), :mod:`~skelgrasp.sim.planner` (the planner interface),
:mod:`~skelgrasp.sim.episode` (attempt, round and judge), :mod:`~skelgrasp.sim.benchmark`
(rounds in a process pool), :mod:`~skelgrasp.sim.report` (JSON, CSV, markdown, plots),
:mod:`~skelgrasp.sim.frames` (saved frames of a run),
:mod:`~skelgrasp.sim.cli` (the ``skelgrasp sim`` subcommand); and for sweeps,
:mod:`~skelgrasp.sim.executors` (rounds on a local pool or Ray), :mod:`~skelgrasp.sim.store`
(rounds on disk as they finish), :mod:`~skelgrasp.sim.sweep` (the sweep file and its
rounds), :mod:`~skelgrasp.sim.sweep_report` (CSV, markdown, best.toml, plots) and
:mod:`~skelgrasp.sim.sweep_cli` (the ``skelgrasp sweep`` subcommand).
"""

import os

# Before any module of the package imports MuJoCo: its GL backend is chosen at import.
os.environ.setdefault("MUJOCO_GL", "egl")
