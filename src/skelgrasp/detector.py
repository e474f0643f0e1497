"""GraspDetector: composes the four steps of the paper into one call per frame."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterator
from typing import TypeVar

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from skelgrasp import compiled
from skelgrasp.cloud import check_depth, metres_to_pixels, organised_cloud, valid_depth
from skelgrasp.config import DetectorConfig
from skelgrasp.errors import InputError
from skelgrasp.fit.clearance import Footing
from skelgrasp.fit.fingers import FingerFit, FitParams, fit_fingers
from skelgrasp.fit.score import centre_score, grasp_scores
from skelgrasp.masks import (
    Box,
    bounding_rect,
    box_of,
    dilated,
    largest_part,
    part_areas,
    part_extents,
    part_summary,
)
from skelgrasp.medians import flagged_median
from skelgrasp.morphology import close_ellipse, ellipse
from skelgrasp.steps.boundary import boundary_points
from skelgrasp.steps.contour import closed_contour, link_neighbours
from skelgrasp.steps.pose import grasp_pose
from skelgrasp.steps.rectangles import fold_angle, line_angles, rectangle_size_px
from skelgrasp.steps.region import object_region, smooth, split_at_steps
from skelgrasp.steps.selection import (
    Judgement,
    judge_rectangles,
    object_zone,
    rank_by_distance,
    sample_code,
)
from skelgrasp.steps.skeleton import centroid, core, pixels_of, skeleton
from skelgrasp.steps.surfaces import parts_of, surface_labels
from skelgrasp.strategies import get_strategy
from skelgrasp.types import (
    VERDICTS,
    VIRTUAL_HEIGHT_M,
    WSG50,
    CameraIntrinsics,
    Candidate,
    Candidates,
    Detection,
    Grasp,
    GraspPose,
    GraspRect,
    GripperSpec,
    ObjectRegion,
    SupportPlane,
    TopDownView,
)
from skelgrasp.view.builder import NoView, ViewParams, view_builder
from skelgrasp.view.workspace import Workspace

MAX_TURNED_CENTRES = 64
"""Centres (nearest the centroid) tried at the other orientations when none fits."""

MAX_SLID_CENTRES = 16
SLIDES_M = (-0.02, -0.01, 0.01, 0.02)
"""Where no rectangle fits and the palm met something, the rectangles nearest the centroid
whose palm did are tried again slid this far across their closing axis (either way)."""

NARROWER_PRESHAPES = (0.5, 0.25)
"""Where no candidate of a try holds and fingers met something, the jaws are fitted to
those candidates again, opened by these shares of ``preshape_clearance_m`` a side."""

DISTINCT_M = 0.01
DISTINCT_RAD = math.radians(15)
"""Two grasps of ``top_k`` on one object differ by more than this in position or angle."""

STEPS = ("view", "cloud", "boundary", "contour", "region", "skeleton", "rectangles", "selection")
"""The names of the timed steps in :attr:`Detection.timings_ms` (plus ``"total"``)."""


class _Clock:
    """Accumulates wall time per step; steps repeat once per object."""

    def __init__(self) -> None:
        self.ms = dict.fromkeys(STEPS, 0.0)
        self.start = time.perf_counter()

    def step(self, name: str) -> _Step:
        """A ``with`` block timed as ``name``."""
        return _Step(self.ms, name)

    def finish(self) -> dict[str, float]:
        return {**self.ms, "total": (time.perf_counter() - self.start) * 1e3}


class _Step:
    """One timed block of a :class:`_Clock` (a class: a generator's context manager costs
    a microsecond more, some forty times a frame)."""

    __slots__ = ("ms", "name", "t0")

    def __init__(self, ms: dict[str, float], name: str) -> None:
        self.ms, self.name = ms, name

    def __enter__(self) -> None:
        self.t0 = time.perf_counter()

    def __exit__(self, *exc: object) -> None:
        self.ms[self.name] += (time.perf_counter() - self.t0) * 1e3


@dataclasses.dataclass
class _Found:
    """What one search has found so far: the objects it looked at, in order, and their
    grasps; ``parts`` of the objects are parts of a region cut at its steps."""

    objects: list[ObjectRegion] = dataclasses.field(default_factory=list)
    grasps: list[Grasp] = dataclasses.field(default_factory=list)
    parts: int = 0
    surfaces: np.ndarray | None = None
    """The view's object cells numbered by surface (:func:`surface_labels`), made for the
    first region that is cut and shared by the others."""

    @property
    def tried(self) -> int:
        """The objects that count against ``max_objects``: all but the parts."""
        return len(self.objects) - self.parts


class GraspDetector:
    """Top-down two-finger grasps from one depth frame, by the paper's four steps.

    ``camera`` gives the intrinsics of the depth image, ``gripper`` the rectangle's metric
    size, ``strategy`` where candidates go (``skeleton``, the paper's method, or the
    baselines ``centroid`` and ``major_axis``).

    By default (``config.view = "support"``) the steps run on a virtual top-down view of the
    support (:mod:`skelgrasp.view`): any camera pose, objects only where they rest on the
    support inside the ``workspace`` (default: the support's own area), and the grasp mapped
    back to the camera with the support's normal as its approach. ``support`` is a
    calibrated support plane; without one it is fitted to every frame.

    Beyond the paper's one object per call: when the highest object has no valid grasp,
    its boundary points are removed and the walk starts again from the lowest remaining
    z, for up to ``config.max_objects`` objects; the first object with a valid grasp
    gives the chosen grasp and ends the search. In the view, a region without one is then
    cut at its steps, and its parts are tried too (``config.split_failed_step_m``).
    """

    def __init__(self, camera: CameraIntrinsics, gripper: GripperSpec = WSG50,
                 config: DetectorConfig | None = None, strategy: str = "skeleton", *,
                 workspace: Workspace | None = None, support: SupportPlane | None = None
                 ) -> None:
        if not isinstance(camera, CameraIntrinsics):
            raise InputError("camera must be a CameraIntrinsics (no intrinsics given)")
        self.camera = camera
        self.gripper = gripper
        self.config = config or DetectorConfig()
        self.strategy_name = strategy
        self.strategy = get_strategy(strategy)
        self.workspace = workspace
        self.support = support

    def detect(self, depth: np.ndarray, rgb: np.ndarray | None = None, *,
               object_mask: np.ndarray | None = None) -> Detection:
        """Find the grasp in one frame. ``depth`` is ``H x W`` metres (0 or NaN = missing).

        ``rgb`` is accepted for interface symmetry with RGB-D pipelines; the method uses
        depth only. Unusable depth raises :class:`~skelgrasp.errors.InputError`; a frame
        with nothing graspable returns a :class:`Detection` whose ``grasp`` is ``None``.
        ``object_mask`` (``H x W`` bool, camera pixels), where the objects are known (a
        simulator's segmentation), replaces the view's estimated object cells
        (:func:`skelgrasp.view.with_objects`); the camera's own view has no such cells.
        """
        if rgb is not None and np.asarray(rgb).shape[:2] != self.camera.shape:
            raise InputError(f"rgb is {np.asarray(rgb).shape[:2]} but depth is "
                             f"{self.camera.shape}")
        clock = _Clock()
        cfg = self.config
        depth = check_depth(depth, self.camera)
        if min(depth.shape) < cfg.min_image_side_px:
            raise InputError(f"depth is {depth.shape[1]} x {depth.shape[0]} pixels, too small "
                             f"to hold an object: at least {cfg.min_image_side_px} x "
                             f"{cfg.min_image_side_px} (a closed contour of min_loop_points "
                             f"samples, stride_px apart)")
        if cfg.view == "camera":
            grasps, objects, boundary_px, reason = self._search(depth, self.camera, None, clock)
            return Detection(self.strategy_name, grasps[0] if grasps else None, reason, objects,
                             boundary_px, clock.finish(), grasps=tuple(grasps))
        try:
            with clock.step("view"):
                unfilled = view_builder(
                    depth, self.camera,
                    ViewParams.from_config(cfg, margin_m=self.gripper.max_opening_m + cfg.radius_m,
                                           reach_m=self._reach_m()),
                    support=self.support, workspace=self.workspace, object_mask=object_mask)
        except NoView as none:
            return Detection(self.strategy_name, None, none.reason, (),
                             np.zeros((0, 2), dtype=int), clock.finish())
        # Shadows first as what could hide in them; where that leaves no grasp at all and
        # the config allows it, as the support around them (the grasp's reason says so).
        for hide in (True, False) if cfg.shadows == "auto" else (cfg.shadows == "hidden",):
            with clock.step("view"):
                view = unfilled.filled(hide)
            grasps, objects, boundary_px, reason = self._search(view.depth_m, view.camera,
                                                                view, clock)
            if grasps or not objects:
                break
        if grasps and not hide:
            reason = "grasp found, a finger in a shadow"
        grasps = [to_camera(g, view, self.camera) for g in grasps]
        return Detection(self.strategy_name, grasps[0] if grasps else None, reason, objects,
                         boundary_px, clock.finish(), grasps=tuple(grasps), view=view)

    def _search(self, depth: np.ndarray, camera: CameraIntrinsics, view: TopDownView | None,
                clock: _Clock) -> tuple[list[Grasp], tuple[ObjectRegion, ...], np.ndarray, str]:
        """The paper's steps on one image (the camera's, or the view's with its objects):
        the ``top_k`` best grasps, the objects, the boundary points and the reason."""
        cfg = self.config
        focal_px = 0.5 * (camera.fx + camera.fy)
        with clock.step("cloud"):
            points, pixels = organised_cloud(depth, camera, stride=cfg.stride_px)
        near_object = objects_box = None
        if view is not None:
            # Walks start and run only beside objects in the workspace: a wall's rim, an
            # arm or the table's far edge never starts a walk, so boundary points there
            # are not even scored. The boundary band lies within about r_s of an
            # object's rim. (The objects' box bounds every region below as well.)
            objects_box = box_of(view.objects, 0)
            reach = 2 * math.ceil(cfg.radius_m / view.resolution_m) + 1
            near_object = dilated(view.objects, np.ones((reach, reach), np.uint8),
                                  within=objects_box)[::cfg.stride_px, ::cfg.stride_px]
        with clock.step("boundary"):
            _, is_boundary = boundary_points(
                points, pixels, image_shape=camera.shape, focal_px=focal_px,
                stride=cfg.stride_px,
                radius_m=cfg.radius_m, threshold=cfg.threshold,
                min_neighbors=cfg.min_neighbors, search=cfg.neighbour_search,
                within=near_object)
        boundary_xyz = points[is_boundary]
        boundary_px = pixels[is_boundary]
        if len(boundary_xyz) == 0 and view is None:
            return [], (), boundary_px, "no boundary points"
        found = _Found()
        # In the view, an object too thin for any boundary band (a plate on edge) still has
        # its outline (below): without boundary points there is no walk, not no search.
        available = np.ones(len(boundary_xyz), dtype=bool)
        if len(boundary_xyz):
            with clock.step("contour"):
                neighbours = link_neighbours(boundary_xyz, link_radius_m=cfg.link_radius_m)
        while (found.tried < cfg.max_objects and available.any()
               and self._wanted(len(found.grasps))):
            with clock.step("contour"):
                loop, visited = closed_contour(
                    boundary_xyz, neighbours, available, link_radius_m=cfg.link_radius_m,
                    min_points=cfg.min_loop_points, min_extent_m=cfg.min_loop_extent_m,
                    min_width_m=cfg.min_loop_width_m, min_start_links=cfg.min_start_links)
                available &= ~visited
            if loop is None:
                continue
            judged = self._object(depth, camera, view, boundary_xyz[loop], boundary_px[loop],
                                  clock, within=objects_box)
            if judged is None:
                continue
            region, zone = judged
            # The object's other band rows would start the next walk on the same object.
            available &= ~zone[boundary_px[:, 1], boundary_px[:, 0]]
            self._add(found, region, depth, camera)
            if view is not None and region.best is None:
                self._split(depth, view, region.mask, found, clock)
        if view is not None:
            self._outlined(depth, view, found, clock)
        grasps, objects = found.grasps, found.objects
        if grasps:
            reason = "grasp found"
        elif objects:
            reason = f"no valid grasp on {len(objects)} object(s): {failures(objects)}"
        elif len(boundary_xyz) == 0:
            reason = "nothing in the workspace"
        else:
            reason = "no closed contour"
        return best_first(grasps, cfg.top_k), tuple(objects), boundary_px, reason

    def _wanted(self, found: int) -> bool:
        """Whether to look at more objects, ``found`` grasps found so far: the best grasp is
        on the first object that has one, so only ``top_k`` above 1 needs the others."""
        return found == 0 or self.config.top_k > 1

    def _object(self, depth: np.ndarray, camera: CameraIntrinsics, view: TopDownView | None,
                loop_xyz: np.ndarray, loop_px: np.ndarray, clock: _Clock, *,
                within: Box | None = None) -> tuple[ObjectRegion, np.ndarray] | None:
        """Steps 1c to 4 for one closed contour: the region and its zone, or None if empty
        (or, in the view, a fragment too small to be an object); ``within``: the box of the
        view's objects."""
        cfg = self.config
        loop_depth = float(loop_xyz[:, 2].max())
        with clock.step("region"):
            full_mask = object_region(loop_px, depth, loop_depth_m=loop_depth, fill=cfg.fill,
                                      hole_depth_m=cfg.hole_depth_m, smooth_px=cfg.smooth_px,
                                      grow_step_m=cfg.grow_step_m,
                                      grow_depth_m=cfg.grow_depth_m,
                                      reach_px=cfg.region_reach_px)
            if view is not None:
                # Only what stands on the support in the workspace is object: the region
                # cannot leak onto the table, a wall or a shadow. The cut leaves a ragged
                # rim where a wall's side was seen (each spur would grow a skeleton branch).
                full_mask = largest_part(smooth(full_mask & view.objects, radius_px=cfg.smooth_px,
                                                keep_thin=True, within=within), within=within)
                # A contour around touching objects: the one on top.
                full_mask = split_at_steps(full_mask, view.height_m, step_m=cfg.split_step_m,
                                           within=within)
        return self._judge(depth, camera, view, full_mask, loop_px, loop_depth, clock,
                           within=within)

    def _add(self, found: _Found, region: ObjectRegion, depth: np.ndarray,
             camera: CameraIntrinsics, *, part: bool = False) -> None:
        """``region`` and its grasps into ``found`` (``part``: of a region cut at its
        steps)."""
        found.objects.append(region)
        found.parts += part
        found.grasps += self._grasps(region, len(found.objects) - 1, depth, camera)

    def _outlined(self, depth: np.ndarray, view: TopDownView, found: _Found,
                  clock: _Clock) -> None:
        """Objects the walks did not close around, from their outlines in the view.

        An object narrower than the boundary sphere (a pen, a flashlight, a whisk's handle)
        is boundary all through, and the walk cannot loop around a solid band; a shadow or a
        dropout can break the band beside any object. The view knows every object cell:
        each connected part of them that no found region covers is an object too, its
        outline its contour, tried highest first after the walks' objects (into
        ``found``).
        """
        cfg = self.config
        # (Before the parts are labelled: often the walks' objects have the grasp.)
        if not self._wanted(len(found.grasps)) or found.tried >= cfg.max_objects:
            return
        covered = np.zeros(view.objects.shape, dtype=bool)
        for region in found.objects:
            covered |= region.mask
        for part in uncovered_parts(view, covered, cfg):
            if not self._wanted(len(found.grasps)) or found.tried >= cfg.max_objects:
                break
            self._outlined_object(depth, view, part, found, clock)

    def _outlined_object(self, depth: np.ndarray, view: TopDownView, cells: np.ndarray,
                         found: _Found, clock: _Clock, *, part: bool = False) -> None:
        """Steps 2 to 4 for some of the view's object cells, their outline the contour
        (into ``found`` unless a fragment); without a valid grasp, then for its parts
        (:meth:`_split`), unless it is one already (``part``)."""
        cfg = self.config
        with clock.step("region"):
            mask = largest_part(smooth(cells, radius_px=cfg.smooth_px, keep_thin=True))
        if not mask.any():
            return
        with clock.step("contour"):
            outline = cv2.findContours(mask.view(np.uint8), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_NONE)[0]
            loop_px = max(outline, key=len).reshape(-1, 2).astype(np.int64)
        top = float(np.nanmax(view.height_m[mask]))
        judged = self._judge(depth, view.camera, view, mask, loop_px, VIRTUAL_HEIGHT_M - top,
                             clock)
        if judged is None:
            # A pile running on past the image's border: what of it lies in view whole.
            if not part and cut_off(view, mask):
                self._split(depth, view, mask, found, clock)
            return
        self._add(found, judged[0], depth, view.camera, part=part)
        if not part and judged[0].best is None:
            self._split(depth, view, judged[0].mask, found, clock)

    def _split(self, depth: np.ndarray, view: TopDownView, mask: np.ndarray,
               found: _Found, clock: _Clock) -> None:
        """A region without a valid grasp (or cut off by the view), cut at its steps
        (``split_failed_step_m``), folds and necks (``split_fold_deg``, ``split_neck_m``;
        :mod:`skelgrasp.steps.surfaces`): its parts as objects of their own (into ``found``),
        highest first, while more grasps are wanted. The parts do not count against
        ``max_objects``: a pile's parts must not use up the objects that the next walks
        would find."""
        cfg = self.config
        if cfg.split_failed_step_m <= 0:
            return
        with clock.step("region"):
            # A step the frame's noise could make cuts nothing (the view's object height
            # follows that noise).
            if found.surfaces is None:
                found.surfaces = surface_labels(
                    view.objects, view.height_m, resolution_m=view.resolution_m,
                    step_m=max(cfg.split_failed_step_m, view.object_height_m),
                    fold_rad=math.radians(cfg.split_fold_deg), neck_m=cfg.split_neck_m)
            parts = [part for part in parts_of(found.surfaces, mask, view.height_m)
                     if holdable_cells(part, view.resolution_m, cfg)]
        # Cut into one object and fragments: the same object, already judged.
        if len(parts) < 2:
            return
        for cells in parts:
            if not self._wanted(len(found.grasps)):
                break
            self._outlined_object(depth, view, cells, found, clock, part=True)

    def _judge(self, depth: np.ndarray, camera: CameraIntrinsics, view: TopDownView | None,
               full_mask: np.ndarray, loop_px: np.ndarray, loop_depth: float, clock: _Clock,
               *, within: Box | None = None) -> tuple[ObjectRegion, np.ndarray] | None:
        """Steps 2 to 4 for one object's region: the :class:`ObjectRegion` and its zone, or
        None for an empty region (or, in the view, a fragment too small to be an object);
        ``within``: a box that holds the region."""
        cfg = self.config
        focal_px = 0.5 * (camera.fx + camera.fy)
        # (The mask's box serves both the fragment test and the window.)
        box = bounding_rect(full_mask, within=within)
        if view is not None and (not holdable_cells(full_mask, view.resolution_m, cfg, box=box)
                                 or cut_off(view, full_mask)):
            return None
        window = self._window(full_mask, depth, focal_px, box)
        if window is None:
            return None
        # Steps 2 to 4 see only the window: same results, a fraction of the pixels. (Copies
        # of it: the compiled loops run several times faster on contiguous rows.)
        mask = np.ascontiguousarray(full_mask[window])
        z = np.ascontiguousarray(depth[window])
        offset = np.array([window[1].start, window[0].start], dtype=float)
        with clock.step("skeleton"):
            centre = centroid(mask)
            skel = skeleton(mask)
            object_depth = median_depth(z, mask, loop_depth)
        margin_px = math.ceil(metres_to_pixels(cfg.mask_margin_m, object_depth, camera))
        zone = object_zone(mask, margin_px=margin_px)
        px_per_m = metres_to_pixels(1.0, object_depth, camera)
        proposed, judgement, fit = self._candidates(mask, zone, skel, centre, z, object_depth,
                                                    focal_px, px_per_m, offset, view, clock)
        with clock.step("selection"):
            centres = proposed.centres + offset
            centre = (centre[0] + offset[0], centre[1] + offset[1])
            lengths, widths = proposed.lengths, judgement.object_width_px
            if fit is not None:
                fitted = np.isfinite(fit.opening_m)
                centres = np.where(fitted[:, None], fit.centre_px + offset, centres)
                lengths = np.where(fitted, fit.opening_m * px_per_m, lengths)
                widths = np.where(fitted, fit.object_width_m * px_per_m, widths)
            distance_m = np.hypot(centres[:, 0] - centre[0], centres[:, 1] - centre[1]) / px_per_m
            max_opening = self.gripper.max_opening_m
            if fit is None:
                scores = centre_score(distance_m, max_opening_m=max_opening)
            else:
                scores = grasp_scores(fit, distance_m, max_opening_m=max_opening,
                                      friction_coefficient=self.config.friction_coefficient)
            # Candidates the jaws were not fitted to have no score of their own.
            scores = np.where(np.isfinite(scores), scores, 0.0)
            order = rank(centres, proposed.angles, centre, proposed.verdict, scores)
            candidates = _candidate_list(
                order, centres, proposed.angles, lengths, proposed.widths, proposed.verdict,
                judgement.reference_depth_m, widths, scores,
                None if fit is None else fit.opening_m,
                None if fit is None else VIRTUAL_HEIGHT_M - judgement.reference_depth_m
                - fit.tips_m)
            valid = np.flatnonzero(candidates.verdicts == VERDICTS.index("valid"))
            best = int(valid[0]) if valid.size else None
        full_skeleton = np.zeros_like(full_mask)
        full_skeleton[window] = skel
        full_zone = np.zeros_like(full_mask)
        full_zone[window] = zone
        region = ObjectRegion(loop_px=loop_px, mask=full_mask, centroid_px=centre,
                              skeleton=full_skeleton, candidates=candidates, best=best)
        return region, full_zone

    def _candidates(self, mask: np.ndarray, zone: np.ndarray, skel: np.ndarray,
                    centre: tuple[float, float],
                    z: np.ndarray, object_depth: float, focal_px: float, px_per_m: float,
                    offset: np.ndarray, view: TopDownView | None, clock: _Clock
                    ) -> tuple[_Proposed, Judgement, FingerFit | None]:
        """Steps 3 and 4 for one object (window coordinates): the rectangles, step 4's
        judgement and, in the view, the jaws fitted to them (:mod:`skelgrasp.steps.fingers`;
        their centres in window coordinates too).

        The paper: the strategy's rectangles, judged once. In the view, beyond the paper,
        until one fits: the rectangles on the skeleton's core (:func:`core`), then the same
        centres at six orientations from the object's major axis every 30 degrees (a wall,
        a shadow, a palm or a touching neighbour beside the object; starting from the axis,
        a box's faces are among them), then the pruned branches at their own orientation
        and those six; last, where the palm met something, those rectangles slid across
        their closing axis (:data:`SLIDES_M`).
        """
        cfg = self.config
        th = self._finger_depth(object_depth, view)
        # (skeleton, orientations): the strategy's own, and/or the six from the major axis.
        own, axes, both = (True, False), (False, True), (True, True)
        if view is None:
            tries = [(skel, own)]
        elif self.strategy_name == "skeleton":
            kept = core(skel, mask)
            tries = [(kept, own), (kept, axes), (skel & ~kept, both)]
        else:
            tries = [(skel, own), (skel, axes)]
        code = sample_code(mask, zone, z)  # the same for every try on this object
        valid, oblique, palm = (VERDICTS.index(v) for v in
                                ("valid", "contact_oblique", "palm_collision"))
        major = None
        parts: list[tuple[_Proposed, Judgement, FingerFit | None]] = []
        proposals: dict[int, tuple[np.ndarray, np.ndarray]] = {}

        def judged(centres: np.ndarray, angles: np.ndarray
                   ) -> tuple[_Proposed, Judgement, FingerFit | None]:
            """Step 4 (and, in the view, the jaws) on one try's rectangles."""
            with clock.step("rectangles"):
                lengths, widths = self._sizes(centres, z, object_depth, focal_px)
            with clock.step("selection"):
                judgement = judge_rectangles(centres, angles, lengths, widths, mask, zone, z,
                                             depth_threshold_m=th,
                                             min_finger_valid=cfg.min_finger_valid,
                                             sample_step_px=cfg.sample_step_px, code=code)
                verdict, fit = judgement.verdict, None
                if view is not None:
                    verdict, fit = self._fit(view, centres + offset, angles, judgement,
                                             px_per_m)
                    fit = dataclasses.replace(fit, centre_px=fit.centre_px - offset)
                    verdict = _jaws_on_object(verdict, fit.centre_px, mask)
            return _Proposed(centres, angles, lengths, widths, verdict), judgement, fit

        for skeleton_used, (use_own, use_axes) in tries:
            if self.strategy_name == "skeleton" and not skeleton_used.any():
                continue
            with clock.step("rectangles"):
                if id(skeleton_used) not in proposals:
                    proposals[id(skeleton_used)] = self.strategy(mask, skeleton_used, centre, cfg)
                centres, angles = proposals[id(skeleton_used)]
                turned = []
                if use_axes:
                    # The other orientations at the centres nearest the centroid only: the
                    # ranking prefers those anyway.
                    near = _nearest(centres, centre, MAX_TURNED_CENTRES)
                    if major is None:
                        major = float(line_angles(pixels_of(mask).astype(float),
                                                  np.asarray([centre]), radius_px=math.inf)[0])
                    turned = [(centres[near],
                               np.full(len(near), fold_angle(major + k * math.pi / 6)))
                              for k in range(6)]
                chosen = ([(centres, angles)] if use_own else []) + turned
                centres = np.concatenate([c for c, _ in chosen])
                angles = np.concatenate([a for _, a in chosen])
            parts.append(judged(centres, angles))
            if (parts[-1][0].verdict == valid).any():
                break
        if view is not None and not any((p[0].verdict == valid).any() for p in parts):
            # The palm meets something beside the object (a bin's wall): the same jaws
            # slid across their closing axis, away from it, still hold the object off its
            # middle if the contacts stay within the friction cone.
            centres = np.concatenate([p[0].centres[p[0].verdict == palm] for p in parts]
                                     + [np.zeros((0, 2))])
            angles = np.concatenate([p[0].angles[p[0].verdict == palm] for p in parts]
                                    + [np.zeros(0)])
            if len(centres):
                with clock.step("rectangles"):
                    near = _nearest(centres, centre, MAX_SLID_CENTRES)
                    slide_px = np.asarray(SLIDES_M) * px_per_m
                    across = np.stack([-np.sin(angles[near]), np.cos(angles[near])], axis=1)
                    slid = (centres[near][:, None, :]
                            + slide_px[None, :, None] * across[:, None, :]).reshape(-1, 2)
                parts.append(judged(slid, np.repeat(angles[near], len(SLIDES_M))))
        if not any((p[0].verdict == valid).any() for p in parts):
            # Contacts turned from the closing axis in plan (a corner clipped) rather than
            # no grasp on the object at all; they rank below square ones by their score.
            parts = [(dataclasses.replace(p[0], verdict=np.where(p[0].verdict == oblique,
                                                                 valid, p[0].verdict)),
                      p[1], p[2]) for p in parts]
        if not parts:
            empty, none = np.zeros(0), np.zeros(0, dtype=np.int64)
            return (_Proposed(np.zeros((0, 2)), empty, empty, empty, none),
                    Judgement(verdict=none, reference_depth_m=empty, object_width_px=empty,
                              part_from_px=empty, part_to_px=empty), None)
        fits = [p[2] for p in parts]
        return (_join([p[0] for p in parts]), _join([p[1] for p in parts]),
                None if fits[0] is None else _join(fits))

    def _reach_m(self) -> float:
        """How far from its centre (on the object) a rectangle's checks look: the palm's
        half diagonal, or the pads' outer faces if they reach farther."""
        g = self.gripper
        return max(math.hypot(0.5 * g.palm_length_m, 0.5 * g.palm_width_m),
                   math.hypot(0.5 * g.max_opening_m + g.pad_thickness_m,
                              0.5 * g.finger_thickness_m))

    def _fit(self, view: TopDownView, centres: np.ndarray, angles: np.ndarray,
             judgement: Judgement, px_per_m: float) -> tuple[np.ndarray, FingerFit]:
        """The jaws as they are (:func:`~skelgrasp.steps.fingers.fit_fingers`) on every
        candidate whose geometry passed step 4 (its finger verdicts were for the paper's
        full stroke and constant th, which the fit replaces): the verdicts, and the fit
        (NaN for the others)."""
        cfg, verdict = self.config, judgement.verdict.copy()
        # (Three comparisons: about 8 us on a few dozen verdicts, np.isin about 45.)
        geometric = np.zeros(len(verdict), dtype=bool)
        for name in ("valid", "finger_collision", "finger_depth_missing"):
            geometric |= verdict == VERDICTS.index(name)
        check = np.flatnonzero(geometric)
        footing = Footing(heights_m=view.height_m, shadowed=view.shadowed)
        params = FitParams.from_config(
            cfg, min_object_height_m=view.object_height_m,
            finger_clearance_m=max(cfg.finger_clearance_m,
                                   cfg.finger_noise_sigmas * view.support_spread_m))
        fit = _scatter(self._fit_jaws(footing, centres[check], angles[check], judgement, check,
                                      px_per_m=px_per_m, params=params),
                       check, len(verdict))
        # Where no candidate holds and fingers met something, those candidates again with
        # the jaws opened less: in a full bin a gripper pre-shapes to the room left it.
        for share in NARROWER_PRESHAPES:
            if (fit.verdict[check] == VERDICTS.index("valid")).any():
                break
            again = check[fit.verdict[check] == VERDICTS.index("finger_collision")]
            if not again.size:
                break
            fit = _merged(fit, self._fit_jaws(
                footing, centres[again], angles[again], judgement, again, px_per_m=px_per_m,
                params=dataclasses.replace(
                    params, preshape_clearance_m=share * cfg.preshape_clearance_m)), again)
        verdict[check] = fit.verdict[check]
        return verdict, fit

    def _fit_jaws(self, footing: Footing, centres: np.ndarray, angles: np.ndarray,
                  judgement: Judgement, index: np.ndarray, *, px_per_m: float,
                  params: FitParams) -> FingerFit:
        """:func:`~skelgrasp.fit.fingers.fit_fingers` on the candidates ``index`` of the
        judgement (``centres`` and ``angles`` theirs) with this pre-shape."""
        return fit_fingers(
            footing, centres, angles,
            (judgement.part_from_px[index], judgement.part_to_px[index]),
            VIRTUAL_HEIGHT_M - judgement.reference_depth_m[index],
            px_per_m=px_per_m, gripper=self.gripper, params=params)

    def _finger_depth(self, object_depth_m: float, view: TopDownView | None) -> float:
        """How far below the object's top the fingers must be free (th).

        In the view the object's height above the support is known: a finger can go no
        deeper than that (less ``finger_clearance_m``), so an object lower than th is
        judged to its own height, not failed for the support under it.
        """
        th = self.config.depth_threshold_m
        if view is None:
            return th
        height_m = VIRTUAL_HEIGHT_M - object_depth_m
        return max(min(th, height_m - self.config.finger_clearance_m), 0.0)

    def _window(self, mask: np.ndarray, depth: np.ndarray, focal_px: float,
                box: tuple[int, int, int, int]) -> tuple[slice, slice] | None:
        """The mask's bounding ``box`` (OpenCV's ``x, y, w, h``) grown by a rectangle's
        length, or None for an empty mask.

        A rectangle centred on the object reaches less than its length beyond the box, so
        inside the image the window holds every sample of step 4; where the window meets
        the image border, so do the rectangles, and ``out_of_image`` stays exact.
        """
        x, y, w, h = box
        if w == 0:
            return None
        if self.config.rect_size == "fixed":
            reach = self.config.fixed_length_px
        else:
            under = depth[y:y + h, x:x + w][mask[y:y + h, x:x + w]]
            under = under[np.isfinite(under) & (under > 0)]
            nearest = float(under.min()) if under.size else float(np.nanmin(
                np.where(depth > 0, depth, np.nan)))
            reach = rectangle_size_px(nearest, max_opening_m=self.gripper.max_opening_m,
                                      finger_thickness_m=0.0, focal_px=focal_px)[0]
        pad = math.ceil(float(reach)) + 2
        height, width = mask.shape
        return (slice(max(y - pad, 0), min(y + h + pad, height)),
                slice(max(x - pad, 0), min(x + w + pad, width)))

    def _sizes(self, centres: np.ndarray, depth: np.ndarray, object_depth_m: float,
               focal_px: float) -> tuple[np.ndarray, np.ndarray]:
        """Rectangle length and breadth (pixels) for each centre (step 3)."""
        cfg = self.config
        if cfg.rect_size == "fixed":
            n = len(centres)
            return np.full(n, cfg.fixed_length_px), np.full(n, cfg.fixed_width_px)
        z = depth_at(depth, centres)
        # Where the centre has no depth, the object's median depth stands in.
        z = np.where(np.isfinite(z), z, object_depth_m)
        return rectangle_size_px(z, max_opening_m=self.gripper.max_opening_m,
                                 finger_thickness_m=self.gripper.finger_thickness_m,
                                 focal_px=focal_px)

    def _grasps(self, region: ObjectRegion, index: int, depth: np.ndarray,
                camera: CameraIntrinsics) -> list[Grasp]:
        """The object's ``top_k`` best valid candidates as grasps (object ``index``), each
        one :data:`DISTINCT_M` or :data:`DISTINCT_RAD` from every better one (the others are
        the same grasp to a gripper)."""
        chosen: list[Candidate] = []
        # The valid candidates rank first.
        for k in range(region.candidates.valid_count):
            if len(chosen) == self.config.top_k:
                break
            candidate = region.candidates[k]
            if all(_distinct(candidate, c, camera) for c in chosen):
                chosen.append(candidate)
        return [self._grasp(c, index, depth, camera) for c in chosen]

    def _grasp(self, chosen: Candidate, index: int, depth: np.ndarray,
               camera: CameraIntrinsics) -> Grasp:
        if chosen.finger_depth_m is None:
            z = float(depth_at(depth, np.asarray([chosen.rect.center_px]))[0])
            surface = z if math.isfinite(z) else chosen.reference_depth_m
            pose = grasp_pose(chosen.rect, surface, camera, self.gripper.max_opening_m,
                              chosen.object_width_px)
        else:
            # The fitted jaws: the point is the object's top between them (what the pixel
            # under the centre shows may be a gap), the depth below it.
            pose = dataclasses.replace(
                grasp_pose(chosen.rect, chosen.reference_depth_m, camera, chosen.opening_m,
                           chosen.object_width_px),
                finger_depth_m=chosen.finger_depth_m)
        return Grasp(rect=chosen.rect, pose=pose, object_index=index, score=chosen.score)


@dataclasses.dataclass(frozen=True)
class _Proposed:
    """Step 3's rectangles for one object (window pixels), with their verdicts."""

    centres: np.ndarray
    angles: np.ndarray
    lengths: np.ndarray
    widths: np.ndarray
    verdict: np.ndarray


_Arrays = TypeVar("_Arrays", _Proposed, Judgement, FingerFit)


def _nearest(centres_px: np.ndarray, centre_px: tuple[float, float], count: int
             ) -> np.ndarray:
    """Indices of the (at most) ``count`` of the ``(n, 2)`` centres nearest ``centre_px``,
    nearest first (ties in their order)."""
    return np.argsort(np.hypot(centres_px[:, 0] - centre_px[0],
                               centres_px[:, 1] - centre_px[1]), kind="stable")[:count]


def _join(parts: list[_Arrays]) -> _Arrays:
    """One record of arrays from several, field by field, in order."""
    return type(parts[0])(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                             for f in dataclasses.fields(parts[0])})


def _jaws_on_object(verdict: np.ndarray, centres_px: np.ndarray, mask: np.ndarray
                    ) -> np.ndarray:
    """``verdict`` with ``centre_off_object`` wherever the fitted jaws' centre (``(n, 2)``
    pixels of ``mask``, NaN where not fitted) is off the mask, as step 4 asks of a
    rectangle's centre. The fit moves the centre to the middle of the object's extent along
    the closing axis over the pads' breadth: where the rectangle runs along the object's
    edge, the pads would squeeze a sliver of it and their centre lies beside it."""
    if compiled.enabled():
        return _jaws_on_object_loop(verdict, centres_px, mask, VERDICTS.index("centre_off_object"))
    fitted = np.flatnonzero(np.isfinite(centres_px).all(axis=1))
    at = np.rint(centres_px[fitted]).astype(np.intp)
    height, width = mask.shape
    inside = (at[:, 0] >= 0) & (at[:, 0] < width) & (at[:, 1] >= 0) & (at[:, 1] < height)
    on = np.zeros(len(at), dtype=bool)
    on[inside] = mask[at[inside, 1], at[inside, 0]]
    out = verdict.copy()
    out[fitted[~on]] = VERDICTS.index("centre_off_object")
    return out


@compiled.kernel
def _jaws_on_object_loop(verdict: np.ndarray, centres_px: np.ndarray, mask: np.ndarray,
                         off: int) -> np.ndarray:
    """:func:`_jaws_on_object` one candidate at a time (:mod:`skelgrasp.compiled`), ``off``
    the verdict ``centre_off_object``."""
    out = verdict.copy()
    height, width = mask.shape
    for i in range(centres_px.shape[0]):
        x, y = centres_px[i, 0], centres_px[i, 1]
        if not (np.isfinite(x) and np.isfinite(y)):
            continue
        col, row = int(np.rint(x)), int(np.rint(y))
        if not (0 <= col < width and 0 <= row < height and mask[row, col]):
            out[i] = off
    return out


def _merged(fit: FingerFit, part: FingerFit, index: np.ndarray) -> FingerFit:
    """``fit`` with the candidates ``index`` refitted: ``part``'s values there."""
    merged = {}
    for f in dataclasses.fields(fit):
        values = getattr(fit, f.name).copy()
        values[index] = getattr(part, f.name)
        merged[f.name] = values
    return FingerFit(**merged)


def _scatter(fit: FingerFit, index: np.ndarray, n: int) -> FingerFit:
    """The fit of candidates ``index`` spread over all ``n``: NaN for the others (0 for the
    integer verdicts, which are not read there)."""
    if compiled.enabled():
        fields = [getattr(fit, f.name) for f in dataclasses.fields(fit)]
        return FingerFit(*_scatter_loop(index, n, *fields))
    spread = {}
    for f in dataclasses.fields(fit):
        values = getattr(fit, f.name)
        full = np.full((n, *values.shape[1:]), 0 if values.dtype.kind == "i" else np.nan,
                       dtype=values.dtype)
        full[index] = values
        spread[f.name] = full
    return FingerFit(**spread)


@compiled.kernel
def _scatter_loop(index: np.ndarray, n: int, verdict: np.ndarray, centre_px: np.ndarray,
                  opening_m: np.ndarray, object_width_m: np.ndarray, tips_m: np.ndarray,
                  depth_share: np.ndarray, contact_angle_rad: np.ndarray
                  ) -> tuple[np.ndarray, ...]:
    """:func:`_scatter` of the :class:`FingerFit` fields in their order, one candidate at
    a time (:mod:`skelgrasp.compiled`)."""
    def spread(values: np.ndarray) -> np.ndarray:
        out = np.full(n, np.nan, dtype=values.dtype)
        for k in range(index.shape[0]):
            out[index[k]] = values[k]
        return out

    out_verdict = np.zeros(n, dtype=verdict.dtype)
    out_centre = np.full((n, 2), np.nan, dtype=centre_px.dtype)
    for k in range(index.shape[0]):
        i = index[k]
        out_verdict[i] = verdict[k]
        out_centre[i, 0], out_centre[i, 1] = centre_px[k, 0], centre_px[k, 1]
    return (out_verdict, out_centre, spread(opening_m), spread(object_width_m), spread(tips_m),
            spread(depth_share), spread(contact_angle_rad))


def _distinct(a: Candidate, b: Candidate, camera: CameraIntrinsics) -> bool:
    """Whether two candidates of one object are different grasps (:data:`DISTINCT_M`,
    :data:`DISTINCT_RAD`)."""
    apart_px = math.dist(a.rect.center_px, b.rect.center_px)
    turn = abs(a.rect.angle_rad - b.rect.angle_rad) % math.pi
    return (apart_px > metres_to_pixels(DISTINCT_M, a.reference_depth_m, camera)
            or min(turn, math.pi - turn) > DISTINCT_RAD)


def _candidate_list(order: np.ndarray, centres: np.ndarray, angles: np.ndarray,
                    lengths: np.ndarray, breadths: np.ndarray, verdict: np.ndarray,
                    reference_depth_m: np.ndarray, object_widths: np.ndarray,
                    scores: np.ndarray, opening_m: np.ndarray | None,
                    finger_depth_m: np.ndarray | None) -> Candidates:
    """The :class:`Candidates` of one object, in ``order``. ``opening_m`` and
    ``finger_depth_m`` are None where the jaws were not fitted, NaN for a candidate without."""
    def floats(values: np.ndarray | None) -> np.ndarray:
        if values is None:
            return np.full(len(order), np.nan)
        return np.asarray(values, dtype=float)[order]

    rects = np.stack([floats(centres[:, 0]), floats(centres[:, 1]), floats(angles),
                      floats(lengths), floats(breadths)], axis=1)
    return Candidates(rects=rects, verdicts=np.asarray(verdict, dtype=np.int64)[order],
                      reference_depth_m=floats(reference_depth_m),
                      object_width_px=floats(object_widths), score=floats(scores),
                      opening_m=floats(opening_m), finger_depth_m=floats(finger_depth_m))


def best_first(grasps: list[Grasp], count: int) -> list[Grasp]:
    """The ``count`` best of ``grasps`` by score, best first (ties in their order): the best
    of each object before a second one on any object, so that the list spreads over as many
    objects as it can, and is still in non-increasing score."""
    ordered = sorted(grasps, key=lambda g: -g.score)
    seen: set[int] = set()
    firsts: list[Grasp] = []
    for grasp in ordered:
        if grasp.object_index not in seen:
            seen.add(grasp.object_index)
            firsts.append(grasp)
    chosen = firsts[:count]
    taken = {id(g) for g in chosen}
    chosen += [g for g in ordered if id(g) not in taken][:count - len(chosen)]
    return sorted(chosen, key=lambda g: -g.score)


def rank(centres_px: np.ndarray, angles_rad: np.ndarray, centroid_px: tuple[float, float],
         verdict: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """The selection's order of one object's candidates: the valid ones by score, highest
    first, then the others; ties (and the others) in the paper's order
    (:func:`~skelgrasp.steps.selection.rank_by_distance`)."""
    paper = rank_by_distance(centres_px, angles_rad, centroid_px)
    position = np.empty(len(paper), dtype=np.int64)
    position[paper] = np.arange(len(paper))
    valid = verdict == VERDICTS.index("valid")
    return np.lexsort((position, np.where(valid, -scores, np.inf)))


BRIDGE_M = 0.006
"""Gaps up to about this between small pieces of object cells in the view do not split an
outlined part."""


def failures(objects: list[ObjectRegion] | tuple[ObjectRegion, ...]) -> str:
    """What failed on each object, counted: each object's most frequent verdict among its
    candidates (``"finger_collision on 3, object_too_wide on 1"``; ``"no candidates"``
    for an object that had none), the commonest first (ties in :data:`VERDICTS`' order)."""
    counts = np.zeros(len(VERDICTS) + 1, dtype=np.int64)  # the last: no candidates
    for region in objects:
        verdicts = region.candidates.verdicts
        counts[np.bincount(verdicts, minlength=len(VERDICTS)).argmax()
               if len(verdicts) else len(VERDICTS)] += 1
    names = [*VERDICTS, "no candidates"]
    order = np.argsort(-counts, kind="stable")
    return ", ".join(f"{names[k]} on {counts[k]}" for k in order if counts[k])


def cut_off(view: TopDownView, mask: np.ndarray) -> bool:
    """Whether the view's cells ``mask`` reach where a tote's pile runs on past the image's
    border (:attr:`TopDownView.cut_off`): an object there cannot be judged whole."""
    return view.cut_off is not None and bool((mask & view.cut_off).any())


def holdable(area_m2: float | np.ndarray, length_m: float | np.ndarray,
             cfg: DetectorConfig) -> bool | np.ndarray:
    """Whether a region of the view is an object rather than a fragment: at least
    ``min_object_area_m2`` on the support, or its box's diagonal at least
    ``min_object_length_m`` (a thin wall is long, a fragment short as well as small)."""
    return (area_m2 >= cfg.min_object_area_m2) | (length_m >= cfg.min_object_length_m)


def holdable_cells(mask: np.ndarray, resolution_m: float, cfg: DetectorConfig, *,
                   box: tuple[int, int, int, int] | None = None) -> bool:
    """Whether the view's cells ``mask`` (cells of ``resolution_m``) are an object rather
    than a fragment (:func:`holdable`); ``box``: the mask's bounding box, where known."""
    _, _, w, h = bounding_rect(mask) if box is None else box
    return bool(holdable(float(np.count_nonzero(mask)) * resolution_m ** 2,
                         math.hypot(w, h) * resolution_m, cfg))


def uncovered_parts(view: TopDownView, covered: np.ndarray, cfg: DetectorConfig
                    ) -> Iterator[np.ndarray]:
    """The view's connected parts of object cells (8-connected) that are objects
    (:func:`holdable`) and that ``covered`` leaves mostly (over half) uncovered, each as an
    ``H x W`` bool mask, highest first (ties: the first in row order); made one by one, as
    they are asked for."""
    cell_m2 = view.resolution_m ** 2
    min_cells = math.ceil(cfg.min_object_area_m2 / cell_m2)
    min_length_cells = cfg.min_object_length_m / view.resolution_m
    radius = max(1, int(round(0.5 * BRIDGE_M / view.resolution_m)))
    # Everything below happens within the objects' box (with room for the closing), which
    # numbers the parts as the whole view would; ``covered`` lies within it too.
    box = box_of(view.objects, 2 * radius + 1, even=True)
    if box is None:
        return
    objects, covered = view.objects[box], covered[box]
    # A thin wall seen through dropouts (a tube's, a bracket's) is a dotted line of object
    # cells: gaps up to BRIDGE_M between pieces smaller than min_cells do not split it.
    # (Parts that large stay apart: objects packed in a bin are that close.)
    count, labels = cv2.connectedComponents(objects.view(np.uint8), connectivity=8)
    # (np.take: a lookup per cell at about half the cost of indexing with an array.)
    pieces = objects & np.take(part_areas(labels, count) < min_cells, labels)
    bridged = close_ellipse(pieces, 2 * radius + 1)
    bridged |= (objects & ~pieces).view(np.uint8)
    count, labels = cv2.connectedComponents(bridged, connectivity=8)
    if count <= 1:
        return
    # Per part: its cells, its covered cells and its top (object cells are seen: finite).
    areas, seen_covered, top = part_summary(labels, count, covered, objects,
                                            view.height_m[box])
    # A part too small in area may still be long: its box's diagonal, from the cells of
    # those parts only (a part as long as that has at least as many cells).
    small = (areas < min_cells) & (areas >= min_length_cells)
    small[0] = False
    long_enough = np.zeros(count, dtype=bool)
    if small.any():
        extent = part_extents(labels, count, small)
        long_enough = small & holdable(areas * cell_m2, np.hypot(*extent) * view.resolution_m,
                                       cfg)
    holdable_part = [areas[k] >= min_cells or long_enough[k] for k in range(count)]
    kept = [k for k in range(1, count)
            if holdable_part[k] and seen_covered[k] <= 0.5 * areas[k]]
    # A part mostly covered holds a found object and what touches it (a box against a
    # ball): what the found regions leave of it, away from their rims, are objects too.
    rest = [k for k in range(1, count) if holdable_part[k] and seen_covered[k] > 0.5 * areas[k]
            and areas[k] - seen_covered[k] >= min_cells]
    pieces_of = _remainders(labels, rest, covered, min_cells, radius=2 * radius + 1)
    order = sorted([(-top[k], k, None) for k in kept]
                   + [(-float(np.max(view.height_m[box][piece])), k, i)
                      for k, pieces in pieces_of.items() for i, piece in enumerate(pieces)],
                   key=lambda item: (item[0], item[1], -1 if item[2] is None else item[2]))
    for _, k, i in order:
        part = np.zeros(view.objects.shape, dtype=bool)
        part[box] = labels == k if i is None else pieces_of[k][i]
        yield part


def _remainders(labels: np.ndarray, parts: list[int], covered: np.ndarray, min_cells: int, *,
                radius: int) -> dict[int, list[np.ndarray]]:
    """Per labelled part of ``parts``, the pieces of it that ``covered`` (grown by
    ``radius`` cells, and the pieces opened by as much, so that no sliver along a found
    region's rim is left) leaves of at least ``min_cells`` cells, largest first."""
    if not parts:
        return {}
    kernel = ellipse(2 * radius + 1)
    away = ~cv2.dilate(covered.view(np.uint8), kernel).view(bool)
    out: dict[int, list[np.ndarray]] = {}
    for k in parts:
        left = cv2.morphologyEx(((labels == k) & away).view(np.uint8), cv2.MORPH_OPEN, kernel)
        count, pieces = cv2.connectedComponents(left, connectivity=8)
        sizes = np.bincount(pieces.ravel(), minlength=count)
        out[k] = [pieces == j for j in sorted(range(1, count), key=lambda j: -sizes[j])
                  if sizes[j] >= min_cells]
    return out


_VIEW_TO_SUPPORT = np.diag([1.0, -1.0, -1.0])
"""The view's axes in the support frame: x, -y, -z."""
_VIEW_TO_SUPPORT.flags.writeable = False


def to_camera(grasp: Grasp, view: TopDownView, camera: CameraIntrinsics) -> Grasp:
    """A grasp found in the view, in the camera's frame and image.

    The pose's position and axes go through the view's frames (:mod:`skelgrasp.types`):
    its approach becomes the support's downward normal. The camera rectangle is the jaws'
    line at the grasp point projected into the image, its breadth the finger's thickness.
    """
    pose = grasp.pose
    position = view.view_to_camera(np.asarray(pose.position_m))
    rotation = view.support_to_camera[:3, :3] @ _VIEW_TO_SUPPORT @ pose.rotation
    # A product of rotations: SciPy's check and re-orthogonalisation cost about 0.2 ms a
    # grasp, against 0.03 without.
    quat = Rotation.from_matrix(rotation, assume_valid=True).as_quat(canonical=True)
    point = tuple(position.tolist())
    camera_pose = GraspPose(position_m=point, orientation_xyzw=tuple(quat.tolist()),
                            opening_m=pose.opening_m, object_width_m=pose.object_width_m,
                            finger_depth_m=pose.finger_depth_m)
    # The rectangle's ends in Python floats, the same IEEE operations as NumPy's on a few
    # points at a tenth of their cost.
    half_length = 0.5 * pose.opening_m
    half_width = 0.5 * grasp.rect.width_px * view.resolution_m  # the finger's thickness
    closing, across = rotation[:, 0].tolist(), rotation[:, 1].tolist()

    def pixel(x: float, y: float, z: float) -> tuple[float, float]:
        return camera.fx * x / z + camera.cx, camera.fy * y / z + camera.cy

    def along(shift: float, axis: list[float]) -> tuple[float, float]:
        """The pixel ``shift`` metres from the grasp point along ``axis`` (``p + (-s) a``
        is ``p - s a`` exactly)."""
        x, y, z = (p + shift * a for p, a in zip(point, axis, strict=True))
        return pixel(x, y, z)

    start, end = along(-half_length, closing), along(half_length, closing)
    side = np.subtract(along(half_width, across), along(-half_width, across))
    axis = np.subtract(end, start)
    rect = GraspRect(center_px=pixel(*point),
                     angle_rad=float(fold_angle(math.atan2(axis[1], axis[0]))),
                     length_px=float(np.linalg.norm(axis)), width_px=float(np.linalg.norm(side)))
    return Grasp(rect=rect, pose=camera_pose, object_index=grasp.object_index,
                 view_rect=grasp.rect, score=grasp.score)


def depth_at(depth: np.ndarray, centres_px: np.ndarray) -> np.ndarray:
    """Depth (metres) at the nearest pixel of each ``(x, y)`` centre; NaN where missing."""
    # (np.minimum and np.maximum: np.clip costs several times more on a few centres.)
    xi = np.minimum(np.maximum(np.rint(centres_px[:, 0]).astype(int), 0), depth.shape[1] - 1)
    yi = np.minimum(np.maximum(np.rint(centres_px[:, 1]).astype(int), 0), depth.shape[0] - 1)
    z = depth[yi, xi].astype(float)
    return np.where(np.isfinite(z) & (z > 0), z, np.nan)


def median_depth(depth: np.ndarray, mask: np.ndarray, fallback_m: float) -> float:
    """Median valid depth inside the mask (metres), or ``fallback_m`` when it has none."""
    x, y, w, h = bounding_rect(mask)
    values = depth[y:y + h, x:x + w]
    median = flagged_median(values, mask[y:y + h, x:x + w] & valid_depth(values))
    return median if math.isfinite(median) else fallback_m
