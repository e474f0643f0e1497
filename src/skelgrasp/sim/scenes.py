"""Scene generation: the paper's two scenarios, ``isolated`` and ``clutter``, ``bin`` and
``pile``.

``isolated`` places the objects apart, each out of the others' gripper reach; ``clutter``
drops them one after another into a small area so that they pile up, then lets them settle;
``bin`` drops them the same way into the pick bin (its world needs ``pick_bin=True``);
``pile`` drops many more into the same bin, a heap that rises above its walls.
Everything is drawn from the given generator, so a seed fixes the scene.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from skelgrasp.sim.gripper import GripperDriver
from skelgrasp.transforms import random_quaternion

SCENARIOS = ("isolated", "clutter", "bin", "pile")
"""The scenarios; a new one goes at the end (a round's seed depends on its position)."""
CLUTTER_HALF_M = 0.10
"""Half side of the square the clutter pile is dropped into (m)."""


def settle(driver: GripperDriver, indices: list[int], max_s: float = 2.0) -> None:
    """Step until the objects ``indices`` rest (every speed under 5 mm/s) or ``max_s`` passes.

    Parameters
    ----------
    driver : GripperDriver
        Steps the world.
    indices : list of int
        The objects waited for.
    max_s : float, seconds
        The longest wait, simulated time.
    """
    world = driver.world
    elapsed = 0.0
    while elapsed < max_s:
        driver.step(0.1)
        elapsed += 0.1
        if all(world.object_speed(i) < 0.005 for i in indices):
            return


def _in_image(world, points_m: np.ndarray, margin_px: float) -> bool:
    """Whether every world point of ``points_m`` (``(n, 3)``) lies in front of the camera and
    projects ``margin_px`` inside its image."""
    to_camera = np.linalg.inv(world.layout.T_world_camera)
    p = points_m @ to_camera[:3, :3].T + to_camera[:3, 3]
    if not (p[:, 2] > 0).all():
        return False
    c = world.camera
    u, v = c.fx * p[:, 0] / p[:, 2] + c.cx, c.fy * p[:, 1] / p[:, 2] + c.cy
    return bool(((u >= margin_px) & (u < c.width - margin_px)
                 & (v >= margin_px) & (v < c.height - margin_px)).all())


def _in_view(world, xy: np.ndarray, radius_m: float, margin_px: float = 20.0) -> bool:
    """Whether a circle of ``radius_m`` round the table point ``xy`` projects ``margin_px``
    inside the image (eight points on it). Always true for the workspace's centre under the
    default camera; a low or tilted camera sees less of the table."""
    turns = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
    circle = np.stack([xy[0] + radius_m * np.cos(turns), xy[1] + radius_m * np.sin(turns),
                       np.zeros(8)], axis=1)
    return _in_image(world, circle, margin_px)


def place_isolated(driver: GripperDriver, rng: np.random.Generator, gap_m: float) -> list[int]:
    """Place every object of the world apart; returns the indices that found room.

    Objects are bounded by spheres of half their largest extent; two spheres keep at least
    ``gap_m`` (the gripper's reach: half the opening plus a finger) between them, and each
    sphere's footprint on the table lies in the camera's view: the detector leaves out what
    the image border cuts (it cannot be judged whole), so an object placed half out of view
    would be a miss of the scene, not of a strategy. What settles out of view all the same
    is left out (:func:`_kept`).

    Parameters
    ----------
    driver : GripperDriver
        Steps the world.
    rng : numpy.random.Generator
        Where and how each object falls.
    gap_m : float, metres
        The least gap between two objects' spheres.

    Returns
    -------
    list of int
        The placed objects' indices.
    """
    world = driver.world
    hx, hy = world.layout.workspace_half_m
    placed: list[tuple[np.ndarray, float]] = []
    indices: list[int] = []
    radii = [float(obj.extents_m.max()) / 2 for obj in world.objects]
    for i in sorted(range(len(radii)), key=lambda k: -radii[k]):  # big ones first pack better
        radius = radii[i]
        for _ in range(500):
            xy = rng.uniform([-hx + radius, -hy + radius], [hx - radius, hy - radius])
            if (all(np.linalg.norm(xy - p) >= radius + r + gap_m for p, r in placed)
                    and _in_view(world, xy, radius)):
                break
        else:
            continue
        placed.append((xy, radius))
        indices.append(i)
        world.set_object_pose(i, np.array([*xy, radius + 0.005]), random_quaternion(rng))
    settle(driver, indices)
    return _kept(world, indices, world.on_table)


def place_clutter(driver: GripperDriver, rng: np.random.Generator) -> list[int]:
    """Drop every object into a small square, one after another, into a pile.

    Objects that roll off the table while the pile settles (in ycb15 the orange and the
    baseball, two of ten in most rounds), or out of the camera's sight, are parked and left
    out, as the bin leaves out what lands outside it: the robot never saw them, so they are
    not objects it failed to clear.
    """
    world = driver.world
    indices = list(range(len(world.objects)))
    for i in indices:
        radius = float(world.objects[i].extents_m.max()) / 2
        top = max([world.object_pose(j)[0][2] for j in indices[:i]] + [0.0])
        xy = rng.uniform(-CLUTTER_HALF_M, CLUTTER_HALF_M, size=2)
        world.set_object_pose(i, np.array([*xy, top + radius + 0.08]), random_quaternion(rng))
        driver.step(0.25)
    settle(driver, indices, max_s=3.0)
    return _kept(world, indices, world.on_table)


def place_bin(driver: GripperDriver, rng: np.random.Generator) -> list[int]:
    """Drop every object into the pick bin, one after another, above its walls.

    Each object falls from above the walls (and the pile) at a point drawn over the bin's
    floor; objects that end up outside the bin after settling are parked and left out.
    """
    indices = _drop_into_bin(driver, rng)
    settle(driver, indices, max_s=3.0)
    return _kept(driver.world, indices, driver.world.in_pick_bin)


PILE_SETTLE_S = 6.0
"""The longest a pile is left to come to rest before the first frame (s of simulated time):
twenty objects take 3 - 5 s to stop shifting on each other."""


def place_pile(driver: GripperDriver, rng: np.random.Generator) -> list[int]:
    """Drop every object into the pick bin as :func:`place_bin` does, and let the heap
    settle until nothing moves (or :data:`PILE_SETTLE_S`).

    A heap of twenty rises above the walls, so what rests over the bin's floor is in the
    pile however high it lies; what fell outside the walls is parked and left out.

    Returns
    -------
    list of int
        The indices of the objects in the pile.
    """
    world = driver.world
    indices = _drop_into_bin(driver, rng)
    settle(driver, indices, max_s=PILE_SETTLE_S)
    half = world.layout.pick_bin_inner_half_m

    def over_floor(i: int) -> bool:
        x, y, z = world.object_pose(i)[0]
        return bool(abs(x) < half and abs(y) < half and z > -0.02)

    return _kept(world, indices, over_floor)


def _drop_into_bin(driver: GripperDriver, rng: np.random.Generator) -> list[int]:
    """Drop every object of the world into the pick bin, each from just above the walls or
    the heap, at a point drawn over the floor; returns their indices."""
    world = driver.world
    if not world.pick_bin:
        raise ValueError("the bin and pile scenarios need a world built with pick_bin=True")
    layout = world.layout
    indices = list(range(len(world.objects)))
    radii = [float(obj.extents_m.max()) / 2 for obj in world.objects]
    for i in indices:
        top = max([world.object_pose(j)[0][2] + radii[j] for j in indices[:i]]
                  + [layout.pick_bin_wall_height_m])
        half = max(layout.pick_bin_inner_half_m - radii[i], 0.01)
        xy = rng.uniform(-half, half, size=2)
        world.set_object_pose(i, np.array([*xy, top + radii[i] + 0.02]), random_quaternion(rng))
        driver.step(0.3)
    return indices


def _kept(world, indices: list[int], inside: Callable[[int], bool]) -> list[int]:
    """The objects ``inside`` says are in place and the camera sees whole; the others are
    parked and left out. (The detector leaves out what the image border cuts, as it cannot
    be judged whole: an object that settled half out of view is not one the robot failed
    to clear.)"""
    placed = []
    for i in indices:
        if inside(i) and seen_whole(world, i):
            placed.append(i)
        else:
            world.park(i)
    return placed


def seen_whole(world, i: int, margin_px: float = 2.0) -> bool:
    """Whether every vertex of object ``i`` projects ``margin_px`` inside the image.

    Parameters
    ----------
    world : World
        The cell.
    i : int
        The object's index.
    margin_px : float, pixels
        How far inside the image's border every vertex must project.
    """
    return _in_image(world, world.object_points(i), margin_px)


def place(driver: GripperDriver, scenario: str, rng: np.random.Generator) -> list[int]:
    """Lay out the world's objects for ``scenario``; returns the indices of placed objects.

    Parameters
    ----------
    driver : GripperDriver
        Steps the world.
    scenario : {"isolated", "clutter", "bin", "pile"}
        The layout.
    rng : numpy.random.Generator
        The layout's randomness.

    Returns
    -------
    list of int
        The placed objects' indices.
    """
    if scenario == "isolated":
        gripper = driver.world.gripper
        return place_isolated(driver, rng, gripper.max_opening_m / 2 + gripper.finger_thickness_m)
    if scenario == "clutter":
        return place_clutter(driver, rng)
    if scenario == "bin":
        return place_bin(driver, rng)
    if scenario == "pile":
        return place_pile(driver, rng)
    raise ValueError(f"unknown scenario {scenario!r}; choose from {', '.join(SCENARIOS)}")
