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

from skelgrasp import compiled
from skelgrasp.errors import InputError
from skelgrasp.masks import (
    dilated,
    largest_part,
    padded,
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
from skelgrasp.view.intruders import intruders, view_edge
from skelgrasp.view.render import (
    UNSEEN_M,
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
        filled_heights, filled_coarse, shadowed = _fill(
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


def _fill(heights: np.ndarray, area: np.ndarray,
          shadow_top: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None, *,
          object_height_m: float, reach: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fill sampling gaps with their highest seen neighbour; then holes inside ``area``.

    A hole cell in an occlusion shadow may hide anything up to the line of sight: it is
    filled with the highest of its heights (every :data:`SHADOW_STEP_M` up to the highest
    seen) at which the camera's view is blocked (``shadow_top``), plus a step. Behind an
    object that is a ramp from its top down to the support. (Filling shadows with the
    support instead lands fingers on hidden neighbours and on the far side of round objects:
    in the simulator, tilted 30 degrees, clutter success fell from 91 to 84 %.) A hole the
    camera sees down to the support is a dropout, and a hole ringed by one object alone is
    its cavity: both take their rim's lowest height. Returns the heights, the cells filled
    either way, and those filled as shadows. Without ``shadow_top``, shadows are filled like
    dropouts, and so are those beyond ``reach`` (where no finger or palm can come).
    """
    out, seen, gap, hole = (_gaps_loop if compiled.enabled() else _gaps)(heights, area)
    filled = gap.copy()
    shadowed = np.zeros_like(filled)
    if not hole.any():
        return out, filled, shadowed
    count, labels = cv2.connectedComponents(hole.view(np.uint8), connectivity=4)
    n_parts, parts = cv2.connectedComponents((seen & (out > object_height_m)).view(np.uint8),
                                             connectivity=8)
    hole_rows, hole_cols, value, asked, rim_top = (_holes_loop if compiled.enabled() else _holes)(
        seen, labels, count, out, parts, n_parts, np.float32(object_height_m), reach)
    if shadow_top is not None and asked.size:
        # Every height from the support up to the hole's highest rim, in steps: a cell may
        # be hidden by a near object low down and by a taller one behind it higher up.
        rows, cols = hole_rows[asked], hole_cols[asked]
        highest = shadow_top(rows, cols, rim_top)
        shadow = highest > 0
        value[asked[shadow]] = highest[shadow]
        shadowed[rows[shadow], cols[shadow]] = True
    (_filled_in_loop if compiled.enabled() else _filled_in)(out, filled, hole_rows, hole_cols,
                                                            value)
    return out, filled, shadowed


def _filled_in(out: np.ndarray, filled: np.ndarray, rows: np.ndarray, cols: np.ndarray,
               value: np.ndarray) -> None:
    """The cells at ``rows``, ``cols`` whose ``value`` is finite take it in ``out`` and are
    flagged in ``filled`` (both in place)."""
    fill = np.isfinite(value)
    out[rows[fill], cols[fill]] = value[fill]
    filled[rows[fill], cols[fill]] = True


@compiled.kernel
def _filled_in_loop(out: np.ndarray, filled: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                    value: np.ndarray) -> None:
    """:func:`_filled_in` one cell at a time (:mod:`skelgrasp.compiled`)."""
    for k in range(value.size):
        if np.isfinite(value[k]):
            out[rows[k], cols[k]] = value[k]
            filled[rows[k], cols[k]] = True


def _gaps(heights: np.ndarray, area: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_fill`'s sampling gaps (unseen cells with at least 3 seen of their 3 x 3)
    filled with their highest seen neighbour: the heights, the cells seen or filled so, the
    gap cells, and the holes left inside ``area``."""
    seen = heights > UNSEEN_M / 2
    # (Counted in 16-bit integers: exact, as the float sums of 0 and 1 were, and quicker.)
    count = cv2.boxFilter(seen.view(np.uint8), cv2.CV_16U, (3, 3), normalize=False,
                          borderType=cv2.BORDER_CONSTANT)
    gap = ~seen & (count >= 3)
    out = np.where(gap, cv2.dilate(heights, np.ones((3, 3), np.uint8)), heights)
    seen = seen | gap
    return out, seen, gap, ~seen & area


@compiled.kernel
def _gaps_loop(heights: np.ndarray, area: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_gaps` in two passes (:mod:`skelgrasp.compiled`): per row, each cell's seen
    count and highest height over its row's three, over shifted views of the row; then
    per cell, those of the rows above and below (none beyond the edge) with its own. Loops
    the compiler vectorises."""
    rows, cols = heights.shape
    unseen = np.float32(UNSEEN_M / 2)
    count = np.empty((rows, cols), dtype=np.uint8)
    top = np.empty((rows, cols), dtype=np.float32)
    for r in range(rows):
        row, row_count, row_top = heights[r], count[r], top[r]
        for c in range(cols):
            row_count[c], row_top[c] = np.uint8(row[c] > unseen), row[c]
        left, right = row[:cols - 1], row[1:]
        inner_count, inner_top = row_count[1:], row_top[1:]
        for c in range(cols - 1):
            inner_count[c] += np.uint8(left[c] > unseen)
            inner_top[c] = max(inner_top[c], left[c])
        for c in range(cols - 1):
            row_count[c] += np.uint8(right[c] > unseen)
            row_top[c] = max(row_top[c], right[c])
    out = np.empty((rows, cols), dtype=np.float32)
    seen_out = np.empty((rows, cols), dtype=np.bool_)
    gap = np.empty((rows, cols), dtype=np.bool_)
    hole = np.empty((rows, cols), dtype=np.bool_)
    no_count = np.zeros(cols, dtype=np.uint8)
    no_top = np.full(cols, -np.inf, dtype=np.float32)
    for r in range(rows):
        up_count, up_top = (count[r - 1], top[r - 1]) if r > 0 else (no_count, no_top)
        down_count, down_top = ((count[r + 1], top[r + 1]) if r + 1 < rows
                                else (no_count, no_top))
        mid_count, mid_top, row, row_area = count[r], top[r], heights[r], area[r]
        row_out, row_seen, row_gap, row_hole = out[r], seen_out[r], gap[r], hole[r]
        for c in range(cols):
            seen = row[c] > unseen
            filled = (~seen) & (mid_count[c] + up_count[c] + down_count[c] >= 3)
            highest = max(mid_top[c], max(up_top[c], down_top[c]))
            row_out[c] = highest if filled else row[c]
            row_gap[c] = filled
            row_seen[c] = seen | filled
            row_hole[c] = (~(seen | filled)) & row_area[c]
    return out, seen_out, gap, hole


def _holes(seen: np.ndarray, labels: np.ndarray, count: int, out: np.ndarray,
           parts: np.ndarray, n_parts: int, object_height: np.float32, reach: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_fill`'s holes (``labels``, ``count`` of them with the background, 4-connected)
    as index lists in row order: their cells' rows and columns, the lowest height on each
    cell's hole's rim (float32; inf for none), and of the cells ``reach`` holds outside a
    cavity, the indices and the highest rim height (float64): what may hide in a shadow.

    ``parts`` labels the raised cells above ``object_height`` (``n_parts`` with the
    background): a hole ringed by one part alone and no support is its cavity."""
    # Each rim cell (seen, beside a hole) takes the label of a hole it touches: the largest
    # label around it. Rims and holes are a small share of the cells: from here on only
    # their cells are handled, as index lists (in row order, as boolean indexing gives).
    hole = labels > 0
    rim_rows, rim_cols = np.nonzero(seen & cv2.dilate(hole.view(np.uint8),
                                                      np.ones((3, 3), np.uint8)).view(bool))
    padded_labels = padded(labels).ravel()
    stride = labels.shape[1] + 2
    at = (rim_rows + 1) * stride + rim_cols + 1
    near = np.zeros(len(at), dtype=labels.dtype)
    for step in (-stride - 1, -stride, -stride + 1, -1, 1, stride - 1, stride, stride + 1):
        near = np.maximum(near, np.take(padded_labels, at + step))
    rim_out = out[rim_rows, rim_cols]
    lowest = np.full(count, np.inf, dtype=np.float32)
    np.minimum.at(lowest, near, rim_out)
    lowest[0] = np.inf
    rim_top = np.zeros(count, dtype=np.float32)
    np.maximum.at(rim_top, near, rim_out)
    # A hole ringed by one object alone and no support is its cavity (a mug's inside, seen
    # past its near rim): left to the finger as a hollow the object holds open.
    objects_around = _distinct_pairs(near, parts[rim_rows, rim_cols], count, n_parts)
    support_around = np.bincount(near[rim_out <= object_height], minlength=count)
    cavity = (objects_around == 1) & (support_around == 0)
    hole_rows, hole_cols = np.nonzero(hole)
    hole_labels = labels[hole_rows, hole_cols]
    asked = np.flatnonzero(~cavity[hole_labels] & reach[hole_rows, hole_cols])
    return (hole_rows, hole_cols, lowest[hole_labels], asked,
            rim_top[hole_labels[asked]].astype(float))


@compiled.kernel
def _holes_loop(seen: np.ndarray, labels: np.ndarray, count: int, out: np.ndarray,
                parts: np.ndarray, n_parts: int, object_height: np.float32, reach: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_holes` in passes over the cells (:mod:`skelgrasp.compiled`): the largest
    label around each cell (its 3 x 3 window, a row pass and a column pass), then the rim
    cells (seen, a hole beside them) in one scan with the hole cells (what is taken of the
    rim does not depend on its order), the distinct parts around each hole marked in a
    table (or sorted, as in :func:`_distinct_pairs`)."""
    rows, cols = labels.shape
    # (Both passes run over shifted views of whole rows: loops the compiler vectorises. At
    # the top and the bottom the row itself stands in for the missing one, which a maximum
    # does not notice.)
    across = np.empty((rows, cols), dtype=labels.dtype)
    for r in range(rows):
        row, out_row = labels[r], across[r]
        for c in range(cols):
            out_row[c] = row[c]
        left, right, inner = row[:cols - 1], row[1:], out_row[1:]
        for c in range(cols - 1):
            inner[c] = max(inner[c], left[c])
        for c in range(cols - 1):
            out_row[c] = max(out_row[c], right[c])
    near = np.empty((rows, cols), dtype=labels.dtype)
    for r in range(rows):
        up, mid, down = across[max(r - 1, 0)], across[r], across[min(r + 1, rows - 1)]
        out_row = near[r]
        for c in range(cols):
            out_row[c] = max(max(up[c], mid[c]), down[c])
    n_hole = n_rim = 0
    for r in range(rows):  # (counted without branches: a loop the compiler vectorises)
        row_labels, row_seen, row_near = labels[r], seen[r], near[r]
        for c in range(cols):
            in_hole = row_labels[c] > 0
            n_hole += in_hole
            n_rim += (~in_hole) & row_seen[c] & (row_near[c] > 0)
    hole_rows = np.empty(n_hole, dtype=np.int64)
    hole_cols = np.empty(n_hole, dtype=np.int64)
    lowest = np.full(count, np.inf, dtype=np.float32)
    rim_top = np.zeros(count, dtype=np.float32)
    support_around = np.zeros(count, dtype=np.int64)
    codes = np.empty(n_rim, dtype=np.int64)
    k = i = 0
    for r in range(rows):
        for c in range(cols):
            if labels[r, c] > 0:
                hole_rows[k], hole_cols[k] = r, c
                k += 1
            elif seen[r, c] and near[r, c] > 0:
                label = near[r, c]
                height = out[r, c]
                lowest[label] = min(lowest[label], height)
                rim_top[label] = max(rim_top[label], height)
                if height <= object_height:
                    support_around[label] += 1
                codes[i] = label * n_parts + parts[r, c]
                i += 1
    lowest[0] = np.inf
    objects_around = np.zeros(count, dtype=np.int64)
    if count * n_parts <= PAIR_TABLE_CELLS:
        table = np.zeros(count * n_parts, dtype=np.bool_)
        for code in codes:
            if code % n_parts > 0 and not table[code]:
                table[code] = True
                objects_around[code // n_parts] += 1
    else:
        codes = np.sort(codes)
        for i in range(n_rim):
            if (i == 0 or codes[i] != codes[i - 1]) and codes[i] % n_parts > 0:
                objects_around[codes[i] // n_parts] += 1
    value = np.empty(n_hole, dtype=np.float32)
    asked = np.empty(n_hole, dtype=np.int64)
    asked_top = np.empty(n_hole, dtype=np.float64)
    n_asked = 0
    for k in range(n_hole):
        r, c = hole_rows[k], hole_cols[k]
        label = labels[r, c]
        value[k] = lowest[label]
        if not (objects_around[label] == 1 and support_around[label] == 0) and reach[r, c]:
            asked[n_asked] = k
            asked_top[n_asked] = rim_top[label]
            n_asked += 1
    return hole_rows, hole_cols, value, asked[:n_asked], asked_top[:n_asked]


PAIR_TABLE_CELLS = 4_000_000
"""Up to this many (hole, part) combinations, distinct pairs are marked in a table, which is
several times faster than sorting them."""


def _distinct_pairs(holes: np.ndarray, parts: np.ndarray, n_holes: int, n_parts: int
                    ) -> np.ndarray:
    """Per hole label (``n_holes``), how many distinct part labels above 0 (of ``n_parts``)
    occur beside it: ``holes[i]`` and ``parts[i]`` are the labels of one rim cell."""
    codes = holes.astype(np.int64) * n_parts + parts
    if n_holes * n_parts <= PAIR_TABLE_CELLS:
        table = np.zeros(n_holes * n_parts, dtype=bool)
        table[codes] = True
        return np.count_nonzero(table.reshape(n_holes, n_parts)[:, 1:], axis=1)
    pairs = np.unique(codes)
    pairs = pairs[pairs % n_parts > 0]
    return np.bincount(pairs // n_parts, minlength=n_holes)


def _near(mask: np.ndarray) -> np.ndarray:
    """The bool mask grown by one cell (OpenCV's 0 and 1 read as bool in place)."""
    return cv2.dilate(mask.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
