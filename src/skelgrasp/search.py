"""The search policy: which objects are tried, and which rectangles on each, until the
grasps wanted are found.

The paper's search (:class:`Search`, on the camera's image, ``--preset paper``): the walks
of step 1 find the objects, highest first; on each, the strategy's rectangles are judged
once (step 4); the first object with a valid grasp ends the search (``top_k`` 1), and
objects without one give way to the next walk, up to ``max_objects``.

Beyond the paper, on the support's top-down view (:class:`ViewSearch`, the default):

- the jaws are fitted to every rectangle (:mod:`skelgrasp.fit`), and until one holds the
  object is tried again: the rectangles on the skeleton's core, then the same centres at
  :data:`~skelgrasp.retries.TURNS` orientations from the object's major axis, then the
  pruned branches; where the palm met something, the rectangles slid across their closing
  axis (:data:`~skelgrasp.retries.SLIDES_M`); where still none holds and fingers met
  something, the jaws opened less (:data:`~skelgrasp.retries.NARROWER_PRESHAPES`); where
  nothing else holds, contacts turned in plan (:func:`oblique_as_valid`);
- a region without a valid grasp is cut at its steps, folds and necks, and its parts are
  tried (:meth:`ViewSearch._split`); the object cells no walk closed around are objects
  too, by their outlines (:meth:`ViewSearch._outlined`);
- the view's shadows are filled as what could hide in them, and where that leaves no grasp,
  as the support around them (:func:`skelgrasp.detector.shadow_passes`).

A frame's searches, shadow passes included, share one :class:`~skelgrasp.budget.Budget`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import cv2
import numpy as np

from skelgrasp.budget import Budget
from skelgrasp.candidates import (
    ObjectWindow,
    Proposed,
    Tried,
    failures,
    join,
    object_window,
    ranked_region,
    rectangle_sizes,
)
from skelgrasp.clock import Clock
from skelgrasp.cloud import organised_cloud
from skelgrasp.config import DetectorConfig
from skelgrasp.fit.clearance import footing_of
from skelgrasp.fit.fingers import FingerFit, FitParams
from skelgrasp.fit.jaws import JawSite, fit_jaws
from skelgrasp.grasps import best_first, holds_a_grasped_object, object_grasps
from skelgrasp.masks import Box, bounding_rect, box_of, dilated, largest_part
from skelgrasp.retries import (
    NARROWER_PRESHAPES,
    oblique_as_valid,
    slid,
    turned,
    with_verdict,
)
from skelgrasp.steps.boundary import BoundaryParams, boundary_points
from skelgrasp.steps.contour import closed_contour, link_neighbours
from skelgrasp.steps.objects import cut_off, holdable_cells, uncovered_parts
from skelgrasp.steps.rectangles import line_angles
from skelgrasp.steps.region import RegionParams, object_region, smooth, split_at_steps
from skelgrasp.steps.selection import (
    Judgement,
    JudgementParams,
    judge_rectangles,
    sample_code,
)
from skelgrasp.steps.skeleton import core, pixels_of
from skelgrasp.steps.surfaces import parts_of, surface_labels
from skelgrasp.strategies import Proposals, Strategy
from skelgrasp.types import (
    VERDICTS,
    VIRTUAL_HEIGHT_M,
    CameraIntrinsics,
    Grasp,
    GripperSpec,
    ObjectRegion,
    TopDownView,
)


@dataclass(frozen=True, eq=False)
class Try:
    """One try on an object: the skeleton whose rectangles it takes, at the strategy's own
    orientations (``own``) and/or at the :data:`~skelgrasp.retries.TURNS` from the major
    axis (``turned``)."""

    skeleton: np.ndarray
    own: bool
    turned: bool


@dataclass
class Found:
    """What one search has found so far: the objects it looked at, in order, and their
    grasps; ``parts`` of the objects are parts of a region cut at its steps."""

    objects: list[ObjectRegion] = dataclasses.field(default_factory=list)
    grasps: list[Grasp] = dataclasses.field(default_factory=list)
    parts: int = 0

    @property
    def tried(self) -> int:
        """The objects that count against ``max_objects``: all but the parts."""
        return len(self.objects) - self.parts


@dataclass(frozen=True)
class Searched:
    """What a search found in one image: the ``top_k`` best grasps, best first, the objects
    it looked at, the boundary points (``(n, 2)`` pixels) and the reason."""

    grasps: list[Grasp]
    objects: tuple[ObjectRegion, ...]
    boundary_px: np.ndarray
    reason: str


class Search:
    """The paper's search on one image (module docstring); a new one for each image.

    Parameters
    ----------
    depth, camera
        The ``H x W`` image (metres, 0 or NaN missing) and its intrinsics.
    config, gripper, strategy
        The detector's.
    clock
        The detector's timings.
    budget
        The frame's :class:`Budget` (None: one of ``config.max_judged`` for this search).
    """

    without_boundary: str | None = "no boundary points"
    """The reason a search ends at an image without boundary points (None: it goes on)."""

    def __init__(self, depth: np.ndarray, camera: CameraIntrinsics, *,
                 config: DetectorConfig, gripper: GripperSpec, strategy: Strategy,
                 clock: Clock, budget: Budget | None = None) -> None:
        self.depth, self.camera = depth, camera
        self.config, self.gripper, self.strategy, self.clock = config, gripper, strategy, clock
        self.budget = Budget(config.max_judged) if budget is None else budget
        self.walk_band: np.ndarray | None = None
        """Where boundary points are scored (the cloud's grid, bool), or None: everywhere."""
        self.objects_box: Box | None = None
        """A box that holds every region, or None."""
        self.first_grasped: int | None = None
        """The index among the objects found of the first with a grasp (None: none yet)."""

    def run(self) -> Searched:
        """Steps 1 to 4 on the image's objects, tried in turn while grasps are wanted."""
        cfg, clock = self.config, self.clock
        with clock.step("cloud"):
            points, pixels = organised_cloud(self.depth, self.camera, stride=cfg.stride_px)
        with clock.step("boundary"):
            _, is_boundary = boundary_points(
                points, pixels, image_shape=self.camera.shape,
                focal_px=0.5 * (self.camera.fx + self.camera.fy),
                params=BoundaryParams.from_config(cfg), within=self.walk_band)
        boundary_xyz, boundary_px = points[is_boundary], pixels[is_boundary]
        if len(boundary_xyz) == 0 and self.without_boundary is not None:
            return Searched([], (), boundary_px, self.without_boundary)
        found = Found()
        self._walks(boundary_xyz, boundary_px, found)
        self._after_walks(found)
        if found.grasps:
            reason = "grasp found"
        elif found.objects:
            reason = f"no valid grasp on {len(found.objects)} object(s): {failures(found.objects)}"
        elif len(boundary_xyz) == 0:
            reason = "nothing in the workspace"
        else:
            reason = "no closed contour"
        if not found.grasps:
            reason = self.budget.stopped(reason)
        return Searched(best_first(found.grasps, cfg.top_k), tuple(found.objects), boundary_px,
                        reason)

    def _walks(self, boundary_xyz: np.ndarray, boundary_px: np.ndarray, found: Found) -> None:
        """The objects the walks close around (``(n, 3)`` boundary points, metres, and
        their ``(n, 2)`` pixels), highest first, into ``found``."""
        cfg, clock = self.config, self.clock
        available = np.ones(len(boundary_xyz), dtype=bool)
        if len(boundary_xyz):
            with clock.step("contour"):
                neighbours = link_neighbours(boundary_xyz, link_radius_m=cfg.link_radius_m)
        while found.tried < cfg.max_objects and available.any() and self._wanted(found):
            with clock.step("contour"):
                loop, visited = closed_contour(
                    boundary_xyz, neighbours, available, link_radius_m=cfg.link_radius_m,
                    min_points=cfg.min_loop_points, min_extent_m=cfg.min_loop_extent_m,
                    min_width_m=cfg.min_loop_width_m, min_start_links=cfg.min_start_links)
                available &= ~visited
            if loop is None:
                continue
            judged = self._walked_object(boundary_xyz[loop], boundary_px[loop])
            if judged is None:
                continue
            region, zone = judged
            # The object's other band rows would start the next walk on the same object.
            available &= ~zone[boundary_px[:, 1], boundary_px[:, 0]]
            self._add(found, region)
            self._after_object(found, region)

    def _wanted(self, found: Found) -> bool:
        """Whether to look at more objects: until one has a grasp and ``compared_objects``
        more have been looked at (every object for ``top_k`` above 1); none once the budget
        is spent."""
        cfg = self.config
        return ((self.first_grasped is None or cfg.top_k > 1
                 or len(found.objects) - 1 - self.first_grasped < cfg.compared_objects)
                and not self.budget.spent)

    @property
    def comparing(self) -> bool:
        """Whether a grasp is found and the objects after it are only compared with it
        (``top_k`` 1): they get the ordinary tries, not the last resorts."""
        return self.first_grasped is not None and self.config.top_k == 1

    def _walked_object(self, loop_xyz: np.ndarray, loop_px: np.ndarray
                       ) -> tuple[ObjectRegion, np.ndarray] | None:
        """Steps 1c to 4 for one closed contour: the region and its zone, or None
        (:meth:`_judge`)."""
        cfg = self.config
        loop_depth = float(loop_xyz[:, 2].max())
        with self.clock.step("region"):
            full_mask = object_region(loop_px, self.depth, loop_depth_m=loop_depth,
                                      params=RegionParams.from_config(cfg))
            full_mask = self._own_cells(full_mask)
        return self._judge(full_mask, loop_px, loop_depth, within=self.objects_box)

    def _add(self, found: Found, region: ObjectRegion, *, part: bool = False) -> None:
        """``region`` and its grasps into ``found`` (``part``: of a region cut at its
        steps)."""
        found.objects.append(region)
        found.parts += part
        index = len(found.objects) - 1
        if holds_a_grasped_object(region, found.objects, found.grasps):
            return
        grasps = object_grasps(region, index, self.depth, self.camera, top_k=self.config.top_k,
                               max_opening_m=self.gripper.max_opening_m)
        if grasps and self.first_grasped is None:
            self.first_grasped = index
        found.grasps += grasps

    def _judge(self, full_mask: np.ndarray, loop_px: np.ndarray, loop_depth: float, *,
               within: Box | None = None) -> tuple[ObjectRegion, np.ndarray] | None:
        """Steps 2 to 4 for one object's region: the :class:`ObjectRegion` and its zone, or
        None for an empty region or one that is no object (:meth:`_is_object`);
        ``within``: a box that holds the region."""
        # (The mask's box serves both the object test and the window.)
        box = bounding_rect(full_mask, within=within)
        if not self._is_object(full_mask, box):
            return None
        window = object_window(full_mask, self.depth, self.camera, box=box,
                               loop_depth_m=loop_depth, cfg=self.config, gripper=self.gripper,
                               clock=self.clock)
        if window is None:
            return None
        tried = self._candidates(window)
        with self.clock.step("selection"):
            return ranked_region(window, tried, loop_px, height_share=self._height_share(window),
                                 gripper=self.gripper, cfg=self.config)

    def _candidates(self, window: ObjectWindow) -> Tried:
        """Steps 3 and 4 for one object (window pixels): its tries (:meth:`_tries`) until
        one has a valid rectangle, then :meth:`_last_tries` and :func:`oblique_as_valid`;
        all they made, in order."""
        cfg, clock = self.config, self.clock
        th = self._finger_depth_m(window.depth_m)
        code = sample_code(window.mask, window.zone, window.depth)  # the same for every try
        valid = VERDICTS.index("valid")
        major = None
        parts: list[Tried] = []
        proposals: dict[int, Proposals] = {}
        for attempt in self._tries(window):
            if self.budget.spent:
                break
            if self.strategy.on_skeleton and not attempt.skeleton.any():
                continue
            with clock.step("rectangles"):
                if id(attempt.skeleton) not in proposals:
                    proposals[id(attempt.skeleton)] = self.strategy(
                        window.mask, attempt.skeleton, window.centroid_px, cfg)
                centres, angles = proposals[id(attempt.skeleton)]
                chosen = [(centres, angles)] if attempt.own else []
                if attempt.turned:
                    if major is None:
                        major = float(line_angles(pixels_of(window.mask).astype(float),
                                                  np.asarray([window.centroid_px]),
                                                  radius_px=math.inf)[0])
                    chosen += turned(centres, window.centroid_px, major)
                centres = np.concatenate([c for c, _ in chosen])
                angles = np.concatenate([a for _, a in chosen])
            parts.append(self._judged(window, centres, angles, th=th, code=code))
            if (parts[-1].proposed.verdict == valid).any():
                break
        if not self.comparing:
            parts += self._last_tries(window, parts, th=th, code=code)
        parts = oblique_as_valid(parts)
        if not parts:
            empty, none = np.zeros(0), np.zeros(0, dtype=np.int64)
            return Tried(Proposed(np.zeros((0, 2)), empty, empty, empty, none),
                         Judgement(verdict=none, reference_depth_m=empty,
                                   object_width_px=empty, part_from_px=empty,
                                   part_to_px=empty), None)
        fits = [p.fit for p in parts]
        return Tried(join([p.proposed for p in parts]), join([p.judgement for p in parts]),
                     None if fits[0] is None else join(fits))

    def _judged(self, window: ObjectWindow, centres: np.ndarray, angles: np.ndarray, *,
                th: float, code: np.ndarray, preshape_m: float | None = None) -> Tried:
        """Step 3's sizes and step 4 (and, where the search fits them, the jaws) on one
        try's rectangles; ``th`` the finger depth, ``code`` step 4's samples' code,
        ``preshape_m`` the room the jaws leave a side (None: the config's)."""
        cfg = self.config
        self.budget.judged += len(centres)
        with self.clock.step("rectangles"):
            lengths, widths = rectangle_sizes(centres, window, cfg=cfg, gripper=self.gripper)
        with self.clock.step("selection"):
            judgement = judge_rectangles(
                centres, angles, lengths, widths, code, window.depth,
                params=JudgementParams.from_config(cfg, depth_threshold_m=th))
            fit = self._fit(window, centres, angles, judgement, preshape_m=preshape_m)
        verdict = judgement.verdict if fit is None else fit.verdict
        return Tried(Proposed(centres, angles, lengths, widths, verdict), judgement, fit)

    # What the view adds (ViewSearch); the paper's image has none of it.

    def _own_cells(self, full_mask: np.ndarray) -> np.ndarray:
        """The region of step 1c as the object's own cells."""
        return full_mask

    def _is_object(self, full_mask: np.ndarray, box: tuple[int, int, int, int]) -> bool:
        """Whether a region (its bounding ``box``) is an object to judge."""
        return True

    def _finger_depth_m(self, object_depth_m: float) -> float:
        """How far below the object's top the fingers must be free (th)."""
        return self.config.depth_threshold_m

    def _height_share(self, window: ObjectWindow) -> float:
        """The object's top as a share of the frame's highest object's: the camera's image
        knows no support to stand on, so every object scores alike."""
        return 1.0

    def _tries(self, window: ObjectWindow) -> list[Try]:
        """The tries on one object, in order: the paper's one."""
        return [Try(window.skeleton, own=True, turned=False)]

    def _fit(self, window: ObjectWindow, centres: np.ndarray, angles: np.ndarray,
             judgement: Judgement, *, preshape_m: float | None) -> None:
        """The jaws on one try's rectangles: the paper's rectangle is not fitted, step 4's
        verdicts stand."""
        return None

    def _last_tries(self, window: ObjectWindow, parts: list[Tried], *, th: float,
                    code: np.ndarray) -> list[Tried]:
        """Tries after the others, where none held."""
        return []

    def _after_object(self, found: Found, region: ObjectRegion) -> None:
        """After a walk's object is judged."""

    def _after_walks(self, found: Found) -> None:
        """After the walks."""


class ViewSearch(Search):
    """The search beyond the paper on the support's top-down view (module docstring); a new
    one for each filling of the view.

    Parameters
    ----------
    view
        The view, its shadows filled.
    config, gripper, strategy
        The detector's.
    clock
        The detector's timings.
    budget
        The frame's :class:`Budget`, shared by its shadow passes (None: one of
        ``config.max_judged`` for this pass).
    """

    without_boundary = None
    """In the view, an object too thin for any boundary band (a plate on edge) still has its
    outline (:meth:`_outlined`): without boundary points there is no walk, not no search."""

    def __init__(self, view: TopDownView, *, config: DetectorConfig, gripper: GripperSpec,
                 strategy: Strategy, clock: Clock, budget: Budget | None = None) -> None:
        super().__init__(view.depth_m, view.camera, config=config, gripper=gripper,
                         strategy=strategy, clock=clock, budget=budget)
        cfg = config
        self.view = view
        # Walks start and run only beside objects in the workspace: a wall's rim, an arm or
        # the table's far edge never starts a walk, so boundary points there are not even
        # scored. The boundary band lies within about r_s of an object's rim. (The objects'
        # box bounds every region below as well.)
        self.objects_box = box_of(view.objects, 0)
        reach = 2 * math.ceil(cfg.radius_m / view.resolution_m) + 1
        self.walk_band = dilated(view.objects, np.ones((reach, reach), np.uint8),
                                 within=self.objects_box)[::cfg.stride_px, ::cfg.stride_px]
        self.footing = footing_of(view, dropout_obstacle_m=cfg.dropout_obstacle_m)
        self.fit_params = FitParams.from_config(
            cfg, min_object_height_m=view.object_height_m,
            finger_clearance_m=max(cfg.finger_clearance_m,
                                   cfg.finger_noise_sigmas * view.support_spread_m))
        with np.errstate(invalid="ignore"):
            self.top_m = float(np.nanmax(view.height_m, where=view.objects, initial=0.0))
        """The highest object cell's height above the support (metres; 0 without objects)."""
        self.surfaces: np.ndarray | None = None
        """The view's object cells numbered by surface (:func:`surface_labels`), made for the
        first region that is cut and shared by the others."""

    def _own_cells(self, full_mask: np.ndarray) -> np.ndarray:
        """Only what stands on the support in the workspace is object: the region cannot
        leak onto the table, a wall or a shadow; of a contour around touching objects, the
        one on top."""
        cfg, within = self.config, self.objects_box
        # The cut leaves a ragged rim where a wall's side was seen (each spur would grow a
        # skeleton branch).
        full_mask = largest_part(smooth(full_mask & self.view.objects, radius_px=cfg.smooth_px,
                                        keep_thin=True, within=within), within=within)
        return split_at_steps(full_mask, self.view.height_m, step_m=cfg.split_step_m,
                              within=within)

    def _is_object(self, full_mask: np.ndarray, box: tuple[int, int, int, int]) -> bool:
        """Not a fragment too small to be an object, nor cut off by the image's border."""
        return (holdable_cells(full_mask, self.view.resolution_m, self.config, box=box)
                and not cut_off(self.view, full_mask))

    def _height_share(self, window: ObjectWindow) -> float:
        """The object's top as a share of the frame's highest object cell's (the view's
        heights above the support)."""
        heights = self.view.height_m[window.window][window.mask]
        top = float(np.nanmax(heights, initial=0.0))
        return top / self.top_m if self.top_m > 0 else 1.0

    def _finger_depth_m(self, object_depth_m: float) -> float:
        """th, or less: in the view the object's height above the support is known, and a
        finger can go no deeper than that (less ``finger_clearance_m``), so an object lower
        than th is judged to its own height, not failed for the support under it."""
        th = self.config.depth_threshold_m
        height_m = VIRTUAL_HEIGHT_M - object_depth_m
        return max(min(th, height_m - self.config.finger_clearance_m), 0.0)

    def _tries(self, window: ObjectWindow) -> list[Try]:
        """The strategy's rectangles, then the same centres turned
        (:data:`~skelgrasp.retries.TURNS`); on the skeleton (:attr:`Strategy.on_skeleton`),
        its core first and then its pruned branches, at their own orientation and turned (a
        wall, a shadow, a palm or a touching neighbour beside the object)."""
        skel = window.skeleton
        if not self.strategy.on_skeleton:
            return [Try(skel, own=True, turned=False), Try(skel, own=False, turned=True)]
        kept = core(skel, window.mask)
        return [Try(kept, own=True, turned=False), Try(kept, own=False, turned=True),
                Try(skel & ~kept, own=True, turned=True)]

    def _fit(self, window: ObjectWindow, centres: np.ndarray, angles: np.ndarray,
             judgement: Judgement, *, preshape_m: float | None) -> FingerFit:
        """The jaws as they are (:func:`~skelgrasp.fit.jaws.fit_jaws`), which decide the
        verdicts of the rectangles whose geometry passed step 4; pre-shaped with
        ``preshape_m`` a side where given."""
        site = JawSite(footing=self.footing, mask=window.mask, offset_px=window.offset_px,
                       px_per_m=window.px_per_m)
        params = (self.fit_params if preshape_m is None
                  else dataclasses.replace(self.fit_params, preshape_clearance_m=preshape_m))
        return fit_jaws(site, centres, angles, judgement, params=params, gripper=self.gripper)

    def _last_tries(self, window: ObjectWindow, parts: list[Tried], *, th: float,
                    code: np.ndarray) -> list[Tried]:
        """Where no rectangle holds: where the palm met something beside the object (a
        bin's wall), the same jaws slid across their closing axis, away from it, still hold
        the object off its middle if the contacts stay within the friction cone; then,
        where the fingers met something, the jaws opened less
        (:data:`~skelgrasp.retries.NARROWER_PRESHAPES`)."""
        tried = list(parts)
        for more in (self._slid, self._narrower):
            if self.budget.spent or any((p.proposed.verdict == VERDICTS.index("valid")).any()
                                        for p in tried):
                break
            tried += more(window, tried, th=th, code=code)
        return tried[len(parts):]

    def _slid(self, window: ObjectWindow, parts: list[Tried], *, th: float,
              code: np.ndarray) -> list[Tried]:
        """The rectangles nearest the centroid whose palm met something, slid
        :data:`~skelgrasp.retries.SLIDES_M` across their closing axis."""
        centres, angles = with_verdict(parts, "palm_collision")
        if not len(centres):
            return []
        with self.clock.step("rectangles"):
            centres, angles = slid(centres, angles, window.centroid_px,
                                   px_per_m=window.px_per_m)
        return [self._judged(window, centres, angles, th=th, code=code)]

    def _narrower(self, window: ObjectWindow, parts: list[Tried], *, th: float,
                  code: np.ndarray) -> list[Tried]:
        """The rectangles whose fingers met something, the jaws opened by each share of
        :data:`~skelgrasp.retries.NARROWER_PRESHAPES` in turn until one holds (those that still meet
        something go on to the next)."""
        tried: list[Tried] = []
        for share in NARROWER_PRESHAPES:
            centres, angles = with_verdict(tried[-1:] or parts, "finger_collision")
            if not len(centres) or self.budget.spent:
                break
            tried.append(self._judged(window, centres, angles, th=th, code=code,
                                      preshape_m=share * self.config.preshape_clearance_m))
            if (tried[-1].proposed.verdict == VERDICTS.index("valid")).any():
                break
        return tried

    def _after_object(self, found: Found, region: ObjectRegion) -> None:
        """A walk's region without a valid grasp: its parts (:meth:`_split`)."""
        if region.best is None:
            self._split(region.mask, found)

    def _after_walks(self, found: Found) -> None:
        """The objects the walks did not close around, by their outlines (:meth:`_outlined`)."""
        self._outlined(found)

    def _outlined(self, found: Found) -> None:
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
        if not self._wanted(found) or found.tried >= cfg.max_objects:
            return
        covered = np.zeros(self.view.objects.shape, dtype=bool)
        for region in found.objects:
            covered |= region.mask
        for part in uncovered_parts(self.view, covered, cfg):
            if not self._wanted(found) or found.tried >= cfg.max_objects:
                break
            self._outlined_object(part, found)

    def _outlined_object(self, cells: np.ndarray, found: Found, *, part: bool = False) -> None:
        """Steps 2 to 4 for some of the view's object cells, their outline the contour
        (into ``found`` unless a fragment); without a valid grasp, then for its parts
        (:meth:`_split`), unless it is one already (``part``)."""
        with self.clock.step("region"):
            mask = largest_part(smooth(cells, radius_px=self.config.smooth_px, keep_thin=True))
        if not mask.any():
            return
        with self.clock.step("contour"):
            outline = cv2.findContours(mask.view(np.uint8), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_NONE)[0]
            loop_px = max(outline, key=len).reshape(-1, 2).astype(np.int64)
        top = float(np.nanmax(self.view.height_m[mask]))
        judged = self._judge(mask, loop_px, VIRTUAL_HEIGHT_M - top)
        if judged is None:
            # A pile running on past the image's border: what of it lies in view whole.
            if not part and cut_off(self.view, mask):
                self._split(mask, found)
            return
        self._add(found, judged[0], part=part)
        if not part and judged[0].best is None:
            self._split(judged[0].mask, found)

    def _split(self, mask: np.ndarray, found: Found) -> None:
        """A region without a valid grasp (or cut off by the view), cut at its steps
        (``split_failed_step_m``), folds and necks (``split_fold_deg``, ``split_neck_m``;
        :mod:`skelgrasp.steps.surfaces`): its parts as objects of their own (into ``found``),
        highest first, while more grasps are wanted. The parts do not count against
        ``max_objects``: a pile's parts must not use up the objects that the next walks
        would find."""
        cfg, view = self.config, self.view
        if cfg.split_failed_step_m <= 0 or self.comparing:
            return
        with self.clock.step("region"):
            # A step the frame's noise could make cuts nothing (the view's object height
            # follows that noise).
            if self.surfaces is None:
                self.surfaces = surface_labels(
                    view.objects, view.height_m, resolution_m=view.resolution_m,
                    step_m=max(cfg.split_failed_step_m, view.object_height_m),
                    fold_rad=math.radians(cfg.split_fold_deg), neck_m=cfg.split_neck_m)
            parts = [part for part in parts_of(self.surfaces, mask, view.height_m)
                     if holdable_cells(part, view.resolution_m, cfg)]
        # Cut into one object and fragments: the same object, already judged.
        if len(parts) < 2:
            return
        for cells in parts:
            if not self._wanted(found):
                break
            self._outlined_object(cells, found, part=True)
