"""A live view of the detector for Foxglove: a WebSocket server on the loopback interface.

:class:`LiveView` serves the Foxglove WebSocket protocol (subprotocol ``foxglove.sdk.v1``,
through the ``foxglove-sdk`` package: ``pip install 'skelgrasp[view]'``) and publishes, for
every frame it is given:

==========================  ==========================  ====================================
topic                       schema                      what
==========================  ==========================  ====================================
``/skelgrasp/depth``        ``foxglove.RawImage``       depth, ``32FC1`` metres (0 = missing)
``/skelgrasp/overlay``      ``foxglove.RawImage``       the 2 x 2 step picture, ``rgb8``
                                                        (:func:`skelgrasp.viz.overlay`)
``/skelgrasp/camera_info``  ``foxglove.CameraCalibr.``  the depth camera's intrinsics
``/skelgrasp/grasp``        ``foxglove.PoseInFrame``    the grasp's pose (none: not sent)
``/skelgrasp/scene``        ``foxglove.SceneUpdate``    the fingers as boxes, the reason
``/skelgrasp/timings``      JSON                        per-step milliseconds and the reason
==========================  ==========================  ====================================

Everything is in the camera frame (``frame_id``, ``"camera"`` by default; x right, y down,
z forward, metres, see :mod:`skelgrasp.types`). The scene replaces its entities each frame:
one entity ``grasp`` holding the two fingers as boxes, ``pad_thickness_m`` along the closing
axis, ``finger_thickness_m`` across it and ``finger_length_m`` tall, their inner faces
``opening_m`` apart and their tips the grasp's ``finger_depth_m`` below the grasp point
(``depth_threshold_m`` for a grasp that states none), each box oriented as the grasp
(:func:`skelgrasp.steps.pose.finger_boxes`, as the ROS node's markers).

A message is only built for a topic someone subscribes to, and a client that subscribes gets
the latest frame's message at once, so a view opened after the last frame still shows it.
The overlay is drawn on a thread of the view's own for the newest frame, at most 5 a second
by default (:data:`BACKGROUND`), so :meth:`LiveView.publish` returns before it is sent;
:meth:`LiveView.flush` waits for it.

A ROS node, the ``detect`` and ``live`` commands use the same class::

    with LiveView(port=8765) as view:
        for frame in frames:
            detection = detector.detect(frame.depth_m, frame.rgb)
            view.publish(frame, detection, stamp_ns=time.time_ns(),
                         timings=detection.timings_ms)
"""

from __future__ import annotations

import importlib
import json
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Any

import numpy as np

from skelgrasp.config import DetectorConfig
from skelgrasp.errors import InputError, optional_module
from skelgrasp.io import Frame
from skelgrasp.steps.pose import finger_boxes
from skelgrasp.types import WSG50, Detection, GripperSpec

VIEW_EXTRA_HINT = "pip install 'skelgrasp[view]'"

SUBPROTOCOL = "foxglove.sdk.v1"
"""The WebSocket subprotocol the server speaks (Foxglove's)."""

TOPICS = {
    "depth": "/skelgrasp/depth",
    "overlay": "/skelgrasp/overlay",
    "camera_info": "/skelgrasp/camera_info",
    "grasp": "/skelgrasp/grasp",
    "scene": "/skelgrasp/scene",
    "timings": "/skelgrasp/timings",
}
"""The topic of each published stream (see the module docstring)."""

TIMINGS_SCHEMA = {
    "type": "object",
    "properties": {
        "source": {"type": "string"},
        "reason": {"type": "string"},
        "grasp": {"type": "boolean"},
        "timings_ms": {"type": "object", "additionalProperties": {"type": "number"}},
    },
}

BACKGROUND = ("overlay",)
"""Topics drawn on a thread of the view's own, for the latest frame, at most ``overlay_hz``
times a second: the overlay costs about half a detection to draw and as much again to send,
and the detector need not wait for it (frames in between get no overlay; every other topic
gets every frame)."""

OVERLAY_HZ = 5.0
"""How many overlays a second the view sends at most, by default."""

FINGER_RGBA = (0.0, 0.9, 1.0, 0.8)
"""The fingers' colour in the 3D scene: the chosen grasp's colour of the overlay."""


def _foxglove() -> Any:
    return optional_module("foxglove", needs="the live view needs the optional view extra",
                           hint=VIEW_EXTRA_HINT)


@dataclass(frozen=True, eq=False)
class _Latest:
    """What the last :meth:`LiveView.publish` was given, to build any topic's message."""

    frame: Frame
    detection: Detection
    stamp_ns: int
    timings: dict[str, float]
    frame_id: str


class LiveView:
    """A Foxglove WebSocket server publishing each detection (see the module docstring).

    Parameters
    ----------
    host, port
        Where to listen: the loopback interface and Foxglove's default port by default;
        port 0 takes a free one (read it back from :attr:`port`).
    gripper, config
        The gripper and detector settings the detections were made with: they size and
        place the fingers in the 3D scene.
    frame_id
        The camera frame's name in the published messages (a ROS node passes its images'
        ``header.frame_id``; :meth:`publish` can override it per frame).
    overlay_hz
        At most this many overlays a second (:data:`BACKGROUND`); None: one per frame,
        as fast as they are drawn.

    Raises :class:`~skelgrasp.errors.InputError` when ``foxglove-sdk`` is missing or the
    address cannot be bound (port in use).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, *,
                 gripper: GripperSpec = WSG50, config: DetectorConfig | None = None,
                 frame_id: str = "camera", overlay_hz: float | None = OVERLAY_HZ) -> None:
        if overlay_hz is not None and not overlay_hz > 0:
            raise InputError(f"the live view's overlay rate must be positive, got {overlay_hz}")
        fox = _foxglove()
        channels = importlib.import_module("foxglove.channels")
        self._m = importlib.import_module("foxglove.messages")
        self.gripper = gripper
        self.config = config or DetectorConfig()
        self.frame_id = frame_id
        self._latest: _Latest | None = None
        self._lock = threading.Lock()
        self._pending: _Latest | None = None  # the next frame for the background topics
        self._drawing = False
        self._overlay_period_s = 0.0 if overlay_hz is None else 1.0 / overlay_hz
        self._drawn_at = -math.inf
        self._wake = threading.Condition()
        self._closed = False
        self._context = fox.Context()
        ctx = self._context
        self._channels: dict[str, Any] = {
            "depth": channels.RawImageChannel(TOPICS["depth"], context=ctx),
            "overlay": channels.RawImageChannel(TOPICS["overlay"], context=ctx),
            "camera_info": channels.CameraCalibrationChannel(TOPICS["camera_info"],
                                                             context=ctx),
            "grasp": channels.PoseInFrameChannel(TOPICS["grasp"], context=ctx),
            "scene": channels.SceneUpdateChannel(TOPICS["scene"], context=ctx),
            "timings": fox.Channel(TOPICS["timings"], schema=TIMINGS_SCHEMA, context=ctx),
        }
        self._builders: dict[str, Callable[[_Latest], Any]] = {
            "depth": self._depth, "overlay": self._overlay, "camera_info": self._camera_info,
            "grasp": self._grasp, "scene": self._scene, "timings": self._timings,
        }
        self._by_id = {channel.id(): name for name, channel in self._channels.items()}
        try:
            self._server = fox.start_server(name="skelgrasp", host=host, port=port,
                                            context=ctx, server_listener=_listener(self))
        except RuntimeError as exc:
            raise InputError(f"cannot serve the live view on {host}:{port}: "
                             f"{str(exc).removeprefix('FoxgloveError: ')}") from None
        self.host = host
        self._worker = threading.Thread(target=self._draw, name="skelgrasp-liveview",
                                        daemon=True)
        self._worker.start()

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self._server.port)

    @property
    def url(self) -> str:
        """The address to open in Foxglove (``ws://host:port``)."""
        return f"ws://{self.host}:{self.port}"

    def publish(self, frame: Frame, result: Detection, *, stamp_ns: int,
                timings: dict[str, float], frame_id: str | None = None) -> None:
        """Publish one frame and its detection on every topic that has a subscriber.

        Parameters
        ----------
        frame
            The frame the detection ran on (depth in metres, intrinsics, colour).
        result
            The detector's result on it.
        stamp_ns
            The frame's time stamp, nanoseconds since the epoch (messages' ``timestamp``
            and log time).
        timings
            Milliseconds per step, as the JSON line's ``timings_ms`` reports them.
        frame_id
            The camera frame's name for this frame (default: the view's ``frame_id``).
        """
        latest = _Latest(frame, result, int(stamp_ns), dict(timings),
                         self.frame_id if frame_id is None else frame_id)
        with self._lock:
            self._latest = latest
            for name, channel in self._channels.items():
                if name not in BACKGROUND and channel.has_sinks():
                    self._send(name, latest)
        if any(self._channels[name].has_sinks() for name in BACKGROUND):
            self._queue(latest)

    def flush(self, timeout_s: float = 10.0) -> bool:
        """Wait until the background topics have the latest frame; False on a timeout."""
        with self._wake:
            return self._wake.wait_for(lambda: self._pending is None and not self._drawing,
                                       timeout_s)

    def _queue(self, latest: _Latest) -> None:
        with self._wake:
            self._pending = latest
            self._wake.notify_all()

    def _draw(self) -> None:
        """The background thread: the latest queued frame on every background topic."""
        while True:
            with self._wake:
                self._wake.wait_for(lambda: self._pending is not None or self._closed)
                # The rate limit: wait out the period, then draw the newest frame by then.
                rest = self._drawn_at + self._overlay_period_s - time.monotonic()
                if rest > 0:
                    self._wake.wait_for(lambda: self._closed, rest)
                if self._closed:
                    return
                latest, self._pending, self._drawing = self._pending, None, True
                self._drawn_at = time.monotonic()
            try:
                for name in BACKGROUND:
                    if self._channels[name].has_sinks():
                        self._send(name, latest)
            finally:
                with self._wake:
                    self._drawing = False
                    self._wake.notify_all()

    def _resend(self, channel_id: int) -> None:
        """A new subscriber's first message: the latest frame's, if any."""
        # The server calls this on its own thread: no lock is taken here, so that it can
        # never wait on a publish that waits on the server; the latest frame is one
        # reference, read once.
        name, latest = self._by_id.get(channel_id), self._latest
        if name is None or latest is None or self._closed:
            return
        if name in BACKGROUND:
            self._queue(latest)
        else:
            self._send(name, latest)

    def _send(self, name: str, latest: _Latest) -> None:
        message = self._builders[name](latest)
        if message is not None:
            self._channels[name].log(message, log_time=latest.stamp_ns)

    def close(self) -> None:
        """Stop the drawing thread and the server (idempotent)."""
        with self._wake:
            if self._closed:
                return
            self._closed = True
            self._wake.notify_all()
        self._worker.join()
        self._server.stop()
        for channel in self._channels.values():
            channel.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # ------------------------------------------------------------------ messages

    def _stamp(self, latest: _Latest) -> Any:
        sec, nsec = divmod(latest.stamp_ns, 1_000_000_000)
        return self._m.Timestamp(sec=sec, nsec=nsec)

    def _image(self, latest: _Latest, pixels: np.ndarray, encoding: str) -> Any:
        pixels = np.ascontiguousarray(pixels)
        return self._m.RawImage(timestamp=self._stamp(latest), frame_id=latest.frame_id,
                                width=pixels.shape[1], height=pixels.shape[0],
                                encoding=encoding, step=pixels.strides[0],
                                data=pixels.tobytes())

    def _depth(self, latest: _Latest) -> Any:
        depth = np.nan_to_num(latest.frame.depth_m.astype(np.float32, copy=False), nan=0.0)
        return self._image(latest, depth, "32FC1")

    def _overlay(self, latest: _Latest) -> Any:
        from skelgrasp.viz import overlay

        picture = overlay(latest.detection, latest.frame.depth_m, latest.frame.rgb)
        return self._image(latest, picture, "rgb8")

    def _camera_info(self, latest: _Latest) -> Any:
        camera = latest.frame.intrinsics
        k = camera.matrix
        return self._m.CameraCalibration(
            timestamp=self._stamp(latest), frame_id=latest.frame_id, width=camera.width,
            height=camera.height, distortion_model="plumb_bob", D=[0.0] * 5,
            K=[float(v) for v in k.ravel()], R=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
            P=[camera.fx, 0.0, camera.cx, 0.0, 0.0, camera.fy, camera.cy, 0.0,
               0.0, 0.0, 1.0, 0.0])

    def _pose(self, position: Any, orientation_xyzw: Any) -> Any:
        m = self._m
        x, y, z, w = (float(v) for v in orientation_xyzw)
        return m.Pose(position=m.Vector3(x=float(position[0]), y=float(position[1]),
                                         z=float(position[2])),
                      orientation=m.Quaternion(x=x, y=y, z=z, w=w))

    def _grasp(self, latest: _Latest) -> Any:
        grasp = latest.detection.grasp
        if grasp is None:
            return None
        return self._m.PoseInFrame(timestamp=self._stamp(latest), frame_id=latest.frame_id,
                                   pose=self._pose(grasp.pose.position_m,
                                                   grasp.pose.orientation_xyzw))

    def _scene(self, latest: _Latest) -> Any:
        m = self._m
        stamp = self._stamp(latest)
        detection = latest.detection
        deletions = [m.SceneEntityDeletion(timestamp=stamp,
                                           type=m.SceneEntityDeletionType.All)]
        grasp = detection.grasp
        if grasp is None:
            return m.SceneUpdate(deletions=deletions)
        pose = grasp.pose
        r, g, b, a = FINGER_RGBA
        cubes = [m.CubePrimitive(pose=self._pose(centre, pose.orientation_xyzw),
                                 size=m.Vector3(x=size[0], y=size[1], z=size[2]),
                                 color=m.Color(r=r, g=g, b=b, a=a))
                 for centre, size in finger_boxes(pose, self.gripper,
                                                  self.config.depth_threshold_m)]
        label = m.TextPrimitive(pose=self._pose(pose.position_m, (0.0, 0.0, 0.0, 1.0)),
                                billboard=True, font_size=14.0, scale_invariant=True,
                                color=m.Color(r=1.0, g=1.0, b=1.0, a=1.0),
                                text=f"{detection.strategy}: {detection.reason}, opening "
                                     f"{pose.opening_m * 100:.1f} cm")
        metadata = [m.KeyValuePair(key="reason", value=detection.reason),
                    m.KeyValuePair(key="opening_m", value=repr(pose.opening_m)),
                    m.KeyValuePair(key="object_width_m", value=repr(pose.object_width_m))]
        entity = m.SceneEntity(timestamp=stamp, frame_id=latest.frame_id, id="grasp",
                               metadata=metadata, cubes=cubes, texts=[label])
        return m.SceneUpdate(deletions=deletions, entities=[entity])

    def _timings(self, latest: _Latest) -> Any:
        timings = {k: (v if math.isfinite(v) else None) for k, v in latest.timings.items()}
        return json.dumps({"source": latest.frame.source, "reason": latest.detection.reason,
                           "grasp": latest.detection.grasp is not None,
                           "timings_ms": timings}).encode()


def _listener(view: LiveView) -> Any:
    """The server's callbacks: a new subscriber gets the latest message of its topic (the
    SDK's listener protocol answers the other callbacks)."""
    base = importlib.import_module("foxglove.websocket").ServerListener

    class Listener(base):  # type: ignore[misc, valid-type]
        def on_subscribe(self, client: Any, channel: Any) -> None:
            view._resend(channel.id)

    return Listener()
