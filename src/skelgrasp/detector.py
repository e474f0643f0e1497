"""GraspDetector: composes the stages into one call per frame: the view (or the camera's
image), the search of :mod:`skelgrasp.search` over the paper's steps and the jaw fit, and
the grasps mapped back to the camera."""

from __future__ import annotations

import math

import numpy as np

from skelgrasp.budget import Budget
from skelgrasp.clock import Clock
from skelgrasp.cloud import check_depth
from skelgrasp.config import DetectorConfig
from skelgrasp.errors import InputError
from skelgrasp.grasps import to_camera
from skelgrasp.search import Search, ViewSearch
from skelgrasp.strategies import get_strategy
from skelgrasp.types import (
    WSG50,
    CameraIntrinsics,
    Detection,
    GripperSpec,
    SupportPlane,
)
from skelgrasp.view.builder import NoView, ViewParams, view_builder
from skelgrasp.view.workspace import Workspace


def shadow_passes(shadows: str) -> tuple[bool, ...]:
    """How the view's shadows are filled, pass by pass, until a pass finds a grasp or no
    object: ``True`` as what could hide in them, ``False`` as the support around them
    (``config.shadows``: ``"auto"`` both in turn, else ``"hidden"`` or ``"support"``).

    Returns
    -------
    tuple of bool
        One or two passes, in order.
    """
    return (True, False) if shadows == "auto" else (shadows == "hidden",)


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
    cut at its steps, and its parts are tried too (``config.split_failed_step_m``;
    :mod:`skelgrasp.search`).

    Parameters
    ----------
    camera : CameraIntrinsics
        The depth image's intrinsics (pixels; the image's size).
    gripper : GripperSpec
        The gripper's sizes (metres) and force.
    config : DetectorConfig, optional
        The detector's parameters; None: the defaults.
    strategy : {"skeleton", "centroid", "major_axis"}
        Where the rectangles go (:mod:`skelgrasp.strategies`).
    workspace : Workspace, optional
        Where objects may be (:mod:`skelgrasp.view.workspace`); None: the support's area.
    support : SupportPlane, optional
        The calibrated support plane, camera frame (metres); None: fitted to every frame.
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

        Parameters
        ----------
        depth : (H, W) float array, metres
            The depth image, the camera's size; 0 or NaN where unknown.
        rgb : (H, W, 3) uint8 array, optional
            Accepted and checked for size, not used.
        object_mask : (H, W) bool array, optional
            The objects' camera pixels, where known.

        Returns
        -------
        Detection
            The best grasp (or None) and the ``top_k`` best, the reason, the objects tried, the
            boundary points (pixels), the step timings (milliseconds) and the view.
        """
        if rgb is not None and np.asarray(rgb).shape[:2] != self.camera.shape:
            raise InputError(f"rgb is {np.asarray(rgb).shape[:2]} but depth is "
                             f"{self.camera.shape}")
        clock = Clock()
        cfg = self.config
        depth = check_depth(depth, self.camera)
        if min(depth.shape) < cfg.min_image_side_px:
            raise InputError(f"depth is {depth.shape[1]} x {depth.shape[0]} pixels, too small "
                             f"to hold an object: at least {cfg.min_image_side_px} x "
                             f"{cfg.min_image_side_px} (a closed contour of min_loop_points "
                             f"samples, stride_px apart)")
        if cfg.view == "camera":
            found = Search(depth, self.camera, config=cfg, gripper=self.gripper,
                           strategy=self.strategy, clock=clock).run()
            return Detection(self.strategy.name, found.grasps[0] if found.grasps else None,
                             found.reason, found.objects, found.boundary_px, clock.finish(),
                             grasps=tuple(found.grasps))
        return self._in_view(depth, object_mask, clock)

    def _in_view(self, depth: np.ndarray, object_mask: np.ndarray | None, clock: Clock
                 ) -> Detection:
        """:meth:`detect` on the support's top-down view: the view, its shadow passes
        (:func:`shadow_passes`) and the grasps in the camera."""
        cfg = self.config
        try:
            with clock.step("view"):
                unfilled = view_builder(
                    depth, self.camera,
                    ViewParams.from_config(cfg, margin_m=self.gripper.max_opening_m + cfg.radius_m,
                                           reach_m=self._reach_m()),
                    support=self.support, workspace=self.workspace, object_mask=object_mask)
        except NoView as none:
            return Detection(self.strategy.name, None, none.reason, (),
                             np.zeros((0, 2), dtype=int), clock.finish())
        budget = Budget(cfg.max_judged)
        for hide in shadow_passes(cfg.shadows):
            with clock.step("view"):
                view = unfilled.filled(hide)
            found = ViewSearch(view, config=cfg, gripper=self.gripper, strategy=self.strategy,
                               clock=clock, budget=budget).run()
            if found.grasps or not found.objects or budget.spent:
                break
        reason = found.reason
        if found.grasps and not hide:
            reason = "grasp found, a finger in a shadow"
        grasps = [to_camera(g, view, self.camera) for g in found.grasps]
        return Detection(self.strategy.name, grasps[0] if grasps else None, reason,
                         found.objects, found.boundary_px, clock.finish(),
                         grasps=tuple(grasps), view=view)

    def _reach_m(self) -> float:
        """How far from its centre (on the object) a rectangle's checks look: the palm's
        half diagonal, or the pads' outer faces if they reach farther."""
        g = self.gripper
        return max(math.hypot(0.5 * g.palm_length_m, 0.5 * g.palm_width_m),
                   math.hypot(0.5 * g.max_opening_m + g.pad_thickness_m,
                              0.5 * g.finger_thickness_m))
