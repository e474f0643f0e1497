"""Recorded frames: ROS 1 ``.bag`` files and ROS 2 bags (MCAP files, sqlite3 or MCAP folders).

Reading (:func:`bag_frames`) yields one :class:`BagFrame` per depth message, in the bag's
order, with the ``CameraInfo`` (and colour image) of the same stamp. The topics are the
ones named, or found by type where that is unambiguous: the one ``sensor_msgs/Image`` topic
whose first message has a depth encoding (``16UC1``, ``32FC1``), the one ``CameraInfo``
topic (or the one beside the depth topic, ``.../camera_info``), the one colour topic.

Writing (:class:`ResultBag`): ``FILE.mcap`` (ROS 2, CDR) or ``FILE.bag`` (ROS 1) with the
input topics as they were read and the results on the node's topics (``/skelgrasp/grasps``,
``/skelgrasp/grasp``, ``/skelgrasp/markers``, ``/skelgrasp/overlay``), each at the log
time of its depth message. It is written beside the final name and moved there only when
complete. Both need the optional ``ros`` extra (rosbags).
"""

from __future__ import annotations

import dataclasses
import json
import posixpath
import shutil
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skelgrasp.errors import InputError
from skelgrasp.io import Frame
from skelgrasp.robot_frame import CameraPose
from skelgrasp.sensors.messages import (
    COLOUR_ENCODINGS,
    DEPTH_ENCODINGS,
    describe,
    frame_from_messages,
    stamp_ns,
    stamp_text,
)
from skelgrasp.types import WSG50, Detection, GripperSpec

ROS_EXTRA_HINT = "pip install 'skelgrasp[ros]'"
IMAGE = "sensor_msgs/msg/Image"
INFO = "sensor_msgs/msg/CameraInfo"
MATCH_WINDOW = 16
"""Depth messages held while their CameraInfo (and colour) of the same stamp is awaited."""
RESULT_TOPICS = {"grasps": "/skelgrasp/grasps", "grasp": "/skelgrasp/grasp",
                 "markers": "/skelgrasp/markers", "overlay": "/skelgrasp/overlay"}
RESULT_TYPES = {"grasps": "skelgrasp_msgs/GraspArray", "grasp": "geometry_msgs/PoseStamped",
                "markers": "visualization_msgs/MarkerArray", "overlay": "sensor_msgs/Image"}


def _rosbags() -> Any:
    try:
        import rosbags.highlevel
        import rosbags.typesys
    except ImportError as err:
        raise InputError(f"bags need the ros extra ({ROS_EXTRA_HINT}): {err}") from None
    return rosbags


@dataclass(frozen=True, eq=False)
class BagFrame:
    """One depth message of a bag with its partners; :meth:`read` decodes it."""

    label: str
    """``BAG@seconds.nanoseconds``: the bag and the depth message's stamp."""
    log_time_ns: int
    depth: Any
    info: Any | None
    rgb: Any | None
    problem: str | None = None
    """Why this message cannot be a frame (it could not be deserialised, no CameraInfo)."""

    def read(self) -> Frame:
        """The message decoded (:func:`~skelgrasp.sensors.messages.frame_from_messages`).

        Returns
        -------
        Frame
            Depth in metres (``(H, W)`` float32, 0 where unknown), the CameraInfo's
            intrinsics, the colour image or None; labelled :attr:`label`. A message that
            cannot be a frame (:attr:`problem`) is an :class:`InputError`.
        """
        if self.problem is not None:
            raise InputError(self.problem)
        return frame_from_messages(self.depth, self.info, self.rgb, source=self.label)


@dataclass(frozen=True)
class Topics:
    depth: str
    info: str
    rgb: str | None


def open_bag(path: str | Path) -> Any:
    """An open rosbags ``AnyReader`` of a ``.bag`` file, an ``.mcap`` file or a ROS 2 bag
    folder; an :class:`InputError` naming the path otherwise.

    Returns
    -------
    rosbags.highlevel.AnyReader
        The reader, opened (the caller closes it).
    """
    rosbags = _rosbags()
    path = Path(path)
    if not path.exists():
        raise InputError(f"bag {path} not found")
    from rosbags.typesys import Stores, get_typestore

    try:
        reader = rosbags.highlevel.AnyReader(
            [path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as err:  # noqa: BLE001 - rosbags raises many kinds for a broken file
        raise InputError(f"bag {path} cannot be read as a ROS 1 .bag, a ROS 2 .mcap or a "
                         f"ROS 2 bag folder: {_brief(err)}") from None
    return reader


def _brief(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return (text if len(text) <= 160 else text[:157] + "...") or type(err).__name__


def choose_topics(reader: Any, path: str | Path, depth: str | None = None,
                  info: str | None = None, rgb: str | None = None) -> Topics:
    """The depth, CameraInfo and colour topics: the ones given, else found by type.

    Parameters
    ----------
    reader : rosbags.highlevel.AnyReader
        The open bag.
    path : str or Path
        The bag, for messages.
    depth, info, rgb : str, optional
        The topics named (``--depth-topic``, ``--info-topic``, ``--rgb-topic``); each must be
        of its type. Not named: the only depth image topic (16UC1 or 32FC1), the CameraInfo
        beside it (or the only one), a colour image topic if there is one.

    Returns
    -------
    Topics
        The three topics (``rgb`` None without colour); an ambiguous or missing topic is an
        :class:`InputError` listing the bag's topics.
    """
    types = {c.topic: c.msgtype for c in reader.connections}
    images = sorted(t for t, m in types.items() if m == IMAGE)
    infos = sorted(t for t, m in types.items() if m == INFO)
    listing = ", ".join(f"{t} ({types[t]})" for t in sorted(types)) or "none"

    def check(topic: str, flag: str, msgtype: str) -> str:
        if types.get(topic) != msgtype:
            raise InputError(f"bag {path}: {flag} {topic} is not a {msgtype} topic there; "
                             f"its topics: {listing}")
        return topic

    encodings = {t: _first_encoding(reader, t) for t in images} if None in (depth, rgb) else {}
    if depth is not None:
        depth = check(depth, "--depth-topic", IMAGE)
    else:
        found = [t for t in images if encodings[t] in DEPTH_ENCODINGS]
        if len(found) != 1:
            raise InputError(f"bag {path}: {'no' if not found else 'more than one'} depth "
                             f"image topic (sensor_msgs/Image, 16UC1 or 32FC1)"
                             f"{': ' + ', '.join(found) if found else ''}; name it with "
                             f"--depth-topic (topics: {listing})")
        depth = found[0]
    if info is not None:
        info = check(info, "--info-topic", INFO)
    else:
        beside = posixpath.join(posixpath.dirname(depth), "camera_info")
        if len(infos) == 1:
            info = infos[0]
        elif beside in infos:
            info = beside
        else:
            raise InputError(f"bag {path}: {'no' if not infos else 'more than one'} "
                             f"sensor_msgs/CameraInfo topic; name it with --info-topic "
                             f"(topics: {listing})")
    if rgb is not None:
        rgb = check(rgb, "--rgb-topic", IMAGE)
    else:
        colour = [t for t in images if encodings[t] in COLOUR_ENCODINGS]
        rgb = colour[0] if len(colour) == 1 else None
    return Topics(depth=depth, info=info, rgb=rgb)


def _first_encoding(reader: Any, topic: str) -> str | None:
    connections = [c for c in reader.connections if c.topic == topic]
    try:
        for connection, _, raw in reader.messages(connections=connections):
            return str(reader.deserialize(raw, connection.msgtype).encoding)
    except Exception:  # noqa: BLE001 - an unreadable first message: not found by type
        return None
    return None


def bag_frames(path: str | Path, *, depth_topic: str | None = None,
               info_topic: str | None = None, rgb_topic: str | None = None,
               topics_out: list[Topics] | None = None) -> Iterator[BagFrame]:
    """Every depth message of a bag as a :class:`BagFrame`, in the bag's order.

    Opening the bag and choosing its topics raise :class:`InputError` at once; a message
    that cannot be a frame becomes a :class:`BagFrame` whose :meth:`~BagFrame.read`
    raises. ``topics_out`` receives the topics chosen.

    Parameters
    ----------
    path : str or Path
        A ``.bag``, an ``.mcap`` or a ROS 2 bag folder.
    depth_topic, info_topic, rgb_topic : str, optional
        The topics, else found by type (:func:`choose_topics`).
    topics_out : list, optional
        Receives the :class:`Topics` chosen.

    Returns
    -------
    iterator of BagFrame
        One per depth message, in the bag's order; the reader closes when it is exhausted.
    """
    reader = open_bag(path)
    try:
        topics = choose_topics(reader, path, depth_topic, info_topic, rgb_topic)
    except BaseException:
        reader.close()
        raise
    if topics_out is not None:
        topics_out.append(topics)
    return _frames(reader, path, topics)


def _frames(reader: Any, path: str | Path, topics: Topics) -> Iterator[BagFrame]:
    wanted = {topics.depth, topics.info} | ({topics.rgb} if topics.rgb else set())
    connections = [c for c in reader.connections if c.topic in wanted]
    pending: list[tuple[int | None, int, Any, str | None]] = []
    partners: dict[str, OrderedDict[int, Any]] = {topics.info: OrderedDict()}
    if topics.rgb:
        partners[topics.rgb] = OrderedDict()

    def emit(force: bool) -> Iterator[BagFrame]:
        while pending:
            stamp, log_time, msg, problem = pending[0]
            info = partners[topics.info].get(stamp) if stamp is not None else None
            rgb = partners[topics.rgb].get(stamp) if topics.rgb and stamp is not None else None
            ready = problem is not None or (info is not None and (not topics.rgb or rgb))
            if not (ready or force or len(pending) > MATCH_WINDOW):
                return
            pending.pop(0)
            if problem is None and info is None:
                problem = (f"{describe(msg, f'bag {path} {topics.depth}')}: no CameraInfo "
                           f"with its stamp on {topics.info}")
            label = f"{path}@{stamp_text(stamp)}" if stamp is not None else (
                f"{path}@log:{stamp_text(log_time)}")
            partners[topics.info].pop(stamp, None)
            if topics.rgb:
                partners[topics.rgb].pop(stamp, None)
            yield BagFrame(label=label, log_time_ns=log_time, depth=msg, info=info, rgb=rgb,
                           problem=problem)

    messages = reader.messages(connections=connections)
    try:
        while True:
            try:
                connection, log_time, raw = next(messages)
            except StopIteration:
                break
            except Exception as err:  # noqa: BLE001 - a damaged bag ends where it breaks
                raise InputError(f"bag {path} is damaged after the frames read so far: "
                                 f"{_brief(err)}") from None
            try:
                msg = reader.deserialize(raw, connection.msgtype)
                stamp = stamp_ns(msg)
                problem = None
            except Exception as err:  # noqa: BLE001 - any broken message is one bad frame
                msg, stamp = None, None
                problem = (f"bag {path} {connection.topic} at log time "
                           f"{stamp_text(log_time)}: message cannot be decoded: {_brief(err)}")
            if connection.topic == topics.depth:
                pending.append((stamp, log_time, msg, problem))
            elif stamp is not None:
                table = partners[connection.topic]
                table[stamp] = msg
                while len(table) > 4 * MATCH_WINDOW:
                    table.popitem(last=False)
            yield from emit(force=False)
        yield from emit(force=True)
    finally:
        reader.close()


# --------------------------------------------------------------------------- writing


class ResultBag:
    """A bag of frames and their results (``.mcap``: ROS 2; ``.bag``: ROS 1).

    Written under a temporary name beside ``path`` and moved there by :meth:`close`, so an
    existing file is replaced only by a complete bag; :meth:`abort` removes the partial one.

    Parameters
    ----------
    path
        The bag to write: ``.mcap`` (ROS 2) or ``.bag`` (ROS 1).
    gripper
        The gripper :meth:`add` draws the finger markers of (lengths in metres).
    finger_depth_m
        How far below a grasp's point the markers' fingers reach, metres, where the grasp
        states no depth of its own (the detector's ``depth_threshold_m``).
    camera_pose
        ``T_base_camera``: the grasps' poses also in the robot's base frame; None: none.
    """

    def __init__(self, path: str | Path, *, gripper: GripperSpec = WSG50,
                 finger_depth_m: float = 0.03, camera_pose: CameraPose | None = None) -> None:
        self.gripper, self.finger_depth_m = gripper, finger_depth_m
        self.camera_pose = camera_pose
        _rosbags()
        from rosbags.typesys import Stores, get_typestore

        from skelgrasp.ros.outputs import RosbagsBackend

        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in (".mcap", ".bag"):
            raise InputError(f"--out-bag {path}: name a .mcap (ROS 2) or a .bag (ROS 1) file")
        if not self.path.parent.is_dir():
            raise InputError(f"--out-bag {path}: folder {self.path.parent} does not exist")
        self.ros1 = suffix == ".bag"
        self.typestore = get_typestore(Stores.ROS1_NOETIC if self.ros1 else Stores.ROS2_HUMBLE)
        self.backend = RosbagsBackend(self.typestore)
        self.partial = self.path.with_name(f".{self.path.name}.partial")
        if self.partial.is_dir():
            shutil.rmtree(self.partial)
        elif self.partial.exists():
            self.partial.unlink()
        if self.ros1:
            from rosbags.rosbag1 import Writer as Writer1

            self.writer: Any = Writer1(self.partial)
        else:
            from rosbags.rosbag2 import StoragePlugin
            from rosbags.rosbag2 import Writer as Writer2

            self.writer = Writer2(self.partial, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, Any] = {}

    def write(self, topic: str, typename: str, log_time_ns: int, msg: Any) -> None:
        """One message (``typename`` ROS 1 style) on ``topic`` at ``log_time_ns``.

        Parameters
        ----------
        topic : str
            The topic, its connection added on its first message.
        typename : str
            The message type, ROS 1 style (``sensor_msgs/Image``).
        log_time_ns : int, nanoseconds
            The bag's log time of the message.
        msg : message
            Of this bag's typestore (:meth:`convert`).
        """
        full = self.backend.full_name(typename)
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(topic, full,
                                                                 typestore=self.typestore)
        data = (self.typestore.serialize_ros1(msg, full) if self.ros1
                else self.typestore.serialize_cdr(msg, full))
        self.writer.write(self.connections[topic], log_time_ns, data)

    def convert(self, msg: Any, typename: str) -> Any:
        """A message read from any bag as this bag's type (fields matched by name, ``K``
        and ``k`` alike).

        Returns
        -------
        message
            A new message of ``typename`` in this bag's typestore (ROS 1 or ROS 2).
        """
        return self._convert(msg, self.backend.full_name(typename))

    def _convert(self, msg: Any, full: str) -> Any:
        from rosbags.typesys.base import Nodetype

        fields = {}
        names = {f.name.lower(): f.name for f in dataclasses.fields(msg)}
        for name, (kind, detail) in self.typestore.fielddefs[full][1]:
            source = names.get(name.lower())
            if source is None:
                continue
            value = getattr(msg, source)
            fields[name] = self._convert(value, detail) if kind == Nodetype.NAME else value
        return self.backend.build(full, fields)

    def add(self, frame: BagFrame, topics: Topics, detection: Detection,
            record: dict[str, Any], image: Frame) -> None:
        """One frame's input messages and results.

        Parameters
        ----------
        frame
            The bag's messages of the frame (written again, on ``topics``).
        topics
            The input topics: depth, camera info and colour.
        detection, record
            The frame's detection and its JSON record (:mod:`skelgrasp.outputs.records`).
        image
            The frame as read from the messages: its depth (``H x W`` metres) and colour
            (``H x W x 3`` uint8 or None) for the overlay.
        """
        from skelgrasp.ros import outputs
        from skelgrasp.viz import overlay

        b, t = self.backend, frame.log_time_ns
        self.write(topics.depth, "sensor_msgs/Image", t, self.convert(frame.depth,
                                                                       "sensor_msgs/Image"))
        self.write(topics.info, "sensor_msgs/CameraInfo", t,
                    self.convert(frame.info, "sensor_msgs/CameraInfo"))
        if frame.rgb is not None and topics.rgb:
            self.write(topics.rgb, "sensor_msgs/Image", t, self.convert(frame.rgb,
                                                                         "sensor_msgs/Image"))
        header = self.convert(frame.depth.header, "std_msgs/Header")
        results = {
            "grasps": outputs.grasp_array(b, header, detection, json.dumps(record),
                                          self.camera_pose),
            "grasp": outputs.best_pose(b, header, detection, self.camera_pose),
            "markers": outputs.finger_markers(b, header, detection, self.gripper,
                                              self.finger_depth_m),
            "overlay": outputs.rgb_image(b, header, overlay(detection, image.depth_m,
                                                            image.rgb)),
        }
        for key, msg in results.items():
            if msg is not None:
                self.write(RESULT_TOPICS[key], RESULT_TYPES[key], t, msg)

    def close(self) -> None:
        """Finish the bag and move it to its name."""
        self.writer.close()
        if self.ros1:
            self.partial.replace(self.path)
        else:
            (self.partial / f"{self.partial.name}.mcap").replace(self.path)
            shutil.rmtree(self.partial)

    def abort(self) -> None:
        """Remove the partial bag (the named file, if any, stays as it was)."""
        try:
            self.writer.close()
        except Exception:  # noqa: BLE001, S110 - the partial bag goes anyway
            pass
        if self.partial.is_dir():
            shutil.rmtree(self.partial)
        elif self.partial.exists():
            self.partial.unlink()


def write_frames_bag(path: str | Path, frames: list[Frame], *,
                     start_ns: int = 1_700_000_000_000_000_000, period_ns: int = 100_000_000,
                     depth_topic: str = "/camera/depth/image_raw",
                     info_topic: str = "/camera/depth/camera_info",
                     rgb_topic: str = "/camera/rgb/image_raw",
                     frame_id: str = "camera_depth_optical_frame") -> list[int]:
    """Write frames as a bag (``.bag`` ROS 1 or ``.mcap`` ROS 2): each a ``16UC1`` depth
    image, its ``CameraInfo`` and its colour image if it has one, stamped ``start_ns`` and
    every ``period_ns`` after; returns the stamps.

    Parameters
    ----------
    path : str or Path
        The bag: ``.bag`` for ROS 1, ``.mcap`` for ROS 2.
    frames : list of Frame
        The frames, depth in metres (``(H, W)``, 0 where unknown; written as millimetres).
    start_ns, period_ns : int, nanoseconds
        The first stamp and the step between stamps.
    depth_topic, info_topic, rgb_topic : str
        The topics of the depth image, its CameraInfo and the colour image.
    frame_id : str
        The messages' ``header.frame_id``.

    Returns
    -------
    list of int, nanoseconds
        The frames' stamps, in order.
    """
    from skelgrasp.ros import outputs

    bag = ResultBag(path)
    stamps = []
    try:
        for k, frame in enumerate(frames):
            stamp = start_ns + k * period_ns
            header = bag.backend.header(stamp, frame_id)
            b = bag.backend
            bag.write(depth_topic, "sensor_msgs/Image", stamp,
                       outputs.depth_image(b, header, frame.depth_m))
            bag.write(info_topic, "sensor_msgs/CameraInfo", stamp,
                       outputs.camera_info(b, header, frame.intrinsics))
            if frame.rgb is not None:
                bag.write(rgb_topic, "sensor_msgs/Image", stamp,
                           outputs.rgb_image(b, header, frame.rgb))
            stamps.append(stamp)
    except BaseException:
        bag.abort()
        raise
    bag.close()
    return stamps
