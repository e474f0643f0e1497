"""Exact ray casting of tabletop test scenes: depth, RGB, labels and the ground truth.

A pinhole camera (default :data:`skelgrasp.types.KINECT_V1`) at the origin looks straight
down, along +z of the camera frame (x right, y down, z forward, metres; see
``skelgrasp.types``), at a table: the plane ``z = table_z`` (0.80 m by default). Primitives
stand on the table, each posed by the camera-frame ``(x, y)`` of its centre, a ``yaw`` (radians,
from +x toward +y, the image-angle convention of ``skelgrasp.types``) and a ``base``, the
height of its bottom above the table (metres; > 0 to stack it on something).

The primitives are closed solids in their own frames (:mod:`skelgrasp.solids`). Each
pixel's ray through its centre is intersected with every solid and the table, analytically;
the nearest hit wins. Depth is the hit's ``z``, not the ray length: the ray direction is
scaled to ``z = 1``, so the ray parameter is the depth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from skelgrasp.noise import KINECT_V1_NOISE, KinectNoise, kinect_noise
from skelgrasp.solids import TABLE_Z_M, Box, Cylinder, LShape, Primitive, Ring, Sphere
from skelgrasp.steps.rectangles import fold_angle
from skelgrasp.types import KINECT_V1, CameraIntrinsics, Grasp, GraspRect

PHOXI = CameraIntrinsics(516, 386, 552.5, 552.5, 255.5, 191.75)
"""A PhoXi as GQ-CNN's data calibrate it (``data/calib/phoxi/phoxi.intr``): bin-picking
frames as Dex-Net records them."""

TABLE_RGB = (150, 150, 150)
PALETTE = (
    (220, 60, 50), (40, 150, 220), (240, 190, 40), (60, 180, 90), (160, 80, 200),
    (240, 130, 40), (30, 190, 190), (230, 90, 160), (120, 100, 60), (100, 120, 240),
)
"""Object colours, object ``i`` (label ``i + 1``) gets ``PALETTE[i % len(PALETTE)]``."""


def project(intrinsics: CameraIntrinsics, point_m: tuple[float, float, float]
            ) -> tuple[float, float]:
    """Pixel ``(x, y)`` of a camera-frame point (metres)."""
    x, y, z = point_m
    return (intrinsics.fx * x / z + intrinsics.cx, intrinsics.fy * y / z + intrinsics.cy)


# --------------------------------------------------------------------------- rendering


@dataclass(frozen=True, eq=False)
class RenderedScene:
    """A rendered frame and its ground truth.

    ``depth``: ``H x W`` float64 metres (0 = missing once noise is added). ``rgb``:
    ``H x W x 3`` uint8. ``labels``: ``H x W`` int, 0 = table, ``i`` = ``objects[i - 1]``.
    """

    depth: np.ndarray
    rgb: np.ndarray
    labels: np.ndarray
    objects: tuple[Primitive, ...]
    intrinsics: CameraIntrinsics
    table_z: float

    def mask(self, label: int) -> np.ndarray:
        """``H x W`` bool: the visible pixels of object ``label`` (1-based)."""
        return self.labels == label

    def top_depth(self, label: int) -> float:
        """Depth of the highest point of object ``label`` (metres)."""
        return self.objects[label - 1].top_z(self.table_z)

    def centre_px(self, label: int) -> tuple[float, float]:
        """Pixel ``(x, y)`` of the top centre of object ``label`` (above ``(x, y)``)."""
        obj = self.objects[label - 1]
        return project(self.intrinsics, (obj.x, obj.y, obj.top_z(self.table_z)))


def render(
    objects: tuple[Primitive, ...] | list[Primitive],
    intrinsics: CameraIntrinsics = KINECT_V1,
    table_z: float = TABLE_Z_M,
) -> RenderedScene:
    """Ray-cast ``objects`` on the table; exact depth, labels, and a shaded RGB image.

    Parameters
    ----------
    objects : sequence of Primitive
        The solids, posed in the scene frame; object ``i`` gets label ``i + 1``.
    intrinsics : CameraIntrinsics
        The camera's pinhole model, pixels (default: the Kinect v1's).
    table_z : float, metres
        The table plane's depth below the top-down camera.
    """
    objects = tuple(objects)
    h, w = intrinsics.shape
    dx = ((np.arange(w) - intrinsics.cx) / intrinsics.fx)[None, :].repeat(h, axis=0)
    dy = ((np.arange(h) - intrinsics.cy) / intrinsics.fy)[:, None].repeat(w, axis=1)
    depth = np.full((h, w), float(table_z))
    labels = np.zeros((h, w), dtype=np.int32)
    for label, obj in enumerate(objects, start=1):
        block = _image_block(obj, intrinsics, table_z)
        if block is None:
            continue
        t = obj.hit(obj.rays(dx[block], dy[block], table_z))
        nearer = t < depth[block]
        depth[block] = np.where(nearer, t, depth[block])
        labels[block] = np.where(nearer, label, labels[block])
    return RenderedScene(depth=depth, rgb=_shade(depth, labels, dx, dy), labels=labels,
                         objects=objects, intrinsics=intrinsics, table_z=float(table_z))


def tilted_camera(tilt_rad: float, table_z: float = TABLE_Z_M
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The pose of a camera tilted about the scene's x axis, for views that are not top-down.

    It looks at the table point under the top-down camera, ``(0, 0, table_z)``, from the
    same distance.

    Parameters
    ----------
    tilt_rad : float, radians
        The tilt; 0 is the top-down camera.
    table_z : float, metres
        The table plane's depth below the top-down camera.

    Returns
    -------
    rotation : (3, 3) float array
        ``R``, the camera's axes in the scene frame as columns.
    centre : (3,) float array, metres
        ``c``, the camera's centre: a scene point ``p`` is ``R^T (p - c)`` in its frame.
    """
    ct, st = math.cos(tilt_rad), math.sin(tilt_rad)
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, ct, -st], [0.0, st, ct]])
    centre = np.array([0.0, 0.0, table_z]) - table_z * rotation[:, 2]
    return rotation, centre


def seen_from_above(grasp: Grasp, rotation: np.ndarray, centre: np.ndarray,
                    scene: RenderedScene) -> GraspRect:
    """A tilted camera's grasp as the top-down camera of ``scene`` would draw it.

    So that the grasp can be judged against the top-down camera's ground truth.

    Parameters
    ----------
    grasp : Grasp
        The grasp in the tilted camera's frame.
    rotation : (3, 3) float array
        The camera's axes in the scene frame, as columns (:func:`tilted_camera`).
    centre : (3,) float array, metres
        The camera's centre in the scene frame.
    scene : RenderedScene
        The top-down rendering, for its intrinsics.

    Returns
    -------
    GraspRect
        The grasp point's pixel and closing angle (radians) in the top-down image, and the
        paper's rectangle (10 cm by 2.5 cm) in pixels at the grasp point's depth.
    """
    p = rotation @ np.asarray(grasp.pose.position_m) + centre
    closing = rotation @ grasp.pose.rotation[:, 0]
    c = scene.intrinsics
    return GraspRect(center_px=(c.fx * p[0] / p[2] + c.cx, c.fy * p[1] / p[2] + c.cy),
                     angle_rad=float(fold_angle(math.atan2(closing[1], closing[0]))),
                     length_px=0.10 * c.fx / p[2], width_px=0.025 * c.fx / p[2])


def render_posed(objects: tuple[Primitive, ...] | list[Primitive], rotation: np.ndarray,
                 centre: np.ndarray, intrinsics: CameraIntrinsics = KINECT_V1,
                 table_z: float = TABLE_Z_M) -> RenderedScene:
    """Ray-cast ``objects`` for a camera at pose ``(rotation, centre)`` in the scene frame.

    Parameters
    ----------
    objects : sequence of Primitive
        The solids, posed in the scene frame; object ``i`` gets label ``i + 1``.
    rotation : (3, 3) float array
        The camera's axes in the scene frame, as columns (:func:`tilted_camera`).
    centre : (3,) float array, metres
        The camera's centre in the scene frame.
    intrinsics : CameraIntrinsics
        The camera's pinhole model, pixels (default: the Kinect v1's).
    table_z : float, metres
        The table plane's depth below the top-down camera.

    Returns
    -------
    RenderedScene
        Depth along this camera's optical axis (metres, 0 where nothing is hit within
        5 m), ``labels`` and ``rgb`` of this camera; ``objects`` and ``table_z`` stay in
        the scene frame.
    """
    objects = tuple(objects)
    h, w = intrinsics.shape
    ex = ((np.arange(w) - intrinsics.cx) / intrinsics.fx)[None, :].repeat(h, axis=0)
    ey = ((np.arange(h) - intrinsics.cy) / intrinsics.fy)[:, None].repeat(w, axis=1)
    # Scene-frame directions whose component along the optical axis is 1: t is the depth.
    d = np.stack([ex, ey, np.ones_like(ex)], axis=-1) @ rotation.T
    with np.errstate(divide="ignore"):
        table_t = np.where(d[..., 2] > 1e-9, (table_z - centre[2]) / d[..., 2], np.inf)
    depth = table_t.copy()
    labels = np.zeros((h, w), dtype=np.int32)
    origin = (float(centre[0]), float(centre[1]), float(centre[2]))
    for label, obj in enumerate(objects, start=1):
        t = obj.hit(obj.rays(d[..., 0], d[..., 1], table_z, origin, d[..., 2]))
        nearer = t < depth
        depth = np.where(nearer, t, depth)
        labels = np.where(nearer, label, labels)
    depth = np.where(np.isfinite(depth) & (depth < 5.0), depth, 0.0)
    return RenderedScene(depth=depth, rgb=_shade(depth, labels, ex, ey), labels=labels,
                         objects=objects, intrinsics=intrinsics, table_z=float(table_z))


def _image_block(obj: Primitive, intrinsics: CameraIntrinsics, table_z: float
                 ) -> tuple[slice, slice] | None:
    """The pixel rectangle that holds the solid's image, or ``None`` if it is out of view."""
    r = obj.reach
    pixels = np.array([project(intrinsics, (obj.x + sx * r, obj.y + sy * r, z))
                       for sx in (-1, 1) for sy in (-1, 1)
                       for z in (obj.top_z(table_z), table_z - obj.base)])
    c0, r0 = np.floor(pixels.min(axis=0)).astype(int) - 1
    c1, r1 = np.ceil(pixels.max(axis=0)).astype(int) + 2
    c0, r0 = max(c0, 0), max(r0, 0)
    c1, r1 = min(c1, intrinsics.width), min(r1, intrinsics.height)
    if c0 >= c1 or r0 >= r1:
        return None
    return slice(r0, r1), slice(c0, c1)


def _shade(depth: np.ndarray, labels: np.ndarray, dx: np.ndarray, dy: np.ndarray
           ) -> np.ndarray:
    """Flat colours times a Lambert term of the normal from the depth image, light at the
    camera; depth edges come out dark, which is fine for looking at."""
    points = np.stack([dx * depth, dy * depth, depth], axis=-1)
    normal = np.cross(np.gradient(points, axis=1), np.gradient(points, axis=0))
    length = np.linalg.norm(normal, axis=-1)
    facing = np.abs(normal[..., 2]) / np.where(length > 0, length, 1.0)
    colours = np.array((TABLE_RGB,) + tuple(PALETTE[(i - 1) % len(PALETTE)]
                                            for i in range(1, labels.max() + 1)), dtype=float)
    rgb = colours[labels] * (0.45 + 0.55 * facing)[..., None]
    return np.clip(np.rint(rgb), 0, 255).astype(np.uint8)


def add_noise(scene: RenderedScene, seed: int, model: KinectNoise = KINECT_V1_NOISE
              ) -> RenderedScene:
    """``scene`` with Kinect-like noise on its depth (see :mod:`skelgrasp.noise`).

    Parameters
    ----------
    scene : RenderedScene
        The noise-free rendering.
    seed : int
        The noise's seed: a seed fixes the depth.
    model : KinectNoise
        The noise model (default: the Kinect v1's).

    Returns
    -------
    RenderedScene
        Its depth noisy, in metres with 0 where unknown; the labels and objects stay the
        noise-free ground truth.
    """
    noisy = kinect_noise(scene.depth, np.random.default_rng(seed), model=model)
    return replace(scene, depth=noisy)


# --------------------------------------------------------------------------- scenes
# Every object below fits a 10 cm opening across some part and stands taller than 4 cm, so
# that fingers reaching 3 cm below its top stay above the table.


def box_scene(yaw: float = math.radians(30)) -> RenderedScene:
    """One 12 x 6 x 6 cm box near the image centre, its long side at ``yaw``."""
    return render([Box(x=0.01, y=-0.005, yaw=yaw, lx=0.12, ly=0.06, h=0.06)])


def cylinder_scene() -> RenderedScene:
    """One upright can, 7 cm across and 10 cm high."""
    return render([Cylinder(x=0.01, y=0.015, radius=0.035, h=0.10)])


def ball_scene() -> RenderedScene:
    """One 6.6 cm ball on the table (the ball of the design notes' pitfalls)."""
    return render([Sphere(x=-0.01, y=0.01, radius=0.033)])


def l_shape_scene() -> RenderedScene:
    """One L-shaped block, 14 x 14 cm, arms 3 cm wide, 5 cm high, whose centroid is off it.

    Returns
    -------
    RenderedScene
        The block; its centroid lies 1.6 cm off it, beyond what sensor noise can move it.
    """
    return render([LShape(x=0.0, y=0.0, yaw=math.radians(20), lx=0.14, ly=0.14,
                          arm_width=0.03, h=0.05)])


def ring_scene() -> RenderedScene:
    """One ring, 13 cm across with a 7 cm hole, 5 cm high: its centroid is in the hole.

    Returns
    -------
    RenderedScene
        The ring; its 3 cm wall keeps its two rims' boundary bands apart (each is ~0.3 r_s
        wide).
    """
    return render([Ring(x=0.005, y=-0.01, outer=0.065, inner=0.035, h=0.05)])


_PILE_HALF_M = 0.125
"""Half the side of the square the pile must stay in (metres)."""
_GRID_STEP_M = 0.002
"""Cell of the pile's height map, and the step of the slide: the gap of touching objects."""
_MAX_TOP_M = 0.15
"""Highest a stack may grow above the table (metres)."""


def tote(inner: float = 0.16, wall_h: float = 0.15) -> list[Box]:
    """A tote's four walls, 1 cm thick, around the table's centre."""
    t = 0.01
    return [Box(x=0.0, y=s * (inner + t / 2), lx=2 * inner + 2 * t, ly=t, h=wall_h)
            for s in (-1, 1)] + [Box(x=s * (inner + t / 2), y=0.0, lx=t, ly=2 * inner, h=wall_h)
                                 for s in (-1, 1)]


def clutter_scene(seed: int = 0) -> RenderedScene:
    """A dense pile of 6 to 10 boxes, cans (upright and lying) and balls in 25 x 25 cm.

    Objects are dropped one by one on a height map of the pile: most slide in from a random
    side until they touch the pile (within 2 mm), the others land on an object already there
    and rest on the highest top under their footprint. Deterministic for a ``seed``.
    """
    rng = np.random.default_rng(seed)
    count = int(rng.integers(6, 11))
    # The map reaches past the square so that a footprint sticking out of it is seen.
    axis = np.arange(-0.2, 0.2 + _GRID_STEP_M / 2, _GRID_STEP_M)
    gx, gy = np.meshgrid(axis, axis)
    outside = np.maximum(np.abs(gx), np.abs(gy)) > _PILE_HALF_M
    heights = np.zeros_like(gx)
    placed: list[Primitive] = []
    for _ in range(200 * count):
        if len(placed) == count:
            break
        obj = _random_object(rng)
        if placed and rng.random() < 0.3:
            under = placed[int(rng.integers(len(placed)))]
            spot = rng.normal(0.0, 0.015, size=2) + (under.x, under.y)
            obj = replace(obj, x=float(spot[0]), y=float(spot[1]))
        else:
            obj = _slide_in(obj, rng.uniform(0, 2 * math.pi), gx, gy, heights)
        cells = obj.footprint(gx, gy)
        if (cells & outside).any():
            continue
        obj = replace(obj, base=float(heights[cells].max()))
        if obj.base + obj.height > _MAX_TOP_M:
            continue
        heights[cells] = obj.base + obj.height
        placed.append(obj)
    if len(placed) < count:
        raise RuntimeError(f"clutter_scene({seed}) placed only {len(placed)} of {count}")
    return render(placed)


def _random_object(rng: np.random.Generator) -> Primitive:
    kind = rng.choice(["box", "box", "can", "lying_can", "ball"])
    yaw = float(rng.uniform(-math.pi / 2, math.pi / 2))
    if kind == "box":
        return Box(x=0.0, y=0.0, yaw=yaw, lx=float(rng.uniform(0.06, 0.12)),
                   ly=float(rng.uniform(0.03, 0.07)), h=float(rng.uniform(0.045, 0.08)))
    if kind == "can":
        return Cylinder(x=0.0, y=0.0, radius=float(rng.uniform(0.02, 0.04)),
                        h=float(rng.uniform(0.05, 0.12)))
    if kind == "lying_can":
        return Cylinder(x=0.0, y=0.0, yaw=yaw, radius=float(rng.uniform(0.025, 0.035)),
                        h=float(rng.uniform(0.08, 0.14)), upright=False)
    return Sphere(x=0.0, y=0.0, radius=float(rng.uniform(0.025, 0.04)))


def _slide_in(obj: Primitive, direction: float, gx: np.ndarray, gy: np.ndarray,
              heights: np.ndarray) -> Primitive:
    """``obj`` moved towards the pile's centre along ``direction`` from outside the pile,
    stopped one step before it would overlap the pile; at the centre if the table is empty."""
    occupied = heights > 0
    px, py = gx[occupied], gy[occupied]
    if px.size == 0:
        return obj
    ux, uy = math.cos(direction), math.sin(direction)
    start = float(np.hypot(px, py).max()) + obj.reach + _GRID_STEP_M
    last = replace(obj, x=start * ux, y=start * uy)
    for k in range(int(start / _GRID_STEP_M) - 1, -1, -1):
        moved = replace(obj, x=k * _GRID_STEP_M * ux, y=k * _GRID_STEP_M * uy)
        if moved.footprint(px, py).any():
            break
        last = moved
    return last
