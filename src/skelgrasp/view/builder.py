"""The view's builder: a depth frame to its :class:`~skelgrasp.types.TopDownView`.

The stages in order: the camera samples (:mod:`.sampling`), the support plane
(:mod:`.support`) and the samples in its frame (:mod:`.support_frame`), the workspace
(:mod:`.workspace`, :mod:`.walls`), the intruders (:mod:`.intruders`), the view's extent
(:mod:`.extent`), the render (:mod:`.render`); then, once per way of filling the shadows,
the fill (:mod:`.fill`, :mod:`.shadows`) and the tote's ring (:mod:`.ring`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import cv2
import numpy as np

from skelgrasp.errors import InputError
from skelgrasp.masks import (
    dilated,
    largest_part,
)
from skelgrasp.morphology import erode_ellipse
from skelgrasp.types import (
    VIRTUAL_HEIGHT_M,
    CameraIntrinsics,
    SupportPlane,
    TopDownView,
    support_points_to_camera,
)
from skelgrasp.view.extent import extent, view_grid
from skelgrasp.view.fill import fill
from skelgrasp.view.intruders import intruders, view_edge
from skelgrasp.view.render import (
    RenderGrid,
    closed,
    layers,
    render,
    repeat,
    view_cells,
)
from skelgrasp.view.ring import container_inside
from skelgrasp.view.sampling import (
    SUPPORT_STRIDE_PX,
    camera_points,
    rays,
    samples,
    sampling,
    sparse_spacing_cells,
)
from skelgrasp.view.shadows import Sightlines
from skelgrasp.view.support import fit_support
from skelgrasp.view.support_frame import SupportFrame, to_support_frame
from skelgrasp.view.walls import ABOVE_WALLS_M, WALL_FOOT_M, tote_walls
from skelgrasp.view.workspace import Workspace, convex_hull, hull_cells, in_hull

if TYPE_CHECKING:
    from skelgrasp.config import DetectorConfig


class NoView(Exception):
    """A frame with no top-down view to run the steps on; ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclasses.dataclass(frozen=True)
class ViewParams:
    """The view's parameters (:meth:`from_config` takes them from a detector's config)."""

    resolution_m: float
    """Size of a view cell on the support (metres)."""
    max_size_m: float
    """The view covers at most this much of the support along each axis, centred on the
    objects (bounds the cost on a wide table; metres)."""
    margin_m: float
    """How far around the objects the view reaches (a gripper's opening and more: the
    fingers must be judged there; metres)."""
    reach_m: float
    """How far from an object cell the gripper's checks look (its palm's half diagonal,
    metres): shadows farther away are filled like dropouts, at no cost."""
    support_tolerance_m: float
    """The support fit's inlier distance (metres, :func:`.support.fit_support`)."""
    support_iterations: int
    """The support fit's hypotheses."""
    support_behind_m: float
    """How far behind a support hypothesis points count against it (metres)."""
    min_object_height_m: float
    """The least object height (metres, :func:`.support_frame.object_height`)."""
    support_noise_sigmas: float
    """The object height in standard deviations of the support's heights."""
    noisy_object_height_m: float
    """The most object height (metres)."""
    workspace_margin_m: float
    """The default workspace (the support's convex hull) shrinks by this, so the foot of a
    wall is not an object (metres)."""
    sparse_surface_m: float
    """How far apart a sparse surface's samples may lie (metres, :mod:`.sparse`; 0: no
    sparse surfaces)."""

    @classmethod
    def from_config(cls, config: DetectorConfig, *, margin_m: float, reach_m: float
                    ) -> ViewParams:
        """The view's parameters from a detector's config.

        Parameters
        ----------
        config
            The detector's config (its fields of the same names; ``view_resolution_m`` and
            ``view_max_size_m`` give ``resolution_m`` and ``max_size_m``).
        margin_m, reach_m
            What the gripper gives: how far around the objects the view reaches, and how far from
            an object the gripper's checks look (metres).

        Returns
        -------
        The parameters.
        """
        return cls(resolution_m=config.view_resolution_m, max_size_m=config.view_max_size_m,
                   margin_m=margin_m, reach_m=reach_m,
                   support_tolerance_m=config.support_tolerance_m,
                   support_iterations=config.support_iterations,
                   support_behind_m=config.support_behind_m,
                   min_object_height_m=config.min_object_height_m,
                   support_noise_sigmas=config.support_noise_sigmas,
                   noisy_object_height_m=config.noisy_object_height_m,
                   workspace_margin_m=config.workspace_margin_m,
                   sparse_surface_m=config.sparse_surface_m)


@dataclasses.dataclass(frozen=True, eq=False)
class _Samples:
    """The camera samples (:mod:`.sampling`): ``h x w`` depth ``z`` (float32 metres, NaN
    missing) and where it holds one (``ok``), the rays of their columns and rows, the pixel
    step and the render block."""

    z: np.ndarray
    ok: np.ndarray
    ray_x: np.ndarray
    ray_y: np.ndarray
    stride: int
    block: int


@dataclasses.dataclass(frozen=True, eq=False)
class _Space:
    """Per sample, which lie in the workspace (``in_space``) and which are raised and not a
    tote's walls; the support's hull (None for a user's workspace) and the inside of a
    tote's walls (None without them)."""

    in_space: np.ndarray
    raised: np.ndarray
    hull: np.ndarray | None
    enclosed: np.ndarray | None


def view_builder(depth: np.ndarray, camera: CameraIntrinsics, params: ViewParams, *,
                 support: SupportPlane | None = None, workspace: Workspace | None = None,
                 object_mask: np.ndarray | None = None) -> UnfilledView:
    """The :class:`TopDownView` of a checked depth frame, all but its shadows' fill.

    Each fill costs a fraction of the whole, so a second way of filling them is cheap
    (:meth:`UnfilledView.filled`).

    Parameters
    ----------
    depth
        ``H x W`` depth, metres (0 or NaN missing).
    camera
        Its intrinsics (pixels).
    params
        The view's parameters.
    support
        A calibrated support plane (camera frame), or None to fit one to this frame.
    workspace
        The user's workspace, replacing the default one.
    object_mask
        Where the objects are, when that is known (``H x W`` bool, camera pixels: a
        simulator's segmentation): it replaces the estimated objects
        (:func:`with_objects`), and the view covers them.

    Returns
    -------
    The view but for its shadows' fill.

    Raises
    ------
    NoView
        ``"no support plane found"``, ``"nothing in the workspace"``: there is no view to
        run the steps on (a normal result, not bad input).
    InputError
        ``object_mask`` is not the depth's shape.
    """
    if object_mask is not None and np.shape(object_mask) != depth.shape:
        raise InputError(f"object_mask is {np.shape(object_mask)} but depth is {depth.shape}")
    found = _camera_samples(depth, camera, params.resolution_m)
    estimated = support is None
    if support is None:
        support = _fitted_support(found, params)
    edge = view_edge(found.z)
    frame = to_support_frame(found.z, found.ray_x, found.ray_y, support,
                             tolerance_m=params.support_tolerance_m,
                             min_object_height_m=params.min_object_height_m,
                             support_noise_sigmas=params.support_noise_sigmas,
                             noisy_object_height_m=params.noisy_object_height_m,
                             sparse_surface_m=params.sparse_surface_m)
    if workspace is None:
        space = _default_space(frame, edge, params)
    else:
        space = _user_space(frame, workspace, depth.shape, found.stride)
    candidates = _candidates(found, space, edge, object_mask)
    low, high = extent(frame.x, frame.y, candidates, params.max_size_m, params.margin_m)
    block, resolution_m = found.block, params.resolution_m
    view_camera, coarse = view_grid(low, high, resolution_m=resolution_m, block=block)
    heights, objects, cells, fine = render(
        (frame.x, frame.y, frame.h),
        (found.ok, candidates, frame.raised & ~candidates, space.in_space),
        RenderGrid.of(view_camera, block), np.float32(frame.object_height_m))
    # Only shadows within a gripper's reach of an object can meet a finger or the palm.
    reach = 2 * int(math.ceil(params.reach_m / (resolution_m * block))) + 1
    return UnfilledView(
        params=params, support=support, support_estimated=estimated, frame=frame,
        camera=camera, view_camera=view_camera, origin_m=(float(low[0]), float(high[1])),
        block=block, depth=depth, object_mask=object_mask,
        cut_off=None if space.enclosed is None else view_cells(
            frame.x, frame.y, frame.h, candidates & edge, view_camera, view_camera.shape),
        heights=heights,
        area=hull_cells(space.hull, view_camera, resolution_m * block, coarse, block),
        sightlines=Sightlines(z=found.z, stride=found.stride, camera=camera,
                              support_to_camera=frame.pose, view_camera=view_camera,
                              block=block, tolerance_m=params.support_tolerance_m),
        near_objects=dilated(objects, np.ones((reach, reach), np.uint8)),
        objects=_view_objects(found, frame, candidates, (objects, fine), camera,
                              resolution_m),
        sparse_sources=_sparse_sources(frame, candidates, view_camera, block),
        in_space_cells=repeat(cells, block))


def _camera_samples(depth: np.ndarray, camera: CameraIntrinsics, resolution_m: float
                    ) -> _Samples:
    """The frame's camera samples for a view of cells of ``resolution_m``."""
    stride, block = sampling(depth, camera, resolution_m)
    z, ok = samples(depth, stride)
    ray_x, ray_y = rays(camera, depth.shape, stride)
    return _Samples(z=z, ok=ok, ray_x=ray_x, ray_y=ray_y, stride=stride, block=block)


def _fitted_support(found: _Samples, params: ViewParams) -> SupportPlane:
    """The support plane fitted to a sparse grid of the samples (every
    :data:`.sampling.SUPPORT_STRIDE_PX` pixels); :class:`NoView` without one."""
    coarse = max(1, SUPPORT_STRIDE_PX // found.stride)
    fitted = fit_support(
        camera_points(found.z[::coarse, ::coarse], found.ok[::coarse, ::coarse],
                      found.ray_x[0, ::coarse], found.ray_y[::coarse, 0]),
        tolerance_m=params.support_tolerance_m, iterations=params.support_iterations,
        behind_m=params.support_behind_m)
    if fitted is None:
        raise NoView("no support plane found")
    return fitted[0]


def _default_space(frame: SupportFrame, edge: np.ndarray, params: ViewParams) -> _Space:
    """The default workspace: inside a tote's walls, where the camera looks into one (the
    pile may hide its floor and run on past the image's border); else the support's convex
    hull. Shrunk by the margin either way. :class:`NoView` where the support has no hull."""
    lx, ly, h = frame.x, frame.y, frame.h
    margin_m = params.workspace_margin_m
    raised, enclosed = frame.raised, None
    walls = tote_walls(frame, edge, tolerance_m=params.support_tolerance_m)
    on_floor = frame.on_support
    if walls is not None:
        # Inside the walls and below their top: an arm reaching in from above is not.
        foot_m = max(margin_m, WALL_FOOT_M)
        with np.errstate(invalid="ignore"):
            enclosed = (walls.samples_inside(margin_m=-walls.tolerance_m)
                        & (h <= walls.top_m + ABOVE_WALLS_M))
        on_floor = on_floor & enclosed
        # The walls and their feet are not objects, nor what joins a pile to them (they
        # still stand over what lies against them: frame.raised blocks in the render).
        raised = raised & ~walls.near(h, inner_m=foot_m)
    # A few thousand points outline the support as well as all of them.
    step = max(1, int(math.sqrt(on_floor.sum() / 3000)))
    # Its largest connected piece: other surfaces that happen to lie in the plane (a shelf
    # beside the tote, the floor beyond a table) do not widen the workspace.
    hull = convex_hull(lx[::step, ::step], ly[::step, ::step],
                       largest_part(on_floor[::step, ::step]))
    if hull is None:
        raise NoView("no support plane found")
    in_space = (enclosed if enclosed is not None else
                in_hull(lx, ly, hull, margin_m, max(params.resolution_m, margin_m / 3)))
    return _Space(in_space=in_space, raised=raised, hull=hull, enclosed=enclosed)


def _user_space(frame: SupportFrame, workspace: Workspace, shape: tuple[int, int],
                stride: int) -> _Space:
    """The user's ``workspace`` at the samples (``shape``: the frame's pixels)."""
    in_space = workspace.in_box(np.stack([frame.x, frame.y, frame.h], axis=-1))
    image = workspace.image_mask(shape)
    if image is not None:
        in_space &= image[::stride, ::stride]
    return _Space(in_space=in_space, raised=frame.raised, hull=None, enclosed=None)


def _candidates(found: _Samples, space: _Space, edge: np.ndarray,
                object_mask: np.ndarray | None) -> np.ndarray:
    """The object samples: raised, in the workspace and not intruders, or where the known
    ``object_mask`` is; :class:`NoView` for none."""
    if object_mask is None:
        # Intruders are judged on everything raised, in the workspace or not: the foot of
        # a room's wall lies in the support's area, but the wall runs on to the image
        # border.
        raised = space.raised
        candidates = raised & space.in_space & ~intruders(
            raised, found.z, edge if space.enclosed is None else edge & ~space.enclosed)
    else:
        candidates = np.asarray(object_mask, dtype=bool)[::found.stride, ::found.stride] \
            & found.ok
    if not candidates.any():
        raise NoView("nothing in the workspace")
    return candidates


def _view_objects(found: _Samples, frame: SupportFrame, candidates: np.ndarray,
                  rendered: tuple[np.ndarray, np.ndarray], camera: CameraIntrinsics,
                  resolution_m: float) -> np.ndarray:
    """The objects at the view's cells, from the render cells' and the view cells' object
    flags (``rendered``, :func:`.render.render`)."""
    objects, fine = rendered
    block = found.block
    if block == 1:
        return objects
    # A render cell is as high as its highest sample, so objects would grow by up to a
    # block at their rims, and a staircase rim grows a skeleton spur at every stair: the
    # objects' extent comes from the samples themselves at the view's cells, closed over
    # the gaps between samples.
    # Where the camera sees the support at a slant (a tilted camera, the far side of a
    # tote), its samples lie farther apart there than at the median depth the block was
    # made for: the closing spans the gaps where the object samples are sparsest.
    rotation = frame.pose[:3, :3].astype(np.float32)
    size = 2 * max(block, sparse_spacing_cells(
        found.z, found.ray_x, found.ray_y, candidates, rotation[:, 2], stride=found.stride,
        focal_px=0.5 * (camera.fx + camera.fy), resolution_m=resolution_m)) + 1
    return closed(fine, size, within=objects, block=block)


def _sparse_sources(frame: SupportFrame, candidates: np.ndarray, view_camera: CameraIntrinsics,
                    block: int) -> np.ndarray | None:
    """The render cells of the object samples of sparse surfaces, or None for none."""
    flags = frame.sparse & candidates
    if not flags.any():
        return None
    rows, cols = view_camera.height // block, view_camera.width // block
    cells = view_cells(frame.x, frame.y, frame.h, flags, view_camera, (rows * block, cols * block))
    return cells.reshape(rows, block, cols, block).any(axis=(1, 3))


@dataclasses.dataclass(frozen=True, eq=False)
class UnfilledView:
    """A frame's top-down view before its shadows are filled (:func:`view_builder`)."""

    params: ViewParams
    support: SupportPlane
    """The support plane (camera frame)."""
    support_estimated: bool
    """Whether it was fitted to this frame."""
    frame: SupportFrame
    """The camera samples in the support's frame."""
    camera: CameraIntrinsics
    """The depth camera."""
    view_camera: CameraIntrinsics
    """The view's virtual camera."""
    origin_m: tuple[float, float]
    """The support ``(x, y)`` of the view's top left corner (metres)."""
    block: int
    """View cells per side of a render cell."""
    depth: np.ndarray
    """The frame's ``H x W`` depth (metres)."""
    object_mask: np.ndarray | None
    """The known objects (``H x W`` bool, camera pixels), or None."""
    cut_off: np.ndarray | None
    """View cells of objects the view's edge cuts off (inside a tote's walls), or None."""
    heights: np.ndarray
    """``rows x cols`` float32 render cells, metres (:data:`.render.UNSEEN_M` unseen)."""
    area: np.ndarray
    """``rows x cols`` bool render cells over the support's hull: holes there are filled."""
    sightlines: Sightlines
    """What the shadows are judged from."""
    near_objects: np.ndarray
    """``rows x cols`` bool render cells within the gripper's reach of an object."""
    objects: np.ndarray
    """View cells of objects, bool."""
    sparse_sources: np.ndarray | None
    """``rows x cols`` bool render cells with an object sample of a sparse surface
    (:mod:`.sparse`), or None for none."""
    in_space_cells: np.ndarray
    """View cells a workspace sample fell in, bool."""

    def filled(self, shadows_hide: bool) -> TopDownView:
        """The view with its unseen cells filled.

        Parameters
        ----------
        shadows_hide
            Fill occlusion shadows with what could hide in them (True), or with the support
            around them, like dropouts (False).

        Returns
        -------
        The top-down view.
        """
        params, block = self.params, self.block
        object_h = self.frame.object_height_m
        filled_heights, filled_coarse, shadowed, sparse_coarse = fill(
            self.heights, self.area, self.sightlines.top if shadows_hide else None,
            object_height_m=object_h, reach=self.near_objects, sparse=None
            if self.sparse_sources is None else
            (self.sparse_sources, params.sparse_surface_m / (params.resolution_m * block)))
        depth_m, height_m, raised, filled, shadowed = layers(
            filled_heights, filled_coarse, shadowed, block, np.float32(object_h))
        found = self.objects & raised
        # A gap that was filled inside an object is object too.
        found |= filled & raised & _near(found)
        space = self.in_space_cells | (filled & _near(self.in_space_cells))
        sparse = None
        if sparse_coarse.any():
            # Between a sparse surface's samples lies its object (:mod:`.sparse`).
            sparse = repeat(sparse_coarse, block)
            found |= sparse & raised
            space |= sparse
        # The ring is looked for in everything seen raised, not only objects: where an arm
        # hides part of a wall, the arm closes the ring. (Not in the shadows filled around
        # the walls, which would move the ring's outer face out.)
        pick_area = container_inside(found | (raised & ~filled),
                                     int((params.margin_m / params.resolution_m) ** 2))
        if pick_area is not None:
            # Walls around a floor (a tote standing on the table): the pick area is inside
            # them, a wall's thickness (up to the margin) in from their outer face. (What
            # lies against a wall is the pile's: no more margin than that.)
            radius = max(1, int(round(params.workspace_margin_m / params.resolution_m)))
            space &= erode_ellipse(pick_area, 2 * radius + 1).view(bool)
            found &= space
        view = TopDownView(
            depth_m=depth_m, height_m=height_m, camera=self.view_camera,
            resolution_m=params.resolution_m, support=self.support,
            support_to_camera=self.frame.pose, objects=found, workspace=space, filled=filled,
            shadowed=shadowed, origin_m=self.origin_m, support_estimated=self.support_estimated,
            object_height_m=object_h, support_spread_m=self.frame.spread_m,
            cut_off=self.cut_off, sparse=sparse)
        if self.object_mask is None:
            return view
        return with_objects(view, self.object_mask, self.depth, self.camera,
                            tolerance_m=params.support_tolerance_m)


def with_objects(view: TopDownView, object_mask: np.ndarray, depth: np.ndarray,
                 camera: CameraIntrinsics, *, tolerance_m: float) -> TopDownView:
    """``view`` with its object cells taken from a known per-pixel object mask instead of
    estimated.

    A cell is object when the camera pixel it projects to has depth within ``tolerance_m`` of
    the cell's top (the camera saw that very point, not something in front of it) and the mask
    is set there. Each cell asks the camera for its pixel, so no cell is left out between
    samples.

    Parameters
    ----------
    view
        The view.
    object_mask
        ``H x W`` bool, camera pixels.
    depth
        ``H x W`` depth, metres (0 or NaN missing).
    camera
        The depth camera's intrinsics (pixels).
    tolerance_m
        How near the pixel's depth must be to the cell's top (metres).

    Returns
    -------
    The view with the new object cells.
    """
    mask = np.asarray(object_mask, dtype=bool)
    rows, cols = np.nonzero(np.isfinite(view.height_m))
    top = view.height_m[rows, cols].astype(float)
    distance = VIRTUAL_HEIGHT_M - top
    focal = view.camera.fx
    local = np.stack([(cols - view.camera.cx) * distance / focal,
                      -(rows - view.camera.cy) * distance / focal, top], axis=-1)
    p = support_points_to_camera(local, view.support_to_camera)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.rint(camera.fx * p[:, 0] / p[:, 2] + camera.cx)
        v = np.rint(camera.fy * p[:, 1] / p[:, 2] + camera.cy)
    inside = (p[:, 2] > 0) & (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
    u, v = u[inside].astype(np.intp), v[inside].astype(np.intp)
    with np.errstate(invalid="ignore"):
        seen = np.abs(depth[v, u] - p[inside, 2]) <= tolerance_m
    objects = np.zeros(view.objects.shape, dtype=bool)
    objects[rows[inside], cols[inside]] = seen & mask[v, u]
    return dataclasses.replace(view, objects=objects)


def _near(mask: np.ndarray) -> np.ndarray:
    """The bool mask grown by one cell (OpenCV's 0 and 1 read as bool in place)."""
    return cv2.dilate(mask.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
