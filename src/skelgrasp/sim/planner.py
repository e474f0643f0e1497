"""The grasp planner as the simulator sees it: a plain callable from an RGB-D frame to a pose.

Any callable with the :data:`Planner` signature plugs into the benchmark: the built-in
strategies through :class:`DetectorPlanner`, or a peer detector. A planner that also has
``from_truth(frame, camera)`` (:class:`TruthPlanner`) is given the simulator's whole frame
instead, ground truth included: the ``oracle`` (:class:`OraclePlanner`). A planner used with
several worker processes must be picklable (a module-level function or a class instance).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
from scipy import ndimage

from skelgrasp.config import DetectorConfig
from skelgrasp.strategies import STRATEGIES as DETECTOR_STRATEGIES
from skelgrasp.types import WSG50, CameraIntrinsics, Detection, GraspPose, GripperSpec

if TYPE_CHECKING:
    from skelgrasp.sim.camera import Frame

Planner = Callable[[np.ndarray, np.ndarray | None, CameraIntrinsics], GraspPose | None]
"""``planner(depth_m, rgb, intrinsics) -> GraspPose | None``: depth ``H x W`` float metres
(0 or NaN = missing), rgb ``H x W x 3`` uint8 or None; the pose is in the camera frame."""

ORACLE = "oracle"
"""The ``skeleton`` selection on the simulator's true segmentation and noise-free depth."""

STRATEGIES = (*DETECTOR_STRATEGIES, ORACLE)
"""The built-in strategies' names: the detector's, and the :data:`ORACLE`."""


@runtime_checkable
class TruthPlanner(Protocol):
    """A planner that sees the simulator's frame with its ground truth."""

    def from_truth(self, frame: Frame, camera: CameraIntrinsics) -> GraspPose | None:
        """The grasp on ``frame``, camera frame (metres), seen with its truth; or None."""


class DetectorPlanner:
    """A :data:`Planner` backed by :class:`skelgrasp.GraspDetector` with one strategy.

    ``config`` is the detector's configuration (default: the ``preset``'s). The detector is
    built on the first call (for the intrinsics it is given) and kept; :attr:`last_detection`
    holds the last result, for overlays and failure analysis.

    Parameters
    ----------
    strategy : str
        The detector's strategy (``skeleton``, ``centroid``, ``major_axis``).
    gripper : GripperSpec
        The gripper (metres, newtons).
    preset : str
        The detector preset (:data:`skelgrasp.config.PRESETS`).
    config : DetectorConfig, optional
        The detector's configuration; None: the preset's.
    """

    def __init__(self, strategy: str, gripper: GripperSpec = WSG50,
                 preset: str = "default", config: DetectorConfig | None = None) -> None:
        from skelgrasp.config import preset_config

        self.strategy = strategy
        self.gripper = gripper
        self.preset = preset
        self.config = config if config is not None else preset_config(preset)
        self._detector = None
        self._camera: CameraIntrinsics | None = None
        self.last_detection: Detection | None = None

    def _detect(self, depth: np.ndarray, rgb: np.ndarray | None, camera: CameraIntrinsics,
                object_mask: np.ndarray | None = None) -> GraspPose | None:
        if self._detector is None or camera != self._camera:
            from skelgrasp import GraspDetector

            self._detector = GraspDetector(camera, gripper=self.gripper, config=self.config,
                                           strategy=self.strategy)
            self._camera = camera
        self.last_detection = self._detector.detect(depth, rgb, object_mask=object_mask)
        grasp = self.last_detection.grasp
        return None if grasp is None else grasp.pose

    def __call__(
        self, depth: np.ndarray, rgb: np.ndarray | None, camera: CameraIntrinsics
    ) -> GraspPose | None:
        return self._detect(depth, rgb, camera)

    def __getstate__(self) -> dict:
        # The detector is rebuilt in each worker; only the recipe travels.
        return {"strategy": self.strategy, "gripper": self.gripper, "preset": self.preset,
                "config": self.config}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["strategy"], state["gripper"], state["preset"], state["config"])


class OraclePlanner(DetectorPlanner):
    """The ``skeleton`` selection where perception is perfect: on the noise-free depth, with
    the view's object cells taken from the true segmentation (``object_mask`` of
    :meth:`skelgrasp.GraspDetector.detect`). What it misses is physics and selection; what
    ``skeleton`` misses beyond it is perception.

    Touching objects are told apart as the segmentation does: the pixels where two objects
    meet are left out of the mask, so the view's cells of each are separate parts. An object
    the image border cuts is left out, as the detector leaves out what enters from the
    border (:mod:`skelgrasp.view`): its unseen part beyond the border is not known.

    Parameters
    ----------
    gripper : GripperSpec
        The gripper (metres, newtons).
    preset : str
        The detector preset (:data:`skelgrasp.config.PRESETS`).
    config : DetectorConfig, optional
        The detector's configuration; None: the preset's.
    """

    def __init__(self, gripper: GripperSpec = WSG50, preset: str = "default",
                 config: DetectorConfig | None = None) -> None:
        super().__init__("skeleton", gripper, preset, config)

    def from_truth(self, frame: Frame, camera: CameraIntrinsics) -> GraspPose | None:
        """The detector's grasp on the noise-free depth and the separated true objects."""
        return self._detect(frame.clean_depth_m, frame.rgb, camera,
                            object_mask=separated_objects(frame.segmentation))

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["gripper"], state["preset"], state["config"])


def separated_objects(segmentation: np.ndarray) -> np.ndarray:
    """``H x W`` bool: pixels of an object (label >= 0) that the image border does not cut,
    none of whose 8 neighbours belongs to another object.

    Returns
    -------
    (H, W) bool array
    """
    seg = np.asarray(segmentation)
    border = np.concatenate([seg[0], seg[-1], seg[:, 0], seg[:, -1]])
    objects = (seg >= 0) & ~np.isin(seg, border[border >= 0])
    highest = ndimage.maximum_filter(seg, size=3, mode="nearest")
    lowest = ndimage.minimum_filter(np.where(seg >= 0, seg, np.iinfo(seg.dtype).max), size=3,
                                    mode="nearest")
    return objects & (highest <= seg) & (lowest >= seg)


def make_planner(strategy: str, gripper: GripperSpec = WSG50,
                 config: DetectorConfig | None = None) -> Planner:
    """The planner of a built-in strategy name (one of :data:`STRATEGIES`), optionally with a
    detector preset after an ``@`` (``skeleton@paper``: :data:`skelgrasp.config.PRESETS`).

    ``config`` is the detector's configuration (default: the preset's); the caller makes it
    from the preset.

    Parameters
    ----------
    strategy : str
        ``NAME`` or ``NAME@PRESET``.
    gripper : GripperSpec
        The gripper (metres, newtons).
    config : DetectorConfig, optional
        The detector's configuration; None: the preset's.

    Returns
    -------
    Planner
        A :class:`DetectorPlanner`, or the :class:`OraclePlanner` for :data:`ORACLE`; an
        unknown name or preset is a :class:`ValueError`.
    """
    from skelgrasp.config import PRESETS

    name, _, preset = strategy.partition("@")
    if name not in STRATEGIES:
        raise ValueError(f"unknown strategy {name!r}; choose from {', '.join(STRATEGIES)}")
    preset = preset or "default"
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r} in {strategy!r}; choose from "
                         f"{', '.join(PRESETS)}")
    if name == ORACLE:
        return OraclePlanner(gripper, preset, config)
    return DetectorPlanner(name, gripper, preset, config)
