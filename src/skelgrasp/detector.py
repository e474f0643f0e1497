"""GraspDetector: composes the four steps of the paper into one call per frame."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager

import cv2
import numpy as np

from skelgrasp.cloud import check_depth, metres_to_pixels, organised_cloud
from skelgrasp.config import DetectorConfig
from skelgrasp.errors import InputError
from skelgrasp.steps.boundary import boundary_points
from skelgrasp.steps.contour import closed_contour, link_neighbours
from skelgrasp.steps.pose import grasp_pose
from skelgrasp.steps.rectangles import rectangle_size_px
from skelgrasp.steps.region import object_region
from skelgrasp.steps.selection import (
    VERDICTS,
    judge_rectangles,
    object_zone,
    rank_by_distance,
)
from skelgrasp.steps.skeleton import centroid, skeleton
from skelgrasp.strategies import get_strategy
from skelgrasp.types import (
    WSG50,
    CameraIntrinsics,
    Candidate,
    Detection,
    Grasp,
    GraspRect,
    GripperSpec,
    ObjectRegion,
)

STEPS = ("cloud", "boundary", "contour", "region", "skeleton", "rectangles", "selection")
"""The names of the timed steps in :attr:`Detection.timings_ms` (plus ``"total"``)."""


class _Clock:
    """Accumulates wall time per step; steps repeat once per object."""

    def __init__(self) -> None:
        self.ms = dict.fromkeys(STEPS, 0.0)
        self.start = time.perf_counter()

    @contextmanager
    def step(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        yield
        self.ms[name] += (time.perf_counter() - t0) * 1e3

    def finish(self) -> dict[str, float]:
        return {**self.ms, "total": (time.perf_counter() - self.start) * 1e3}


class GraspDetector:
    """Top-down two-finger grasps from one depth frame, by the paper's four steps.

    ``camera`` gives the intrinsics of the depth image, ``gripper`` the rectangle's metric
    size, ``strategy`` where candidates go (``skeleton``, the paper's method, or the
    baselines ``centroid`` and ``major_axis``).

    Beyond the paper's one object per call: when the highest object has no valid grasp,
    its boundary points are removed and the walk starts again from the lowest remaining
    z, for up to ``config.max_objects`` objects; the first object with a valid grasp
    gives the chosen grasp and ends the search.
    """

    def __init__(self, camera: CameraIntrinsics, gripper: GripperSpec = WSG50,
                 config: DetectorConfig | None = None, strategy: str = "skeleton") -> None:
        if not isinstance(camera, CameraIntrinsics):
            raise InputError("camera must be a CameraIntrinsics (no intrinsics given)")
        self.camera = camera
        self.gripper = gripper
        self.config = config or DetectorConfig()
        self.strategy_name = strategy
        self.strategy = get_strategy(strategy)
        self.focal_px = 0.5 * (camera.fx + camera.fy)

    def detect(self, depth: np.ndarray, rgb: np.ndarray | None = None) -> Detection:
        """Find the grasp in one frame. ``depth`` is ``H x W`` metres (0 or NaN = missing).

        ``rgb`` is accepted for interface symmetry with RGB-D pipelines; the method uses
        depth only. Unusable depth raises :class:`~skelgrasp.errors.InputError`; a frame
        with nothing graspable returns a :class:`Detection` whose ``grasp`` is ``None``.
        """
        if rgb is not None and np.asarray(rgb).shape[:2] != self.camera.shape:
            raise InputError(f"rgb is {np.asarray(rgb).shape[:2]} but depth is "
                             f"{self.camera.shape}")
        clock = _Clock()
        cfg = self.config
        depth = check_depth(depth, self.camera)
        with clock.step("cloud"):
            points, pixels = organised_cloud(depth, self.camera, cfg.stride_px)
        with clock.step("boundary"):
            _, is_boundary = boundary_points(
                points, pixels, self.camera.shape, self.focal_px, cfg.stride_px,
                cfg.radius_m, cfg.threshold, cfg.min_neighbors,
                cfg.neighbour_search)
        boundary_xyz = points[is_boundary]
        boundary_px = pixels[is_boundary]
        if len(boundary_xyz) == 0:
            return Detection(self.strategy_name, None, "no boundary points", (), boundary_px,
                             clock.finish())
        with clock.step("contour"):
            neighbours = link_neighbours(boundary_xyz, cfg.link_radius_m)
        available = np.ones(len(boundary_xyz), dtype=bool)
        objects: list[ObjectRegion] = []
        grasp: Grasp | None = None
        while len(objects) < cfg.max_objects and available.any() and grasp is None:
            with clock.step("contour"):
                loop, visited = closed_contour(
                    boundary_xyz, neighbours, available, cfg.link_radius_m,
                    cfg.min_loop_points, cfg.min_loop_extent_m, cfg.min_loop_width_m,
                    cfg.min_start_links)
                available &= ~visited
            if loop is None:
                continue
            found = self._object(depth, boundary_xyz[loop], boundary_px[loop], clock)
            if found is None:
                continue
            region, zone = found
            # The object's other band rows would start the next walk on the same object.
            available &= ~zone[boundary_px[:, 1], boundary_px[:, 0]]
            objects.append(region)
            if region.best is not None:
                grasp = self._grasp(region, len(objects) - 1, depth)
        if grasp is not None:
            reason = "grasp found"
        elif objects:
            reason = f"no valid grasp on {len(objects)} object(s)"
        else:
            reason = "no closed contour"
        return Detection(self.strategy_name, grasp, reason, tuple(objects), boundary_px,
                         clock.finish())


    def _object(self, depth: np.ndarray, loop_xyz: np.ndarray, loop_px: np.ndarray,
                clock: _Clock) -> tuple[ObjectRegion, np.ndarray] | None:
        """Steps 1c to 4 for one closed contour: the region and its zone, or None if empty."""
        cfg = self.config
        loop_depth = float(loop_xyz[:, 2].max())
        with clock.step("region"):
            full_mask = object_region(loop_px, depth, loop_depth, cfg.fill, cfg.hole_depth_m,
                                      cfg.smooth_px, cfg.grow_step_m, cfg.grow_depth_m,
                                      cfg.region_reach_px)
            window = self._window(full_mask, depth)
        if window is None:
            return None
        # Steps 2 to 4 see only the window: same results, a fraction of the pixels.
        mask, z = full_mask[window], depth[window]
        offset = np.array([window[1].start, window[0].start], dtype=float)
        with clock.step("skeleton"):
            centre = centroid(mask)
            skel = skeleton(mask)
            object_depth = median_depth(z, mask, loop_depth)
        with clock.step("rectangles"):
            centres, angles = self.strategy(mask, skel, centre, cfg)
            lengths, widths = self._sizes(centres, z, object_depth)
        with clock.step("selection"):
            margin = metres_to_pixels(cfg.mask_margin_m, object_depth, self.camera)
            zone = object_zone(mask, math.ceil(margin))
            judgement = judge_rectangles(centres, angles, lengths, widths, mask, zone, z,
                                         cfg.depth_threshold_m, cfg.min_finger_valid,
                                         cfg.sample_step_px)
            centres = centres + offset
            centre = (centre[0] + offset[0], centre[1] + offset[1])
            order = rank_by_distance(centres, angles, centre)
            candidates = tuple(
                Candidate(
                    rect=GraspRect(center_px=(float(centres[i, 0]), float(centres[i, 1])),
                                   angle_rad=float(angles[i]), length_px=float(lengths[i]),
                                   width_px=float(widths[i])),
                    verdict=VERDICTS[int(judgement.verdict[i])],
                    reference_depth_m=float(judgement.reference_depth_m[i]),
                    object_width_px=float(judgement.object_width_px[i]))
                for i in order)
            best = next((k for k, c in enumerate(candidates) if c.valid), None)
        full_skeleton = np.zeros_like(full_mask)
        full_skeleton[window] = skel
        full_zone = np.zeros_like(full_mask)
        full_zone[window] = zone
        region = ObjectRegion(loop_px=loop_px, mask=full_mask, centroid_px=centre,
                              skeleton=full_skeleton, candidates=candidates, best=best)
        return region, full_zone

    def _window(self, mask: np.ndarray, depth: np.ndarray) -> tuple[slice, slice] | None:
        """The mask's bounding box grown by a rectangle's length, or None for an empty mask.

        A rectangle centred on the object reaches less than its length beyond the box, so
        inside the image the window holds every sample of step 4; where the window meets
        the image border, so do the rectangles, and ``out_of_image`` stays exact.
        """
        x, y, w, h = cv2.boundingRect(mask.view(np.uint8))
        if w == 0:
            return None
        if self.config.rect_size == "fixed":
            reach = self.config.fixed_length_px
        else:
            box = depth[y:y + h, x:x + w][mask[y:y + h, x:x + w]]
            box = box[np.isfinite(box) & (box > 0)]
            nearest = float(box.min()) if box.size else float(np.nanmin(
                np.where(depth > 0, depth, np.nan)))
            reach = rectangle_size_px(self.gripper.max_opening_m, 0.0, nearest,
                                      self.focal_px)[0]
        pad = math.ceil(float(reach)) + 2
        height, width = mask.shape
        return (slice(max(y - pad, 0), min(y + h + pad, height)),
                slice(max(x - pad, 0), min(x + w + pad, width)))

    def _sizes(self, centres: np.ndarray, depth: np.ndarray, object_depth_m: float
               ) -> tuple[np.ndarray, np.ndarray]:
        """Rectangle length and breadth (pixels) for each centre (step 3)."""
        cfg = self.config
        if cfg.rect_size == "fixed":
            n = len(centres)
            return np.full(n, cfg.fixed_length_px), np.full(n, cfg.fixed_width_px)
        z = depth_at(depth, centres)
        # Where the centre has no depth, the object's median depth stands in.
        z = np.where(np.isfinite(z), z, object_depth_m)
        return rectangle_size_px(self.gripper.max_opening_m, self.gripper.finger_thickness_m,
                                 z, self.focal_px)

    def _grasp(self, region: ObjectRegion, index: int, depth: np.ndarray) -> Grasp:
        chosen = region.candidates[region.best]
        z = float(depth_at(depth, np.asarray([chosen.rect.center_px]))[0])
        surface = z if math.isfinite(z) else chosen.reference_depth_m
        pose = grasp_pose(chosen.rect, surface, self.camera, self.gripper.max_opening_m,
                          chosen.object_width_px)
        return Grasp(rect=chosen.rect, pose=pose, object_index=index)


def depth_at(depth: np.ndarray, centres_px: np.ndarray) -> np.ndarray:
    """Depth (metres) at the nearest pixel of each ``(x, y)`` centre; NaN where missing."""
    xi = np.clip(np.rint(centres_px[:, 0]).astype(int), 0, depth.shape[1] - 1)
    yi = np.clip(np.rint(centres_px[:, 1]).astype(int), 0, depth.shape[0] - 1)
    z = depth[yi, xi].astype(float)
    return np.where(np.isfinite(z) & (z > 0), z, np.nan)


def median_depth(depth: np.ndarray, mask: np.ndarray, fallback_m: float) -> float:
    """Median valid depth inside the mask (metres), or ``fallback_m`` when it has none."""
    x, y, w, h = cv2.boundingRect(mask.astype(np.uint8))
    values = depth[y:y + h, x:x + w][mask[y:y + h, x:x + w]]
    values = values[np.isfinite(values) & (values > 0)]
    return float(np.median(values)) if values.size else fallback_m
