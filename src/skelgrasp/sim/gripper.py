"""Driving the simulated gripper: smooth Cartesian moves, force-limited closing, opening.

Every motion steps the physics of the :class:`~skelgrasp.sim.world.World`, checks for a
blow-up after each control period and can watch for collisions. Servo targets follow a
minimum-jerk profile so that a held object sees no step in acceleration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from skelgrasp.sim.world import World

CONTROL_STEPS = 5
"""Physics steps per control period (5 x 2 ms = 100 Hz)."""


class PhysicsBlowup(RuntimeError):
    """The simulation produced non-finite or absurd values; the round is invalid."""


@dataclass(frozen=True)
class MoveResult:
    """How a move ended: ``blocked_by`` is the body the gripper hit (``None`` if it did not)."""

    blocked_by: int | None = None
    contact_force_n: float = 0.0

    @property
    def blocked(self) -> bool:
        return self.blocked_by is not None


def _min_jerk(tau: float) -> float:
    return tau**3 * (10 - 15 * tau + 6 * tau * tau)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


class GripperDriver:
    """Moves the gripper of ``world``; speeds in m/s, forces in N."""

    def __init__(self, world: World, collision_force_n: float = 10.0) -> None:
        self.world = world
        self.collision_force_n = collision_force_n
        self._period = CONTROL_STEPS * world.model.opt.timestep

    def step(self, seconds: float) -> None:
        """Advance the physics by ``seconds`` with the current servo targets."""
        for _ in range(max(1, round(seconds / self._period))):
            self._advance()

    def _advance(self) -> None:
        mujoco.mj_step(self.world.model, self.world.data, CONTROL_STEPS)
        if self.world.unstable():
            raise PhysicsBlowup(f"physics blew up at t={self.world.data.time:.3f} s")

    def move(
        self,
        xyz: tuple[float, float, float] | np.ndarray,
        yaw: float | None = None,
        speed: float = 0.5,
        watch: set[int] | None = None,
        settle_s: float = 0.1,
    ) -> MoveResult:
        """Move the tool centre point to ``xyz`` (m) and ``yaw`` (rad) at up to ``speed``.

        With ``watch`` (body ids), stop as soon as the gripper presses on one of those bodies
        with more than ``collision_force_n``, holding where it is.

        Parameters
        ----------
        xyz : (3,) floats, metres
            The tool centre point's target, world frame.
        yaw : float, radians, optional
            Its target yaw; None: unchanged.
        speed : float, metres per second
            The highest speed.
        watch : set of int, optional
            Body ids that stop the move on contact.
        settle_s : float, seconds
            How long to hold at the target.

        Returns
        -------
        MoveResult
            Where the move ended and what it hit.
        """
        d = self.world.data
        start = d.ctrl[:4].copy()
        goal = start.copy()
        goal[:3] = xyz
        if yaw is not None:
            goal[3] = start[3] + _wrap(yaw - start[3])
        distance = max(float(np.linalg.norm(goal[:3] - start[:3])), 0.05 * abs(goal[3] - start[3]))
        # A minimum-jerk profile peaks at 1.875 x its mean speed.
        duration = max(1.875 * distance / speed, self._period)
        steps = max(1, math.ceil(duration / self._period))
        for k in range(1, steps + 1):
            d.ctrl[:4] = start + (goal - start) * _min_jerk(k / steps)
            self._advance()
            if watch:
                hit = self._pressing(watch)
                if hit is not None:
                    d.ctrl[:4] = self.world.tcp  # a real arm stops on a force limit
                    self.step(0.05)
                    return MoveResult(*hit)
        self.step(settle_s)
        return MoveResult()

    def _pressing(self, watch: set[int]) -> tuple[int, float] | None:
        """The watched body pushing the gripper up hardest, if above the collision force.

        Only the vertical part of the contact force counts: a finger that lands on top of
        something is blocked, one that brushes a side on the way down is not.
        """
        worst: tuple[int, float] | None = None
        for _, other, force in self.world.contacts_with(self.world.gripper_bodies):
            lift = abs(float(force[2]))
            if other in watch and lift > self.collision_force_n:
                if worst is None or lift > worst[1]:
                    worst = (other, lift)
        return worst

    def set_opening(self, opening_m: float, speed: float = 0.2) -> None:
        """Open (or close) the fingers to ``opening_m`` between the pads, at ``speed`` m/s."""
        d = self.world.data
        start = float(d.ctrl[4])
        goal = float(np.clip(opening_m / 2, 0.0, self.world.gripper.max_opening_m / 2))
        steps = max(1, math.ceil(abs(goal - start) / (speed / 2) / self._period))
        for k in range(1, steps + 1):
            d.ctrl[4:6] = start + (goal - start) * k / steps
            self._advance()
        self.step(0.1)

    def close(self, speed: float = 0.2, timeout_s: float = 1.5) -> float:
        """Close with the force limit until the fingers stall or meet; returns the opening (m).

        The servo targets run past the centre, so that a grasped object ends up squeezed with
        the full grip force rather than with whatever a position error gives.
        """
        d, world = self.world.data, self.world
        dofs = [world.model.jnt_dofadr[world.model.joint(n).id] for n in ("finger_a", "finger_b")]
        target = float(d.ctrl[4])
        rate = speed / 2 * self._period
        stalled = 0
        for _ in range(math.ceil(timeout_s / self._period)):
            target = max(target - rate, -0.006)
            d.ctrl[4:6] = target
            self._advance()
            fingers = d.qpos[world.finger_qpos]
            lagging = bool((fingers - target > 0.005).all())
            resting = bool(np.abs(d.qvel[dofs]).max() < 0.005)
            stalled = stalled + 1 if lagging and resting else 0
            if world.opening_m < 0.001 or stalled >= 5:
                break
        d.ctrl[4:6] = -0.006
        self.step(0.15)
        return world.opening_m
