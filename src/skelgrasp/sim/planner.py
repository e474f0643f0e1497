"""The grasp planner as the simulator sees it: a plain callable from an RGB-D frame to a pose.

Any callable with the :data:`Planner` signature plugs into the benchmark: the three built-in
strategies through :class:`DetectorPlanner`, or a peer detector. A planner used with several
worker processes must be picklable (a module-level function or a class instance).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from skelgrasp.strategies import STRATEGIES as DETECTOR_STRATEGIES
from skelgrasp.types import WSG50, CameraIntrinsics, Detection, GraspPose, GripperSpec

Planner = Callable[[np.ndarray, np.ndarray | None, CameraIntrinsics], GraspPose | None]
"""``planner(depth_m, rgb, intrinsics) -> GraspPose | None``: depth ``H x W`` float metres
(0 or NaN = missing), rgb ``H x W x 3`` uint8 or None; the pose is in the camera frame."""

STRATEGIES = tuple(DETECTOR_STRATEGIES)
"""The built-in strategies' names, as the detector registers them."""


class DetectorPlanner:
    """A :data:`Planner` backed by :class:`skelgrasp.GraspDetector` with one strategy.

    The detector is built on the first call (for the intrinsics it is given) and kept;
    :attr:`last_detection` holds the last result, for overlays and failure analysis.
    """

    def __init__(self, strategy: str, gripper: GripperSpec = WSG50,
                 preset: str = "default") -> None:
        self.strategy = strategy
        self.gripper = gripper
        self.preset = preset
        self._detector = None
        self._camera: CameraIntrinsics | None = None
        self.last_detection: Detection | None = None

    def __call__(
        self, depth: np.ndarray, rgb: np.ndarray | None, camera: CameraIntrinsics
    ) -> GraspPose | None:
        if self._detector is None or camera != self._camera:
            from skelgrasp import GraspDetector
            from skelgrasp.config import preset_config

            self._detector = GraspDetector(camera, gripper=self.gripper,
                                           config=preset_config(self.preset),
                                           strategy=self.strategy)
            self._camera = camera
        self.last_detection = self._detector.detect(depth, rgb)
        grasp = self.last_detection.grasp
        return None if grasp is None else grasp.pose

    def __getstate__(self) -> dict:
        # The detector is rebuilt in each worker; only the recipe travels.
        return {"strategy": self.strategy, "gripper": self.gripper, "preset": self.preset}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["strategy"], state["gripper"], state["preset"])


def make_planner(strategy: str, gripper: GripperSpec = WSG50) -> Planner:
    """The planner of a built-in strategy name (one of :data:`STRATEGIES`), optionally with a
    detector preset after an ``@`` (``skeleton@paper``: :data:`skelgrasp.config.PRESETS`)."""
    from skelgrasp.config import PRESETS

    name, _, preset = strategy.partition("@")
    if name not in STRATEGIES:
        raise ValueError(f"unknown strategy {name!r}; choose from {', '.join(STRATEGIES)}")
    preset = preset or "default"
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r} in {strategy!r}; choose from "
                         f"{', '.join(PRESETS)}")
    return DetectorPlanner(name, gripper, preset)
