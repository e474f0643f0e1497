"""Frames from an Intel RealSense camera or one of its recordings (pyrealsense2, the
``realsense`` extra: ``pip install 'skelgrasp[realsense]'``).

:class:`RealSense` yields :class:`~skelgrasp.io.Frame` objects as the file readers do: depth
in metres (the device's or the recording's depth unit), the depth stream's intrinsics, and
the colour image aligned to the depth (``rs.align``), in RGB order, when there is a colour
stream. A camera can be recorded to a ``.db3`` file while it runs, and a recording played back
in place of the camera, every frame in turn (not in real time: no frame is dropped while the
detector works).

:func:`write_recording` writes frames as such a recording through a software device
(``rs.software_device`` and ``rs.recorder``): frame folders become a recording to replay,
and the tests replay frames whose grasps are known.

Every problem (no camera, no camera of that serial, an unreadable recording) raises
:class:`~skelgrasp.errors.InputError` with one line naming it.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from skelgrasp.errors import InputError, optional_module
from skelgrasp.io import Frame, PathLike
from skelgrasp.types import CameraIntrinsics

REALSENSE_EXTRA_HINT = "pip install 'skelgrasp[realsense]'"

POLL_MS = 200
"""How long one wait for frames blocks, so that Ctrl-C is answered within it."""

STALL_S = 5.0
"""A camera that sends no frame for this long is taken for gone; a playback for ended."""

RECORDING_DEPTH_UNIT_M = 0.001
"""The depth unit :func:`write_recording` stores: millimetres, as a D400 camera by default."""


def _rs() -> Any:
    return optional_module("pyrealsense2",
                           needs="RealSense input needs the optional realsense extra",
                           hint=REALSENSE_EXTRA_HINT)


def _message(exc: BaseException) -> str:
    """The SDK's error on one line, without the request it restates: its last reason."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    text = text.rsplit("Reason: ", 1)[-1]
    text = re.sub(r"^Failed to open \S+ file '[^']*': ", "", text)
    return text if len(text) <= 240 else text[:237] + "..."


def depth_units_per_metre(depth_unit_m: float) -> float:
    """Units per metre of a depth unit in metres, as the depth PNG readers take it.

    The SDK keeps the unit as a float32 (0.001 m reads 0.0010000000475): a unit whose
    reciprocal is within 1e-5 of a whole number stands for that number, so that a frame
    reads to the same metres as the 16-bit PNG of the same values does.
    """
    if not (math.isfinite(depth_unit_m) and depth_unit_m > 0):
        raise InputError(f"RealSense depth unit must be a positive number of metres, got "
                         f"{depth_unit_m:g}")
    per_metre = 1.0 / depth_unit_m
    whole = round(per_metre)
    return float(whole) if whole and abs(per_metre - whole) <= 1e-5 * whole else per_metre


@dataclass(frozen=True, eq=False)
class CameraFrame:
    """One frame of a camera: the frame, its number in its stream and its time stamp
    (nanoseconds: the SDK's time of the frame, in milliseconds of its clock domain)."""

    frame: Frame
    number: int
    stamp_ns: int


class RealSense:
    """A RealSense camera, or a recording of one, as a source of frames.

    Parameters
    ----------
    serial
        The camera's serial number (default: the only one connected, or the first).
    record
        Record the camera's streams to this ``.db3`` file while running.
    playback
        Play this ``.db3`` recording back instead of a camera, every frame once.

    Opening checks the device or the recording; :meth:`frames` starts streaming. Use it as
    a context manager, or call :meth:`close` (it closes a recording's file).
    """

    def __init__(self, *, serial: str | None = None, record: PathLike | None = None,
                 playback: PathLike | None = None) -> None:
        if record is not None and playback is not None:
            raise InputError("--record and --playback exclude each other: a recording "
                             "cannot be recorded again")
        self.rs = _rs()
        self.serial = serial
        self.record = Path(record) if record is not None else None
        self.playback = Path(playback) if playback is not None else None
        self.pipeline: Any = None
        if self.playback is not None:
            self._check_recording(self.playback)
            self.label = str(self.playback)
        else:
            self.serial = self._find_camera(serial)
            self.label = f"realsense:{self.serial}"

    def _check_recording(self, path: Path) -> None:
        if not path.is_file():
            raise InputError(f"RealSense recording {path} "
                             f"{'is a folder' if path.is_dir() else 'does not exist'}")
        try:
            with path.open("rb"):
                pass
        except OSError as exc:
            raise InputError(f"cannot read RealSense recording {path}: {exc.strerror}"
                             ) from None

    def _find_camera(self, serial: str | None) -> str:
        rs = self.rs
        try:
            devices = list(rs.context().query_devices())
        except RuntimeError as exc:
            raise InputError(f"cannot list RealSense cameras: {_message(exc)}") from None
        serials = [d.get_info(rs.camera_info.serial_number) for d in devices
                   if d.supports(rs.camera_info.serial_number)]
        if not serials:
            raise InputError("no RealSense camera found (is one plugged in, on a USB 3 port, "
                             "with permission to open it?); --playback FILE.db3 replays a "
                             "recording instead")
        if serial is None:
            return serials[0]
        if serial not in serials:
            raise InputError(f"no RealSense camera with serial {serial}; connected: "
                             f"{', '.join(serials)}")
        return serial

    def _start(self) -> tuple[Any, Any]:
        """Start streaming; returns the pipeline profile and the depth sensor."""
        rs = self.rs
        config = rs.config()
        if self.playback is not None:
            config.enable_device_from_file(str(self.playback), repeat_playback=False)
        else:
            config.enable_device(self.serial)
            config.enable_stream(rs.stream.depth, rs.format.z16)
            config.enable_stream(rs.stream.color, rs.format.rgb8)
            if self.record is not None:
                config.enable_record_to_file(str(self.record))
        pipeline = rs.pipeline()
        what = (f"RealSense recording {self.playback}" if self.playback is not None
                else f"RealSense camera {self.serial}")
        try:
            if self.playback is not None:
                # Every recorded frame reaches the detector, however slow it is: not in
                # real time from the first frame on (the pipeline starts the device it
                # resolved here; one switched after the start has dropped frames by then).
                resolved = config.resolve(rs.pipeline_wrapper(pipeline))
                resolved.get_device().as_playback().set_real_time(False)
            elif not config.can_resolve(rs.pipeline_wrapper(pipeline)):
                # A camera without colour (e.g. a depth-only module) still gives depth.
                config.disable_stream(rs.stream.color)
            profile = pipeline.start(config)
        except RuntimeError as exc:
            raise InputError(f"cannot open {what}: {_message(exc)}") from None
        self.pipeline = pipeline
        device = profile.get_device()
        try:
            sensor = device.first_depth_sensor()
        except RuntimeError:
            raise InputError(f"{what} has no depth stream") from None
        return profile, sensor

    def frames(self) -> Iterator[CameraFrame]:
        """Stream the frames: each depth frame once, with the colour aligned to it.

        A playback ends after its last frame; a camera runs until the caller stops (or
        :data:`STALL_S` without a frame, which raises :class:`InputError`).
        """
        rs = self.rs
        profile, sensor = self._start()
        per_metre = np.float32(depth_units_per_metre(sensor.get_depth_scale()))
        streams = {s.stream_type() for s in profile.get_streams()}
        if rs.stream.depth not in streams:
            raise InputError(f"{self.label} has no depth stream")
        align = rs.align(rs.stream.depth) if rs.stream.color in streams else None
        camera: CameraIntrinsics | None = None
        last_number: int | None = None
        waited_s = 0.0
        while True:
            ok, frameset = self.pipeline.try_wait_for_frames(POLL_MS)
            if not ok:
                waited_s += POLL_MS / 1000
                if self.playback is not None and (
                        self._playback_stopped(profile) or waited_s >= STALL_S):
                    return
                if waited_s >= STALL_S:
                    raise InputError(f"{self.label} sent no frame for {STALL_S:g} s")
                continue
            waited_s = 0.0
            if align is not None:
                frameset = align.process(frameset)
            depth = frameset.get_depth_frame()
            if not depth:
                continue
            number = int(depth.get_frame_number())
            # The syncer may hand the same depth frame out twice, with a later colour.
            if number == last_number:
                continue
            last_number = number
            if camera is None:
                camera = _intrinsics(depth.profile.as_video_stream_profile().get_intrinsics())
            raw = np.asanyarray(depth.get_data())
            depth_m = raw.astype(np.float32) / per_metre
            colour = frameset.get_color_frame() if align is not None else None
            rgb = _rgb(rs, colour) if colour else None
            if rgb is not None and rgb.shape[:2] != depth_m.shape:
                rgb = None
            frame = Frame(depth_m=depth_m, intrinsics=camera, rgb=rgb,
                          source=f"{self.label}#{number}")
            yield CameraFrame(frame=frame, number=number,
                              stamp_ns=_stamp_ns(rs, depth))

    def _playback_stopped(self, profile: Any) -> bool:
        status = profile.get_device().as_playback().current_status()
        return bool(status == self.rs.playback_status.stopped)

    def close(self) -> None:
        """Stop streaming and close the recording being written or read (idempotent)."""
        if self.pipeline is not None:
            try:
                self.pipeline.stop()
            except RuntimeError:
                pass  # never started, or already stopped by the end of a playback
            self.pipeline = None

    def __enter__(self) -> RealSense:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _intrinsics(intr: Any) -> CameraIntrinsics:
    return CameraIntrinsics(width=int(intr.width), height=int(intr.height), fx=float(intr.fx),
                            fy=float(intr.fy), cx=float(intr.ppx), cy=float(intr.ppy))


def _rgb(rs: Any, colour: Any) -> np.ndarray | None:
    pixels = np.asanyarray(colour.get_data())
    fmt = colour.profile.format()
    if fmt == rs.format.rgb8:
        return np.array(pixels, dtype=np.uint8)
    if fmt == rs.format.bgr8:
        return np.ascontiguousarray(pixels[..., ::-1])
    return None  # YUYV and the like: the detector needs no colour, the overlay uses depth


def _stamp_ns(rs: Any, frame: Any) -> int:
    """A frame's time stamp in nanoseconds: the SDK's (milliseconds) when it is the system's
    or the global clock, else the time it arrived here."""
    domain = frame.get_frame_timestamp_domain()
    if domain in (rs.timestamp_domain.system_time, rs.timestamp_domain.global_time):
        return int(round(frame.get_timestamp() * 1e6))
    return time.time_ns()


def write_recording(path: PathLike, frames: Iterable[Frame], *, fps: int = 30,
                    depth_unit_m: float = RECORDING_DEPTH_UNIT_M) -> int:
    """Write frames as a RealSense recording (``.db3``) that :class:`RealSense` plays back.

    A software device with a depth sensor (``z16``, rounded to whole units) and, if the first
    frame has colour, a colour sensor (``rgb8``, the same camera: aligned, nothing changes
    where there is depth) sends each frame to ``rs.recorder``; returns the frames written.

    Parameters
    ----------
    path : str or Path
        The recording to write (``.db3``).
    frames : iterable of Frame
        Depth in metres (``(H, W)``, 0 or NaN where unknown), all with the first's intrinsics.
    fps : int, frames per second
        The recording's frame rate: the frames are sent ``1/fps`` apart.
    depth_unit_m : float, metres
        The ``z16`` depth unit.
    """
    rs = _rs()
    frames = iter(frames)
    first = next(frames, None)
    if first is None:
        raise InputError(f"recording {path}: no frames to write")
    camera = first.intrinsics
    per_metre = depth_units_per_metre(depth_unit_m)
    device = rs.software_device()
    depth_sensor = device.add_sensor("Depth")
    depth_sensor.add_read_only_option(rs.option.depth_units, float(depth_unit_m))
    depth_profile = depth_sensor.add_video_stream(
        _video_stream(rs, camera, rs.stream.depth, rs.format.z16, 2, 0, fps)
    ).as_video_stream_profile()
    sensors = [(depth_sensor, depth_profile)]
    colour_profile = None
    if first.rgb is not None:
        colour_sensor = device.add_sensor("Color")
        colour_profile = colour_sensor.add_video_stream(
            _video_stream(rs, camera, rs.stream.color, rs.format.rgb8, 3, 1, fps)
        ).as_video_stream_profile()
        same = rs.extrinsics()
        same.rotation, same.translation = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], [0.0, 0.0, 0.0]
        depth_profile.register_extrinsics_to(colour_profile, same)
        sensors.append((colour_sensor, colour_profile))
    device.create_matcher(rs.matchers.default)
    try:
        recorder = rs.recorder(str(path), device)
    except RuntimeError as exc:
        raise InputError(f"cannot write recording {path}: {_message(exc)}") from None
    queue = rs.frame_queue(64)
    for sensor, profile in sensors:
        sensor.open(profile)
        sensor.start(queue)
    count = 0
    try:
        for frame in (first, *frames):
            if frame.intrinsics != camera:
                raise InputError(f"recording {path}: frame {frame.source} has other "
                                 f"intrinsics than the first frame")
            depth = np.nan_to_num(np.asarray(frame.depth_m, dtype=np.float64), nan=0.0)
            units = np.rint(depth * per_metre)
            if units.min() < 0 or units.max() > np.iinfo(np.uint16).max:
                raise InputError(f"recording {path}: depth of {frame.source} does not fit "
                                 f"16-bit units of {depth_unit_m:g} m")
            stamp_ms = 1000.0 * count / fps
            _send(rs, depth_sensor, depth_profile, units.astype(np.uint16), 2, count,
                  stamp_ms, depth_unit_m)
            if colour_profile is not None:
                rgb = frame.rgb if frame.rgb is not None else np.zeros(
                    camera.shape + (3,), np.uint8)
                _send(rs, sensors[1][0], colour_profile, np.ascontiguousarray(rgb), 3,
                      count, stamp_ms, None)
            while queue.poll_for_frame():  # the recorder has the frames; keep none here
                pass
            count += 1
    finally:
        for sensor, _ in sensors:
            sensor.stop()
            sensor.close()
        del recorder  # closes the file
    return count


def _video_stream(rs: Any, camera: CameraIntrinsics, kind: Any, fmt: Any, bpp: int,
                  uid: int, fps: int) -> Any:
    intr = rs.intrinsics()
    intr.width, intr.height = camera.width, camera.height
    intr.fx, intr.fy, intr.ppx, intr.ppy = camera.fx, camera.fy, camera.cx, camera.cy
    intr.model, intr.coeffs = rs.distortion.none, [0.0] * 5
    stream = rs.video_stream()
    stream.type, stream.index, stream.uid, stream.fmt = kind, 0, uid, fmt
    stream.width, stream.height, stream.fps, stream.bpp = camera.width, camera.height, fps, bpp
    stream.intrinsics = intr
    return stream


def _send(rs: Any, sensor: Any, profile: Any, pixels: np.ndarray, bpp: int, number: int,
          stamp_ms: float, depth_unit_m: float | None) -> None:
    video = rs.software_video_frame()
    video.pixels, video.stride, video.bpp = pixels, pixels.strides[0], bpp
    video.timestamp, video.frame_number = stamp_ms, number
    video.domain = rs.timestamp_domain.hardware_clock
    video.profile = profile
    if depth_unit_m is not None:
        video.depth_units = float(depth_unit_m)
    sensor.on_video_frame(video)
