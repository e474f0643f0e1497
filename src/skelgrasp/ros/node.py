"""``skelgrasp ros``: the ROS 1 node (rospy) that answers every depth frame with its grasps.

Names (all remappable, ``name:=/other``; private ones under the node's name, ``skelgrasp``):

* subscribes ``depth/image_raw`` (``sensor_msgs/Image``, ``16UC1`` millimetres or ``32FC1``
  metres), ``depth/camera_info`` (``sensor_msgs/CameraInfo``, matched to the image by
  stamp), ``rgb/image_raw`` (optional colour, for the overlay);
* publishes ``~grasps`` (``skelgrasp_msgs/GraspArray``, the depth image's header),
  ``~grasp`` (``geometry_msgs/PoseStamped``, the best grasp; in the base frame with a
  camera pose), ``~markers`` (``visualization_msgs/MarkerArray``, the fingers) and
  ``~overlay`` (``sensor_msgs/Image``, ``rgb8``, drawn only while someone subscribes);
* serves ``~detect`` (``std_srvs/Trigger``): detects on the latest frame again; ``message``
  is the frame's JSON line, ``success`` whether it has a grasp.

Parameters: ``~config`` (a TOML file as for ``--config``), ``~preset``, ``~strategy``,
``~camera_pose`` (a file as for ``--camera-pose``), ``~base_frame_id`` (overrides the
file's), ``~queue_size`` (per subscription, default 2), every
:class:`~skelgrasp.config.DetectorConfig` field by its name (``~radius_m``, ...) and every
:class:`~skelgrasp.types.GripperSpec` field under ``~gripper/`` (``~gripper/max_opening_m``),
which win over the command line's and the file's. A bad message (wrong encoding, a size that
disagrees with its ``CameraInfo``, no valid depth, ...) gets one warning line and the node
goes on; so does anything else that goes wrong in a callback (a publisher closed under it,
a failed detection), and a frame caught by a shutdown is one information line: nothing a
callback does reaches rospy, whose handler would log a traceback. With ``--view`` the node
also serves the live view for Foxglove (:mod:`skelgrasp.outputs.liveview`), every frame in its depth
image's frame and stamp.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import sys
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from skelgrasp.config import DetectorConfig
from skelgrasp.detector import GraspDetector
from skelgrasp.errors import InputError
from skelgrasp.io import Frame
from skelgrasp.outputs.records import detection_record
from skelgrasp.robot_frame import CameraPose
from skelgrasp.ros import outputs
from skelgrasp.sensors.messages import frame_from_messages, stamp_ns, stamp_text
from skelgrasp.types import CameraIntrinsics, GripperSpec, SupportPlane
from skelgrasp.view.workspace import Workspace

if TYPE_CHECKING:
    from skelgrasp.outputs.liveview import LiveView

ROS_HINT = ("the ROS node needs Debian's ROS 1 (apt-get install python3-rospy python3-rosmaster "
            "rosout python3-sensor-msgs python3-std-srvs python3-geometry-msgs "
            "python3-visualization-msgs) and, in a virtual environment, a .pth file naming "
            "/usr/lib/python3/dist-packages")
MATCH_WINDOW = 32
"""Messages kept per topic while waiting for their partner with the same stamp."""
MAX_CAMERAS = 8
"""Detectors kept, one per camera intrinsics seen, the least recently used dropped first."""


def one_line(err: BaseException) -> str:
    """An error as one log line, newlines folded (a library's message may span lines).

    Parameters
    ----------
    err : BaseException
        The error to log.

    Returns
    -------
    str
        An :class:`InputError`'s text, anything else's type and text.
    """
    text = " ".join(str(err).split())
    return text if isinstance(err, InputError) else f"{type(err).__name__}: {text}"


def import_rospy() -> Any:
    """rospy, or an :class:`InputError` that says how to install it."""
    try:
        import rospy
    except ImportError as err:
        raise InputError(f"{ROS_HINT}: {err}") from None
    return rospy


@dataclass
class NodeSettings:
    """What the node detects with (from the command line, then its ROS parameters)."""

    config: DetectorConfig
    gripper: GripperSpec
    strategy: str = "skeleton"
    workspace: Workspace | None = None
    support: SupportPlane | None = None
    camera_pose: CameraPose | None = None
    queue_size: int = 2
    view_port: int | None = None
    """Serve the live view (:mod:`skelgrasp.outputs.liveview`) on this loopback port; None: none."""


def _guarded(callback: Callable[[GraspNode, Any], None]) -> Callable[[GraspNode, Any], None]:
    """``callback`` that never raises into rospy (its handler logs a traceback): whatever
    the known paths below do not catch is one line too, and the node goes on."""

    @functools.wraps(callback)
    def call(self: GraspNode, msg: Any) -> None:
        try:
            callback(self, msg)
        except Exception as err:  # noqa: BLE001 - one line, never rospy's traceback
            self._failed(f"the {callback.__name__.removeprefix('_on_')} callback", err)

    return call


class GraspNode:
    """The node's subscriptions, publications and service (rospy must be initialised).

    Everything the callbacks use is built before the first subscription: rospy calls a
    callback on its own thread as soon as a publisher connects, while this constructor may
    still run."""

    def __init__(self, settings: NodeSettings, view: LiveView | None = None) -> None:
        rospy = import_rospy()
        from geometry_msgs.msg import PoseStamped
        from sensor_msgs.msg import CameraInfo, Image
        from std_srvs.srv import Trigger
        from visualization_msgs.msg import MarkerArray

        self.rospy = rospy
        self.settings = settings
        self.view = view
        self.backend = outputs.Ros1Backend()
        self.lock = threading.Lock()
        self.detectors: OrderedDict[CameraIntrinsics, GraspDetector] = OrderedDict()
        self.infos: OrderedDict[int, Any] = OrderedDict()
        self.rgbs: OrderedDict[int, Any] = OrderedDict()
        self.pending: OrderedDict[int, Any] = OrderedDict()
        self.latest: tuple[Any, Frame] | None = None
        self.frames = self.bad = 0
        self.depth_topic = rospy.resolve_name("depth/image_raw")
        self.info_topic = rospy.resolve_name("depth/camera_info")
        array = self.backend.cls("skelgrasp_msgs/GraspArray")
        self.pub_grasps = rospy.Publisher("~grasps", array, queue_size=10)
        self.pub_grasp = rospy.Publisher("~grasp", PoseStamped, queue_size=10)
        self.pub_markers = rospy.Publisher("~markers", MarkerArray, queue_size=10)
        self.pub_overlay = rospy.Publisher("~overlay", Image, queue_size=2)
        q = settings.queue_size
        self.sub_depth = rospy.Subscriber("depth/image_raw", Image, self._on_depth,
                                          queue_size=q, buff_size=2**24, tcp_nodelay=True)
        self.sub_info = rospy.Subscriber("depth/camera_info", CameraInfo, self._on_info,
                                         queue_size=q, tcp_nodelay=True)
        self.sub_rgb = rospy.Subscriber("rgb/image_raw", Image, self._on_rgb, queue_size=q,
                                        buff_size=2**24)
        self.service = rospy.Service("~detect", Trigger, self._on_detect)

    # ---------------------------------------------------------------- callbacks

    @_guarded
    def _on_depth(self, msg: Any) -> None:
        with self.lock:
            stamp = self._stamp(msg, "depth")
            if stamp is None:
                return
            info = self.infos.pop(stamp, None)
            if info is None:
                self._keep(self.pending, stamp, msg, "depth image")
                return
            self._process(msg, info)

    @_guarded
    def _on_info(self, msg: Any) -> None:
        with self.lock:
            stamp = self._stamp(msg, "camera_info")
            if stamp is None:
                return
            depth = self.pending.pop(stamp, None)
            if depth is None:
                self._keep(self.infos, stamp, msg, None)
                return
            self._process(depth, msg)

    @_guarded
    def _on_rgb(self, msg: Any) -> None:
        with self.lock:
            stamp = self._stamp(msg, "rgb")
            if stamp is not None:
                self._keep(self.rgbs, stamp, msg, None)

    def _on_detect(self, _request: Any) -> Any:
        """The service: a failed detection is an answer (``success`` false, its line), as
        rospy would otherwise log the handler's traceback."""
        from std_srvs.srv import TriggerResponse

        with self.lock:
            if self.latest is None:
                return TriggerResponse(success=False, message="no frame received yet on "
                                       f"{self.depth_topic}")
            header, frame = self.latest
            try:
                record, detection = self._detect(header, frame)
                return TriggerResponse(success=detection.grasp is not None,
                                       message=json.dumps(record))
            except Exception as err:  # noqa: BLE001 - the answer says what went wrong
                self._failed("detect", err, frame.source)
                return TriggerResponse(success=False, message=f"{frame.source}: {one_line(err)}")

    # ---------------------------------------------------------------- work

    def _stamp(self, msg: Any, what: str) -> int | None:
        try:
            return stamp_ns(msg)
        except (AttributeError, TypeError, ValueError) as err:
            self._warn(f"{what} message without a usable header stamp: {err}")
            return None

    def _keep(self, table: OrderedDict[int, Any], stamp: int, msg: Any, what: str | None
              ) -> None:
        table[stamp] = msg
        while len(table) > MATCH_WINDOW:
            old, _ = table.popitem(last=False)
            if what is not None:
                self._warn(f"{self.depth_topic} at {stamp_text(old)}: no CameraInfo with "
                           f"its stamp on {self.info_topic}")

    def _warn(self, text: str) -> None:
        """A bad message's line (the caller holds the lock: ``bad`` is counted under it)."""
        self.bad += 1
        self.rospy.logwarn("skelgrasp: %s", text)

    def _failed(self, what: str, err: Exception, where: str | None = None) -> None:
        """One line for what went wrong in the node rather than in a message. In a shutdown
        rospy closes the topics before :func:`rospy.is_shutdown` turns true, so a frame then
        fails to publish: that is an information line, not a warning."""
        where = f"{where}: " if where else ""
        if self.rospy.core.is_shutdown_requested():
            self.rospy.loginfo("skelgrasp: %s%s stopped by the shutdown (%s)", where, what,
                               one_line(err))
        else:
            self.rospy.logwarn("skelgrasp: %s%s failed: %s", where, what, one_line(err))

    def _process(self, depth: Any, info: Any) -> None:
        """Decode, detect and publish one frame; a bad frame is one warning line."""
        stamp = stamp_ns(depth)
        rgb = self.rgbs.pop(stamp, None)
        label = f"{self.depth_topic}@{stamp_text(stamp)}"
        try:
            frame = frame_from_messages(depth, info, rgb, source=label)
            record, detection = self._detect(depth.header, frame)
        except InputError as err:
            self._warn(one_line(err))
            return
        except Exception as err:  # noqa: BLE001 - the node keeps serving whatever one frame does
            self._warn(f"{label}: {one_line(err)}")
            return
        self.frames += 1
        self.latest = (depth.header, frame)
        try:
            self._publish(depth.header, frame, record, detection)
        except Exception as err:  # noqa: BLE001 - a closed topic, a failed overlay: one line
            self._failed("publishing its results", err, label)

    def _detect(self, header: Any, frame: Frame) -> tuple[dict[str, Any], Any]:
        s = self.settings
        detector = self.detectors.get(frame.intrinsics)
        if detector is None:
            detector = GraspDetector(frame.intrinsics, s.gripper, s.config, s.strategy,
                                     workspace=s.workspace, support=s.support)
            self.detectors[frame.intrinsics] = detector
            if len(self.detectors) > MAX_CAMERAS:
                self.detectors.popitem(last=False)
        self.detectors.move_to_end(frame.intrinsics)
        detection = detector.detect(frame.depth_m, frame.rgb)
        record = detection_record(frame.source, detection, detection.timings_ms,
                                  camera_pose=s.camera_pose)
        return record, detection

    def _publish(self, header: Any, frame: Frame, record: dict[str, Any], detection: Any
                 ) -> None:
        b, s = self.backend, self.settings
        # The grasps first: what a robot waits for goes out before the pictures.
        self.pub_grasps.publish(outputs.grasp_array(b, header, detection, json.dumps(record),
                                                    s.camera_pose))
        best = outputs.best_pose(b, header, detection, s.camera_pose)
        if best is not None:
            self.pub_grasp.publish(best)
        self.pub_markers.publish(outputs.finger_markers(b, header, detection, s.gripper,
                                                        s.config.depth_threshold_m))
        if self.pub_overlay.get_num_connections() > 0:
            from skelgrasp.viz import overlay

            self.pub_overlay.publish(outputs.rgb_image(
                b, header, overlay(detection, frame.depth_m, frame.rgb)))
        if self.view is not None:
            self.view.publish(frame, detection, stamp_ns=header.stamp.to_nsec(),
                              timings=record["timings_ms"], frame_id=header.frame_id or None)


def settings_from_params(rospy: Any, base: NodeSettings) -> NodeSettings:
    """``base`` with the node's private parameters applied (see the module docstring)."""
    from skelgrasp.config import load_cell, load_settings
    from skelgrasp.robot_frame import read_camera_pose

    settings = dataclasses.replace(base)
    config_file = None
    if rospy.has_param("~config") or rospy.has_param("~preset"):
        config_file = rospy.get_param("~config", None)
        settings.config, settings.gripper = load_settings(
            config_file, preset=rospy.get_param("~preset", None))
    if rospy.has_param("~strategy"):
        settings.strategy = str(rospy.get_param("~strategy"))
    fields = {f.name for f in dataclasses.fields(DetectorConfig)}
    given = {name: rospy.get_param(f"~{name}") for name in sorted(fields)
             if rospy.has_param(f"~{name}")}
    if given:
        settings.config = settings.config.replace(**given)
    gripper = {f.name: rospy.get_param(f"~gripper/{f.name}")
               for f in dataclasses.fields(GripperSpec) if rospy.has_param(f"~gripper/{f.name}")}
    if gripper:
        try:
            settings.gripper = dataclasses.replace(
                settings.gripper, **{k: float(v) for k, v in gripper.items()})
        except (TypeError, ValueError) as err:
            raise InputError(f"~gripper parameters: {err}") from None
    if rospy.has_param("~camera_pose"):
        settings.camera_pose = read_camera_pose(str(rospy.get_param("~camera_pose")))
    if rospy.has_param("~base_frame_id"):
        if settings.camera_pose is None:
            raise InputError("~base_frame_id needs a camera pose (~camera_pose or "
                             "--camera-pose)")
        settings.camera_pose = dataclasses.replace(
            settings.camera_pose, frame_id=str(rospy.get_param("~base_frame_id")))
    if config_file:
        # After the camera's pose: a [support] height_base_m needs it.
        settings.workspace, settings.support = load_cell(config_file, settings.camera_pose)
    if rospy.has_param("~queue_size"):
        settings.queue_size = int(rospy.get_param("~queue_size"))
        if settings.queue_size < 1:
            raise InputError(f"~queue_size must be at least 1, got {settings.queue_size}")
    return settings


def run_node(base: NodeSettings, ros_args: list[str]) -> int:
    """Start the node and spin until ROS shuts down.

    The strategy is checked before the master is contacted, so a typo fails at once.

    Parameters
    ----------
    base : NodeSettings
        The command line's settings; the node's private parameters override them.
    ros_args : list of str
        ROS remappings and ``_param:=value`` arguments; the node's name is ``skelgrasp``.

    Returns
    -------
    int
        The exit status, 0 after a clean shutdown; an :class:`InputError` where no master
        answers or a setting is wrong.
    """
    from skelgrasp.strategies import get_strategy

    get_strategy(base.strategy)
    rospy = import_rospy()
    import rosgraph

    if not rosgraph.is_master_online():
        raise InputError(f"no ROS master answers at "
                         f"{os.environ.get('ROS_MASTER_URI', 'http://localhost:11311')} "
                         f"(start one with roscore, or set ROS_MASTER_URI)")
    rospy.init_node("skelgrasp", argv=[sys.argv[0], *ros_args], disable_signals=False)
    settings = settings_from_params(rospy, base)
    get_strategy(settings.strategy)
    view = None
    if settings.view_port is not None:
        from skelgrasp.outputs.liveview import LiveView

        view = LiveView(port=settings.view_port, gripper=settings.gripper,
                        config=settings.config)
    try:
        node = GraspNode(settings, view)
        rospy.loginfo("skelgrasp: ready, waiting for %s with %s", node.depth_topic,
                      node.info_topic)
        if view is not None:
            rospy.loginfo("skelgrasp: live view on %s", view.url)
        rospy.on_shutdown(lambda: rospy.loginfo("skelgrasp: %d frames answered, %d bad "
                                                "messages", node.frames, node.bad))
        rospy.spin()
    finally:
        if view is not None:
            view.close()
    return 0
