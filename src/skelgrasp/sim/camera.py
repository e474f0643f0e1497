"""The RGB-D camera at the view pose: depth (metres), RGB and per-object segmentation.

Rendering is offscreen (set ``MUJOCO_GL=egl`` before importing mujoco). An OpenGL context is
costly to create (about a second), so each process keeps one and reuses it for every world;
only the per-model GPU buffers are rebuilt when the world changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from skelgrasp.sim.sensors import DARK_ALBEDO, DEFAULT_SENSOR, SensorModel, albedo, sensor_depth
from skelgrasp.sim.world import World


@dataclass(frozen=True, eq=False)
class Frame:
    """One camera frame.

    ``depth_m`` is ``H x W`` float32 z-depth in metres (0 = missing), ``rgb`` ``H x W x 3``
    uint8, ``segmentation`` ``H x W`` int32 object index (``-1`` = table, tote or nothing).
    ``clean_depth_m`` is the noise-free depth the noise model started from.
    """

    depth_m: np.ndarray
    rgb: np.ndarray
    segmentation: np.ndarray
    clean_depth_m: np.ndarray


_GL_CONTEXTS: dict[tuple[int, int], object] = {}


def _gl_context(width: int, height: int):
    """The process's OpenGL context for images of this size, created on first use."""
    key = (width, height)
    if key not in _GL_CONTEXTS:
        from mujoco.rendering.classic import gl_context

        context = gl_context.GLContext(width, height)
        context.make_current()
        _GL_CONTEXTS[key] = context
    context = _GL_CONTEXTS[key]
    context.make_current()
    return context


class Camera:
    """Renders the view camera of one :class:`World`.

    ``noise`` turns on the depth noise of ``sensor``
    (:func:`skelgrasp.sim.sensors.sensor_depth`; by default the Kinect-like noise of
    :func:`skelgrasp.noise.kinect_noise` alone). The image is the world's camera's.

    Parameters
    ----------
    world : World
        The cell, with its camera's intrinsics and pose.
    noise : bool
        Whether the depth is the sensor's (noise, shadows, losses) or exact.
    sensor : SensorModel
        The sensor simulated (:mod:`skelgrasp.sim.sensors`).
    """

    def __init__(self, world: World, noise: bool = True,
                 sensor: SensorModel = DEFAULT_SENSOR) -> None:
        self.world = world
        self.noise = noise
        self.sensor = sensor
        # Per object (and -1, the cell, last): which surfaces the sensor may lose.
        self._dark = np.array([albedo(o.rgba) < DARK_ALBEDO for o in world.objects] + [False])
        self._shiny = np.array([o.shiny for o in world.objects] + [False])
        intr = world.camera
        self._width, self._height = intr.width, intr.height
        _gl_context(self._width, self._height)
        self._scene = mujoco.MjvScene(world.model, maxgeom=2000)
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 0
        for group in (0, 1):  # static scene and objects' visual meshes; not collision hulls
            self._option.geomgroup[group] = 1
        self._context = mujoco.MjrContext(world.model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = world.model.camera("view").id
        self._rect = mujoco.MjrRect(0, 0, self._width, self._height)
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0  # 4x faster, and a depth camera sees none
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0
        segid = np.full(len(world.model.body_parentid), -1, dtype=np.int32)
        for i, body in enumerate(world.object_bodies):
            segid[body] = i
        self._body_to_object = segid

    def close(self) -> None:
        """Free the GPU buffers of this world (the process's GL context stays)."""
        _gl_context(self._width, self._height)
        self._context.free()

    def _render(self, segment: bool) -> tuple[np.ndarray, np.ndarray]:
        _gl_context(self._width, self._height)
        model, data = self.world.model, self.world.data
        mujoco.mjv_updateScene(model, data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = int(segment)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = int(segment)
        mujoco.mjr_render(self._rect, self._scene, self._context)
        rgb = np.empty((self._height, self._width, 3), dtype=np.uint8)
        depth = np.empty((self._height, self._width), dtype=np.float32)
        mujoco.mjr_readPixels(rgb, depth, self._rect, self._context)
        return np.flipud(rgb), np.flipud(depth)

    def _linear_depth(self, buffer: np.ndarray) -> np.ndarray:
        """Reversed depth-buffer values (1 at near, 0 at far) to z-depth in metres."""
        model = self.world.model
        near = model.vis.map.znear * model.stat.extent
        far = model.vis.map.zfar * model.stat.extent
        z = buffer.astype(np.float64)
        depth = near * far / (z * (far - near) + near)
        depth[z <= 0.0] = 0.0  # nothing hit: no measurement
        return depth.astype(np.float32)

    def _segmentation(self, idcolor: np.ndarray) -> np.ndarray:
        code = (idcolor[..., 0].astype(np.int64) + (idcolor[..., 1].astype(np.int64) << 8)
                + (idcolor[..., 2].astype(np.int64) << 16))
        n = self._scene.ngeom
        lookup = np.full(n + 1, -1, dtype=np.int32)
        model = self.world.model
        for g in self._scene.geoms[:n]:
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lookup[g.segid + 1] = self._body_to_object[model.geom_bodyid[g.objid]]
        return lookup[np.clip(code, 0, n)]

    def capture(self, rng: np.random.Generator | None = None) -> Frame:
        """Render a frame; ``rng`` drives the depth noise (required when noise is on)."""
        rgb, buffer = self._render(segment=False)
        clean = self._linear_depth(buffer)
        seg = self._segmentation(self._render(segment=True)[0])
        depth = clean
        if self.noise:
            if rng is None:
                raise ValueError("a noisy camera needs an rng")
            depth = np.asarray(sensor_depth(clean, self._dark[seg], self._shiny[seg], rng,
                                            sensor=self.sensor, focal_px=self.world.camera.fx),
                               dtype=np.float32)
        return Frame(depth, rgb, seg, clean)
