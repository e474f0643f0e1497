"""The ROS messages of a frame and of its result, for rospy and for rosbags alike.

The node publishes them and ``--out-bag`` writes them: the depth ``Image`` and its
``CameraInfo`` (for bags of frames), the ``skelgrasp_msgs/GraspArray``, the best grasp as a
``geometry_msgs/PoseStamped``, the fingers as a ``visualization_msgs/MarkerArray`` and the
overlay as an ``rgb8`` ``Image``. A :class:`Backend` makes the message objects: rospy's
classes (:class:`Ros1Backend`) or a rosbags typestore's (:class:`RosbagsBackend`).
"""

from __future__ import annotations

import importlib
import math
from typing import Any, Protocol

import numpy as np

from skelgrasp.robot_frame import CameraPose
from skelgrasp.steps.pose import finger_boxes
from skelgrasp.types import CameraIntrinsics, Detection, GripperSpec

MARKER_CUBE = 1
MARKER_ADD = 0
MARKER_DELETEALL = 3
FINGER_COLOUR = (0.1, 0.8, 0.2, 0.8)


class Backend(Protocol):
    """Makes message objects; type names are ROS 1 style (``geometry_msgs/Pose``)."""

    def new(self, typename: str, **fields: Any) -> Any:
        """A message of type ``typename`` (``pkg/Name``).

        Parameters
        ----------
        typename : str
            ROS 1 style, ``geometry_msgs/Pose``.
        **fields
            The message's fields by name; the backend chooses what the others hold.

        Returns
        -------
        Any
            The backend's message object.
        """
        ...

    def header(self, stamp_ns: int, frame_id: str) -> Any:
        """A ``std_msgs/Header``.

        Parameters
        ----------
        stamp_ns : int, nanoseconds
            The stamp, since the Unix epoch.
        frame_id : str
            The frame the message's data are in.

        Returns
        -------
        Any
            The backend's ``Header`` object.
        """
        ...

    def data(self, array: np.ndarray) -> Any:
        """A ``uint8[]`` field's value."""
        ...

    info_k: str
    """The ``CameraInfo`` camera-matrix field's name (``K`` in ROS 1, ``k`` in ROS 2)."""


class Ros1Backend:
    """rospy's (genpy's) message classes, ``skelgrasp_msgs`` generated at run time."""

    info_k = "K"

    def __init__(self) -> None:
        from skelgrasp.ros.definitions import ros1_classes

        self.classes: dict[str, type] = dict(ros1_classes())

    def cls(self, typename: str) -> type:
        """The message class of ``typename``, imported once and kept.

        Returns
        -------
        type
            The genpy class of ``pkg/Name``: ``skelgrasp_msgs``'s generated, others from
            ``pkg.msg``.
        """
        if typename not in self.classes:
            package, name = typename.split("/")
            self.classes[typename] = getattr(importlib.import_module(f"{package}.msg"), name)
        return self.classes[typename]

    def new(self, typename: str, **fields: Any) -> Any:
        """A message of type ``typename``; genpy fills the fields not given.

        Returns
        -------
        Any
            The genpy message (:meth:`Backend.new`).
        """
        return self.cls(typename)(**fields)

    def header(self, stamp_ns: int, frame_id: str) -> Any:
        """A ``std_msgs/Header`` of a stamp in nanoseconds (:meth:`Backend.header`).

        Returns
        -------
        Any
            The genpy ``Header``, its stamp a ``genpy.Time``.
        """
        import genpy

        return self.new("std_msgs/Header", frame_id=frame_id,
                        stamp=genpy.Time(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000))

    def data(self, array: np.ndarray) -> Any:
        """A ``uint8[]`` field's value, as genpy serialises it.

        Returns
        -------
        bytes
            ``array``'s memory in C order.
        """
        return np.ascontiguousarray(array).tobytes()


_NUMPY_TYPES = {"bool": np.bool_, "byte": np.uint8, "char": np.uint8, "int8": np.int8,
                "uint8": np.uint8, "int16": np.int16, "uint16": np.uint16, "int32": np.int32,
                "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64,
                "float32": np.float32, "float64": np.float64}


class RosbagsBackend:
    """A rosbags typestore's message classes (ROS 1 or ROS 2), every field not given set to
    its zero value, ``skelgrasp_msgs`` registered."""

    def __init__(self, typestore: Any) -> None:
        from skelgrasp.ros.definitions import register_rosbags

        self.typestore = typestore
        if "skelgrasp_msgs/msg/GraspArray" not in typestore.types:
            register_rosbags(typestore)
        self.info_k = "K" if "K" in self.field_names("sensor_msgs/CameraInfo") else "k"

    @staticmethod
    def full_name(typename: str) -> str:
        """The typestore's name of a ROS 1 style type name.

        Returns
        -------
        str
            ``pkg/msg/Name`` for ``pkg/Name``.
        """
        package, name = typename.split("/")
        return f"{package}/msg/{name}"

    def field_names(self, typename: str) -> list[str]:
        """The fields of ``typename`` (``pkg/Name``) in the typestore.

        Returns
        -------
        list of str
            Their names, in the definition's order.
        """
        return [name for name, _ in self.typestore.fielddefs[self.full_name(typename)][1]]

    def new(self, typename: str, **fields: Any) -> Any:
        """A message of type ``typename``, zeros where ``fields`` has no value.

        Returns
        -------
        Any
            The typestore's message (:meth:`Backend.new`).
        """
        return self.build(self.full_name(typename), fields)

    def build(self, full: str, fields: dict[str, Any]) -> Any:
        """A message of the typestore's type ``full``, zeros where ``fields`` has no value.

        Parameters
        ----------
        full : str
            The typestore's type name, ``pkg/msg/Name``.
        fields : dict of str to Any
            The message's fields by name.

        Returns
        -------
        Any
            The typestore's message; nested messages of zeros, empty or zeroed arrays.
        """
        values = {name: fields[name] if name in fields else self._zero(desc)
                  for name, desc in self.typestore.fielddefs[full][1]}
        return self.typestore.types[full](**values)

    def _zero(self, desc: Any) -> Any:
        from rosbags.typesys.base import Nodetype

        kind, detail = desc
        if kind == Nodetype.BASE:
            name = detail[0]
            return "" if name == "string" else (False if name == "bool" else
                                                 0.0 if name.startswith("float") else 0)
        if kind == Nodetype.NAME:
            return self.build(detail, {})
        inner, count = detail
        count = count if kind == Nodetype.ARRAY else 0
        if inner[0] == Nodetype.BASE and inner[1][0] in _NUMPY_TYPES:
            return np.zeros(count, dtype=_NUMPY_TYPES[inner[1][0]])
        return [self._zero(inner) for _ in range(count)]

    def header(self, stamp_ns: int, frame_id: str) -> Any:
        """A ``std_msgs/Header`` of a stamp in nanoseconds (:meth:`Backend.header`).

        Returns
        -------
        Any
            The typestore's ``Header``, its stamp a ``builtin_interfaces/msg/Time``.
        """
        stamp = self.build("builtin_interfaces/msg/Time",
                          {"sec": stamp_ns // 1_000_000_000,
                           "nanosec": stamp_ns % 1_000_000_000})
        return self.new("std_msgs/Header", stamp=stamp, frame_id=frame_id)

    def data(self, array: np.ndarray) -> Any:
        """A ``uint8[]`` field's value, as rosbags serialises it.

        Returns
        -------
        (n,) uint8 array
            ``array``'s memory in C order.
        """
        return np.frombuffer(np.ascontiguousarray(array).tobytes(), dtype=np.uint8)


# --------------------------------------------------------------------------- frames


def depth_image(b: Backend, header: Any, depth_m: np.ndarray) -> Any:
    """A ``16UC1`` millimetre depth ``Image`` (0 = missing), as depth cameras publish.

    Parameters
    ----------
    b : Backend
        Makes the message objects.
    header : Header
        The frame's ``std_msgs/Header`` (:meth:`Backend.header`), camera frame.
    depth_m : (H, W) float array, metres; 0 or NaN where unknown
        The depth image, rounded to whole millimetres.
    """
    depth = np.where(np.isfinite(depth_m), depth_m, 0.0)
    mm = np.rint(depth * 1000.0).astype("<u2")
    return b.new("sensor_msgs/Image", header=header, height=mm.shape[0], width=mm.shape[1],
                 encoding="16UC1", is_bigendian=0, step=2 * mm.shape[1], data=b.data(mm))


def rgb_image(b: Backend, header: Any, rgb: np.ndarray) -> Any:
    """An ``rgb8`` ``Image`` of a picture (the overlay).

    Parameters
    ----------
    b : Backend
        Makes the message objects.
    header : Header
        The frame's ``std_msgs/Header`` (:meth:`Backend.header`), camera frame.
    rgb : (H, W, 3) uint8 array, RGB
        The picture.
    """
    height, width = rgb.shape[:2]
    return b.new("sensor_msgs/Image", header=header, height=height, width=width,
                 encoding="rgb8", is_bigendian=0, step=3 * width, data=b.data(rgb))


def camera_info(b: Backend, header: Any, camera: CameraIntrinsics) -> Any:
    """A ``CameraInfo`` of pinhole intrinsics (no distortion).

    Parameters
    ----------
    b : Backend
        Makes the message objects.
    header : Header
        The frame's ``std_msgs/Header`` (:meth:`Backend.header`), camera frame.
    camera : CameraIntrinsics
        The focal lengths and principal point, pixels, and the image's size.
    """
    k = [camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0]
    p = [camera.fx, 0.0, camera.cx, 0.0, 0.0, camera.fy, camera.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    names = ("K", "R", "P", "D") if b.info_k == "K" else ("k", "r", "p", "d")
    return b.new("sensor_msgs/CameraInfo", header=header, height=camera.height,
                 width=camera.width, distortion_model="plumb_bob",
                 **dict(zip(names, (np.array(k), np.array(r), np.array(p), np.zeros(5)),
                            strict=True)))


# --------------------------------------------------------------------------- results


def pose(b: Backend, position: Any, orientation_xyzw: Any) -> Any:
    """A ``geometry_msgs/Pose``.

    Parameters
    ----------
    b : Backend
        Makes the message objects.
    position : (3,) float sequence, metres
        The origin.
    orientation_xyzw : (4,) float sequence
        The orientation, a unit quaternion ``(x, y, z, w)``.
    """
    x, y, z = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in orientation_xyzw)
    return b.new("geometry_msgs/Pose", position=b.new("geometry_msgs/Point", x=x, y=y, z=z),
                 orientation=b.new("geometry_msgs/Quaternion", x=qx, y=qy, z=qz, w=qw))


def grasp_array(b: Backend, header: Any, detection: Detection, record_json: str,
                camera_pose: CameraPose | None = None) -> Any:
    """The ``skelgrasp_msgs/GraspArray`` of one detection, for a consumer that ranks itself.

    Parameters
    ----------
    b : Backend
        Makes the message objects.
    header : Header
        The frame's ``std_msgs/Header`` (:meth:`Backend.header`), camera frame.
    detection : Detection
        The frame's result.
    record_json : str
        The frame's JSON line, sent as ``record``.
    camera_pose : CameraPose, optional
        ``T_base_camera``; with it each grasp's ``pose_base`` is in the base frame, without
        it a zero pose and ``base_frame_id`` empty.

    Returns
    -------
    GraspArray
        The ranked grasps (``top_k``), best first, each with its pose (camera frame), its
        opening, object width and finger depth in metres (NaN where none), its score and
        its rectangle (pixels, radians); and the detection's ``reason``.
    """
    grasps = []
    for g in detection.grasps:
        base = (pose(b, *camera_pose.grasp_in_base(g.pose)) if camera_pose is not None
                else b.new("geometry_msgs/Pose"))
        depth = g.pose.finger_depth_m
        grasps.append(b.new(
            "skelgrasp_msgs/Grasp", pose=pose(b, g.pose.position_m, g.pose.orientation_xyzw),
            pose_base=base, opening_m=float(g.pose.opening_m),
            object_width_m=float(g.pose.object_width_m),
            finger_depth_m=math.nan if depth is None else float(depth), score=float(g.score),
            center_x_px=float(g.rect.center_px[0]), center_y_px=float(g.rect.center_px[1]),
            angle_rad=float(g.rect.angle_rad), length_px=float(g.rect.length_px),
            width_px=float(g.rect.width_px), object_index=int(g.object_index)))
    return b.new("skelgrasp_msgs/GraspArray", header=header,
                 base_frame_id=camera_pose.frame_id if camera_pose is not None else "",
                 grasps=grasps, reason=detection.reason, record=record_json)


def best_pose(b: Backend, header: Any, detection: Detection,
              camera_pose: CameraPose | None = None) -> Any | None:
    """The chosen grasp as a ``PoseStamped``, for tools that show or follow one pose.

    Parameters
    ----------
    b : Backend
        Makes the message objects.
    header : Header
        The frame's ``std_msgs/Header`` (:meth:`Backend.header`), camera frame.
    detection : Detection
        The frame's result.
    camera_pose : CameraPose, optional
        ``T_base_camera``: with it the pose is in the base frame (the header's stamp kept).

    Returns
    -------
    PoseStamped or None
        The grasp's position (metres) and orientation, in the base frame with a camera
        pose, else in the camera's; None without a grasp.
    """
    if detection.grasp is None:
        return None
    g = detection.grasp.pose
    if camera_pose is None:
        return b.new("geometry_msgs/PoseStamped", header=header,
                     pose=pose(b, g.position_m, g.orientation_xyzw))
    stamp_header = b.new("std_msgs/Header", stamp=header.stamp, frame_id=camera_pose.frame_id)
    return b.new("geometry_msgs/PoseStamped", header=stamp_header,
                 pose=pose(b, *camera_pose.grasp_in_base(g)))


def finger_markers(b: Backend, header: Any, detection: Detection, gripper: GripperSpec,
                   finger_depth_m: float) -> Any:
    """The fingers as two cubes in the camera frame, after a DELETEALL that clears the last
    frame's.

    Parameters
    ----------
    b : Backend
        Makes the message objects.
    header : Header
        The frame's ``std_msgs/Header`` (:meth:`Backend.header`), camera frame.
    detection : Detection
        The frame's result.
    gripper : GripperSpec
        The fingers' sizes, metres.
    finger_depth_m : float, metres
        The fingertips' depth below the grasp point for a grasp that states none.

    Returns
    -------
    MarkerArray
        The DELETEALL, then the two fingers as :func:`~skelgrasp.steps.pose.finger_boxes`
        places them (pads outside the opening, sizes in metres); only the DELETEALL without
        a grasp.
    """
    markers = [b.new("visualization_msgs/Marker", header=header, ns="fingers", id=0,
                     action=MARKER_DELETEALL)]
    if detection.grasp is not None:
        g = detection.grasp.pose
        colour = b.new("std_msgs/ColorRGBA", **dict(zip("rgba", FINGER_COLOUR, strict=True)))
        scale = b.new("geometry_msgs/Vector3", x=gripper.pad_thickness_m,
                      y=gripper.finger_thickness_m, z=gripper.finger_length_m)
        for k, (centre, _) in enumerate(finger_boxes(g, gripper, finger_depth_m), start=1):
            markers.append(b.new("visualization_msgs/Marker", header=header, ns="fingers",
                                 id=k, type=MARKER_CUBE, action=MARKER_ADD,
                                 pose=pose(b, centre, g.orientation_xyzw), scale=scale,
                                 color=colour))
    return b.new("visualization_msgs/MarkerArray", markers=markers)
