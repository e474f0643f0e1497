"""The virtual top-down view: a camera frame re-seen from straight above its support.

The paper's steps assume a camera looking straight down at a table. A real cell's camera is
tilted, sees bin walls and robot parts, and loses depth beside every edge. This module
turns a frame into what a camera far above the support, looking along its normal, would
see (frames in :mod:`skelgrasp.types`): the heights above the support on a grid of fixed
metric resolution, as Dex-Net and VGN do, so that

* "highest object" means highest above the support, whatever is nearest the lens;
* the support is flat in the view, so a region cannot leak down a tilted table;
* the cost depends on the workspace's size in metres, not on the camera's pixels;
* what is not an object in the workspace (walls, rims, an arm from the image border) is
  known before the walk starts, and still blocks fingers.

What counts as an object (:attr:`TopDownView.objects`): cells higher than the frame's
object height (:func:`object_height`) above the support, inside the workspace, not part
of a surface that runs to the edge of the camera's view, and not under something raised
that is not an object (an arm reaching over an object, seen from a tilted camera, lies
above some of its cells).
The workspace is the user's, else the support's own area (the convex hull of its largest
piece, shrunk by a margin), and, where a ring of raised cells encloses more floor than a
gripper's opening squared (a tote standing on the table), only the floor inside the ring,
a wall's thickness and the margin in from its outer face.

Cells no camera pixel saw are of three kinds. Gaps of a cell or two between samples are
filled with their highest seen neighbour. Occlusion shadows (the camera cannot see behind an
object) may hide anything up to the line of sight: each shadow cell is filled with the top
of the space the camera cannot see there, a ramp from the occluder's top down to the
support, so a finger goes there only where nothing hidden could reach it. Dropouts (the
camera sees down to the support, but no depth came back, as beside every edge of a
structured-light sensor) are filled with the lowest height on their rim, the support beside
an object. Holes outside the support's area stay unknown (NaN).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import cv2
import numpy as np

from skelgrasp.errors import InputError
from skelgrasp.masks import (
    dilated,
    largest_part,
)
from skelgrasp.morphology import ellipse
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
from skelgrasp.view.support_frame import to_support_frame
from skelgrasp.view.walls import ABOVE_WALLS_M, WALL_FOOT_M, tote_walls
from skelgrasp.view.workspace import Workspace, convex_hull, hull_cells, in_hull


class NoView(Exception):
    """A frame with no top-down view to run the steps on; ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def view_builder(depth: np.ndarray, camera: CameraIntrinsics, *, resolution_m: float,
                 max_size_m: float, margin_m: float, support: SupportPlane | None,
                 support_tolerance_m: float, support_iterations: int,
                 support_behind_m: float, min_object_height_m: float, support_noise_sigmas: float,
                 noisy_object_height_m: float, workspace_margin_m: float,
                 reach_m: float, workspace: Workspace | None = None,
                 object_mask: np.ndarray | None = None
                 ) -> Callable[[bool], TopDownView]:
    """What the :class:`TopDownView` of a checked depth frame needs before its shadows are
    filled: a function of ``shadows_hide`` giving the view (each fill costs a fraction of
    the whole, so a second way of filling them is cheap), or a reason why there is none.

    Parameters
    ----------
    depth, camera
        The frame (``H x W`` metres, 0 or NaN missing) and its intrinsics.
    resolution_m
        Size of a view cell on the support (metres).
    max_size_m
        The view covers at most this much of the support along each axis, centred on the
        objects (bounds the cost on a wide table).
    margin_m
        How far around the objects the view reaches (a gripper's opening and more: the
        fingers must be judged there).
    support
        A calibrated support plane, or None to fit one to this frame.
    support_tolerance_m, support_iterations, support_behind_m
        The fit's inlier distance, hypotheses and how far behind a hypothesis points count
        against it (:func:`skelgrasp.view.support.fit_support`).
    min_object_height_m, support_noise_sigmas, noisy_object_height_m
        Cells lower than the frame's object height above the support are support, not
        object (:func:`object_height`).
    workspace_margin_m
        The default workspace (the support's convex hull) shrinks by this, so the foot of
        a wall is not an object.
    workspace
        The user's workspace, replacing the default one.
    reach_m
        How far from an object cell the gripper's checks look (its palm's half diagonal):
        shadows farther away are filled like dropouts, at no cost.
    object_mask
        Where the objects are, when that is known (``H x W`` bool, camera pixels: a
        simulator's segmentation): it replaces the estimated objects
        (:func:`with_objects`), and the view covers them.

    Raises :class:`NoView` (``"no support plane found"``, ``"nothing in the workspace"``)
    when there is no view to run the steps on: a normal result, not bad input. The
    function's ``shadows_hide``: fill occlusion shadows with what could hide in them
    (True), or with the support around them, like dropouts (False).
    """
    height, width = depth.shape
    if object_mask is not None and np.shape(object_mask) != depth.shape:
        raise InputError(f"object_mask is {np.shape(object_mask)} but depth is {depth.shape}")
    stride, block = sampling(depth, camera, resolution_m)
    z, ok = samples(depth, stride)
    ray_x, ray_y = rays(camera, depth.shape, stride)
    estimated = support is None
    if support is None:
        coarse = max(1, SUPPORT_STRIDE_PX // stride)
        fitted = fit_support(
            camera_points(z[::coarse, ::coarse], ok[::coarse, ::coarse], ray_x[0, ::coarse],
                          ray_y[::coarse, 0]),
            tolerance_m=support_tolerance_m, iterations=support_iterations,
            behind_m=support_behind_m)
        if fitted is None:
            raise NoView("no support plane found")
        support = fitted[0]
    edge = view_edge(z)
    frame = to_support_frame(z, ray_x, ray_y, support, tolerance_m=support_tolerance_m,
                             min_object_height_m=min_object_height_m,
                             support_noise_sigmas=support_noise_sigmas,
                             noisy_object_height_m=noisy_object_height_m)
    pose, lx, ly, h = frame.pose, frame.x, frame.y, frame.h
    on_support, object_h, raised = frame.on_support, frame.object_height_m, frame.raised
    rotation = pose[:3, :3].astype(np.float32)

    # The default workspace: inside a tote's walls, where the camera looks into one (the
    # pile may hide its floor and run on past the image's border); else the support's
    # convex hull. Shrunk by the margin either way.
    hull = None
    enclosed = None
    if workspace is None:
        walls = tote_walls(frame, edge, tolerance_m=support_tolerance_m)
        on_floor = on_support
        if walls is not None:
            # Inside the walls and below their top: an arm reaching in from above is not.
            foot_m = max(workspace_margin_m, WALL_FOOT_M)
            with np.errstate(invalid="ignore"):
                enclosed = (walls.inside(lx, ly, h, margin_m=foot_m)
                            & (h <= walls.top_m + ABOVE_WALLS_M))
            on_floor = on_support & enclosed
            # The walls and their feet are not objects, nor what joins a pile to them.
            raised = raised & ~walls.near(lx, ly, h, inner_m=foot_m)
        # A few thousand points outline the support as well as all of them.
        step = max(1, int(math.sqrt(on_floor.sum() / 3000)))
        # Its largest connected piece: other surfaces that happen to lie in the plane (a
        # shelf beside the tote, the floor beyond a table) do not widen the workspace.
        hull = convex_hull(lx[::step, ::step], ly[::step, ::step],
                           largest_part(on_floor[::step, ::step]))
        if hull is None:
            raise NoView("no support plane found")
        in_space = (enclosed if enclosed is not None else
                    in_hull(lx, ly, hull, workspace_margin_m,
                             max(resolution_m, workspace_margin_m / 3)))
    else:
        in_space = workspace.in_box(np.stack([lx, ly, h], axis=-1))
        image = workspace.image_mask((height, width))
        if image is not None:
            in_space &= image[::stride, ::stride]
    # Intruders are judged on everything raised, in the workspace or not: the foot of a
    # room's wall lies in the support's area, but the wall runs on to the image border.
    if object_mask is None:
        candidates = raised & in_space & ~intruders(
            raised, z, edge if enclosed is None else edge & ~enclosed)
    else:
        candidates = np.asarray(object_mask, dtype=bool)[::stride, ::stride] & ok
    if not candidates.any():
        raise NoView("nothing in the workspace")
    low, high = extent(lx, ly, candidates, max_size_m, margin_m)
    view_camera, (coarse_h, coarse_w) = view_grid(low, high, resolution_m=resolution_m,
                                                  block=block)
    view_w, view_h = view_camera.width, view_camera.height

    cut_off = None if enclosed is None else view_cells(
        lx, ly, h, candidates & edge, view_camera, (view_h, view_w))
    coarse = (coarse_h, coarse_w)
    heights, objects, cells, fine = render(
        (lx, ly, h), (ok, candidates, raised & ~candidates, in_space),
        RenderGrid.of(view_camera, block), np.float32(object_h))
    area = hull_cells(hull, view_camera, resolution_m * block, coarse, block)

    sightlines = Sightlines(z=z, stride=stride, camera=camera, support_to_camera=pose,
                            view_camera=view_camera, block=block,
                            tolerance_m=support_tolerance_m)

    # Only shadows within a gripper's reach of an object can meet a finger or the palm.
    reach = 2 * int(math.ceil(reach_m / (resolution_m * block))) + 1
    near_objects = dilated(objects, np.ones((reach, reach), np.uint8))
    if block > 1:
        # A render cell is as high as its highest sample, so objects would grow by up to a
        # block at their rims, and a staircase rim grows a skeleton spur at every stair:
        # the objects' extent comes from the samples themselves at the view's cells, closed
        # over the gaps between samples.
        # Where the camera sees the support at a slant (a tilted camera, the far side of a
        # tote), its samples lie farther apart there than at the median depth the block was
        # made for: the closing spans the gaps where the object samples are sparsest.
        size = 2 * max(block, sparse_spacing_cells(
            z, ray_x, ray_y, candidates, rotation[:, 2], stride=stride,
            focal_px=0.5 * (camera.fx + camera.fy), resolution_m=resolution_m)) + 1
        view_objects = closed(fine, size, within=objects, block=block)
    else:
        view_objects = objects
    in_space_cells = repeat(cells, block)

    def finish(shadows_hide: bool) -> TopDownView:
        filled_heights, filled_coarse, shadowed = fill(
            heights, area, sightlines.top if shadows_hide else None, object_height_m=object_h,
            reach=near_objects)
        depth_m, height_m, raised, filled, shadowed = layers(
            filled_heights, filled_coarse, shadowed, block, np.float32(object_h))
        found = view_objects & raised
        # A gap that was filled inside an object is object too.
        found |= filled & raised & _near(found)
        space = in_space_cells | (filled & _near(in_space_cells))
        # The ring is looked for in everything seen raised, not only objects: where an arm
        # hides part of a wall, the arm closes the ring. (Not in the shadows filled around
        # the walls, which would move the ring's outer face out.)
        pick_area = container_inside(found | (raised & ~filled),
                                      int((margin_m / resolution_m) ** 2))
        if pick_area is not None:
            # Walls around a floor (a tote standing on the table): the pick area is inside
            # them, a wall's thickness (up to a margin) and the margin in from their outer
            # face.
            radius = max(1, int(round(2 * workspace_margin_m / resolution_m)))
            space &= cv2.erode(pick_area.view(np.uint8), ellipse(2 * radius + 1)).view(bool)
            found &= space
        view = TopDownView(
            depth_m=depth_m, height_m=height_m, camera=view_camera,
            resolution_m=resolution_m, support=support, support_to_camera=pose,
            objects=found, workspace=space, filled=filled, shadowed=shadowed,
            origin_m=(float(low[0]), float(high[1])), support_estimated=estimated,
            object_height_m=object_h, support_spread_m=frame.spread_m, cut_off=cut_off)
        if object_mask is None:
            return view
        return with_objects(view, object_mask, depth, camera, tolerance_m=support_tolerance_m)

    return finish


def with_objects(view: TopDownView, object_mask: np.ndarray, depth: np.ndarray,
                 camera: CameraIntrinsics, *, tolerance_m: float) -> TopDownView:
    """``view`` with its object cells taken from a known per-pixel object mask (``H x W``
    bool, camera pixels) instead of estimated: a cell is object when the camera pixel it
    projects to has depth within ``tolerance_m`` of the cell's top (the camera saw that very
    point, not something in front of it) and the mask is set there.

    Each cell asks the camera for its pixel, so no cell is left out between samples.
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
