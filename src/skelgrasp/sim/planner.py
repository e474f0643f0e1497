"""The grasp planner as the simulator sees it: a plain callable from an RGB-D frame to a pose.

Any callable with the :data:`Planner` signature plugs into the benchmark: the built-in
strategies through :class:`DetectorPlanner`, or a peer detector. A planner that also has
``from_truth(frame, camera)`` (:class:`TruthPlanner`) is given the simulator's whole frame
instead, ground truth included: the ``oracle`` (:class:`OraclePlanner`). A planner with
``plan(frame, camera, failed)`` (:class:`RetryingPlanner`, the built-in ones) is also told
the grasps that failed earlier in the round, so that it does not plan them again: after a
collision or a close on nothing the scene is mostly as it was, and the same frame gives the
same grasp. A planner used with several worker processes must be picklable (a module-level
function or a class instance).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
from scipy import ndimage

from skelgrasp.config import DetectorConfig
from skelgrasp.strategies import STRATEGIES as DETECTOR_STRATEGIES
from skelgrasp.types import WSG50, CameraIntrinsics, Detection, GraspPose, GripperSpec

if TYPE_CHECKING:
    from skelgrasp import GraspDetector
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


@runtime_checkable
class RetryingPlanner(Protocol):
    """A planner told the grasps that failed earlier in the round."""

    def plan(self, frame: Frame, camera: CameraIntrinsics, failed: Sequence[GraspPose]
             ) -> GraspPose | None:
        """The grasp on ``frame`` (camera frame, metres), other than those that ``failed``
        (camera frame) where the frame has another; or None.

        Parameters
        ----------
        frame : Frame
            The simulator's frame.
        camera : CameraIntrinsics
            Its camera.
        failed : sequence of GraspPose
            The grasps that failed earlier in the round, camera frame.

        Returns
        -------
        GraspPose or None
            The grasp, camera frame (metres); None for none.
        """


RETRY_TOP_K = 5
"""How many grasps a :class:`DetectorPlanner` ranks once a grasp has failed in the round
(the detector's ``top_k``: the best on each object first)."""

SAME_GRASP_M = 0.02
"""Two grasps whose centres lie closer than this (metres)..."""
SAME_GRASP_RAD = math.radians(20.0)
"""...and whose closing axes differ by less than this (radians) are the same grasp."""


def same_grasp(a: GraspPose, b: GraspPose) -> bool:
    """Whether ``a`` and ``b`` (one frame) are the same grasp: centres within
    :data:`SAME_GRASP_M`, closing axes within :data:`SAME_GRASP_RAD` (either way round: the
    jaws are symmetric).

    Returns
    -------
    bool
        Whether both hold.
    """
    apart = math.dist(a.position_m, b.position_m)
    cos = abs(float(a.rotation[:, 0] @ b.rotation[:, 0]))
    return apart < SAME_GRASP_M and cos > math.cos(SAME_GRASP_RAD)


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
        self._detectors: dict[bool, GraspDetector] = {}
        self._camera: CameraIntrinsics | None = None
        self.last_detection: Detection | None = None

    def _detect(self, depth: np.ndarray, rgb: np.ndarray | None, camera: CameraIntrinsics,
                object_mask: np.ndarray | None = None, failed: Sequence[GraspPose] = ()
                ) -> GraspPose | None:
        """The best grasp that is not one of those that ``failed``, among the detector's
        ``top_k`` (:data:`RETRY_TOP_K` once one has failed); the best if all of them are."""
        retrying = bool(failed)
        if camera != self._camera:
            self._detectors.clear()
            self._camera = camera
        if retrying not in self._detectors:
            from skelgrasp import GraspDetector

            config = (self.config.replace(top_k=max(self.config.top_k, RETRY_TOP_K))
                      if retrying else self.config)
            self._detectors[retrying] = GraspDetector(camera, gripper=self.gripper,
                                                      config=config, strategy=self.strategy)
        self.last_detection = self._detectors[retrying].detect(depth, rgb,
                                                               object_mask=object_mask)
        best = self.last_detection.grasp
        if best is None:
            return None
        fresh = (g.pose for g in self.last_detection.grasps
                 if not any(same_grasp(g.pose, f) for f in failed))
        return next(fresh, best.pose)

    def __call__(
        self, depth: np.ndarray, rgb: np.ndarray | None, camera: CameraIntrinsics
    ) -> GraspPose | None:
        return self._detect(depth, rgb, camera)

    def plan(self, frame: Frame, camera: CameraIntrinsics, failed: Sequence[GraspPose]
             ) -> GraspPose | None:
        """The grasp on the frame's noisy depth, other than those that ``failed`` where the
        detector finds another: the parameters and the result of
        :meth:`RetryingPlanner.plan`."""
        return self._detect(frame.depth_m, frame.rgb, camera, failed=failed)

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
        return self.plan(frame, camera, ())

    def plan(self, frame: Frame, camera: CameraIntrinsics, failed: Sequence[GraspPose]
             ) -> GraspPose | None:
        """:meth:`from_truth` (the noise-free depth and the segmentation), other than the
        grasps that ``failed`` where it finds another: the parameters and the result of
        :meth:`RetryingPlanner.plan`."""
        return self._detect(frame.clean_depth_m, frame.rgb, camera,
                            object_mask=separated_objects(frame.segmentation), failed=failed)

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
