"""The loop over frames that ``skelgrasp detect``, ``live`` and ``demo`` share: read each
frame, detect, write its JSON line and its overlay; and the Ctrl-C latch it checks between
frames."""

from __future__ import annotations

import json
import statistics
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from skelgrasp.config import DetectorConfig
from skelgrasp.detector import GraspDetector
from skelgrasp.errors import InputError
from skelgrasp.io import (
    INTRINSICS_FILES,
    Frame,
    frame_from_cloud,
    read_frame,
    read_frame_files,
    write_rgb_png,
)
from skelgrasp.outputs.paths import OutputPaths
from skelgrasp.outputs.records import detection_record
from skelgrasp.robot_frame import CameraPose
from skelgrasp.types import Detection, GripperSpec, SupportPlane
from skelgrasp.view.workspace import Workspace


@dataclass(frozen=True)
class FrameSource:
    """Where a frame comes from: a frame folder, loose files, an organised cloud, or a
    frame already read (from a camera).

    ``depth_scale`` (units per metre of a depth PNG) overrides the intrinsics' own."""

    label: str
    folder: Path | None = None
    depth: Path | None = None
    intrinsics: Path | None = None
    rgb: Path | None = None
    cloud: Path | None = None
    depth_scale: float | None = None
    frame: Frame | None = None

    def input_paths(self) -> list[Path]:
        """Every file reading this frame may open (none for a frame already read)."""
        if self.folder is not None:
            return [self.folder / name
                    for name in ("depth.png", "depth.npy", "rgb.png", *INTRINSICS_FILES)]
        return [p for p in (self.depth, self.intrinsics, self.rgb, self.cloud) if p is not None]

    def read(self) -> Frame:
        """The frame, read from its files (or the one already read)."""
        if self.frame is not None:
            return self.frame
        if self.folder is not None:
            return read_frame(self.folder, self.depth_scale)
        if self.cloud is not None:
            return frame_from_cloud(self.cloud)
        assert self.depth is not None and self.intrinsics is not None
        return read_frame_files(self.depth, self.intrinsics, self.rgb, self.depth_scale,
                                source=self.label)


def median_timings(runs: list[dict[str, float]]) -> dict[str, float]:
    """Per-step median over repeated runs of the same frame."""
    return {key: statistics.median(run[key] for run in runs) for key in runs[0]}


def overlay_name(source: Any) -> str:
    """The overlay PNG's name for a frame: its folder's name, else its label's stem."""
    folder = getattr(source, "folder", None)  # a bag's messages have none
    return f"{(folder.name if folder else Path(source.label).stem) or 'frame'}.png"


class _LazyOutput:
    """Opens ``--out`` only when the first result is ready, so that an input error on the
    first frame creates no file; every line is flushed at once. A file already at ``path``
    is kept: the lines go to the first free ``_K`` name (:class:`OutputPaths`)."""

    def __init__(self, path: Path | None, outputs: OutputPaths) -> None:
        self.path = path
        self.outputs = outputs
        self.stream: IO[str] | None = None if path else sys.stdout

    def write(self, record: dict[str, Any]) -> None:
        if self.stream is None:
            assert self.path is not None
            path = self.outputs.claim(self.path, "--out")
            if path != self.path:
                print(f"skelgrasp: {self.path} exists, kept: writing {path}", file=sys.stderr,
                      flush=True)
            self.path = path
            self.stream = path.open("w")
        self.stream.write(json.dumps(record) + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.stream is not None and self.stream is not sys.stdout:
            self.stream.close()


OnResult = Callable[[Any, Frame, Detection, dict[str, Any]], None]
"""What :func:`run_detect` calls with each frame's source, frame, detection and record."""


@dataclass(frozen=True)
class DetectRun:
    """What :func:`run_detect` detects with and where its results go.

    Parameters
    ----------
    strategy
        Where candidate rectangles go (:data:`skelgrasp.strategies.STRATEGIES`).
    config, gripper
        The detector's parameters and the gripper (lengths in metres).
    out
        The JSON lines file; None: standard output.
    overlay_dir
        A folder for one overlay PNG per frame; None: no overlays.
    repeat
        Detections per frame (the record's timings are their medians, milliseconds).
    workspace, support
        The cell's workspace and calibrated support plane; None: the support's own area and
        a plane fitted to every frame.
    camera_pose
        ``T_base_camera``: every grasp also in the robot's base frame; None: the camera's
        frame alone.
    """

    strategy: str
    config: DetectorConfig
    gripper: GripperSpec
    out: Path | None = None
    overlay_dir: Path | None = None
    repeat: int = 1
    workspace: Workspace | None = None
    support: SupportPlane | None = None
    camera_pose: CameraPose | None = None


def run_detect(sources: Iterable[Any], run: DetectRun, *,
               on_error: Callable[[Any, InputError], None] | None = None,
               on_result: OnResult | None = None, outputs: OutputPaths | None = None
               ) -> Iterator[dict[str, Any]]:
    """Detect on each frame in turn and write its JSON line; yields each record.

    Parameters
    ----------
    sources
        :class:`FrameSource` or anything with a ``label`` and a ``read()`` that returns a
        :class:`~skelgrasp.io.Frame` (a bag's messages).
    run
        The detector, the gripper and where the lines and overlays go (:class:`DetectRun`).
    on_error
        Called with the source and the error of an unusable frame, and the run goes on with
        the next frame; None: the :class:`InputError` is raised, after the earlier frames'
        lines were written.
    on_result
        Sees each frame's source, frame, detection and record after its line was written.
    outputs
        Knows the run's inputs (each source's files are added to it): no output is written
        over one, nor over any file that was there before (:class:`OutputPaths`).

    Every line is flushed as soon as it is written.
    """
    if run.overlay_dir is not None:
        run.overlay_dir.mkdir(parents=True, exist_ok=True)
    outputs = outputs if outputs is not None else OutputPaths()
    output = _LazyOutput(run.out, outputs)
    detectors: dict[Any, GraspDetector] = {}
    try:
        for source in sources:
            check_interrupt()
            if isinstance(source, FrameSource):
                outputs.add_inputs(source.input_paths())
            try:
                frame = source.read()
                detector = detectors.get(frame.intrinsics)
                if detector is None:
                    detector = GraspDetector(frame.intrinsics, run.gripper, run.config,
                                             run.strategy, workspace=run.workspace,
                                             support=run.support)
                    detectors[frame.intrinsics] = detector
                try:
                    runs = [detector.detect(frame.depth_m, frame.rgb) for _ in range(run.repeat)]
                except InputError as err:  # the detector does not know the frame's name
                    raise InputError(f"{source.label}: {err}") from None
            except InputError as err:
                if on_error is None:
                    raise
                on_error(source, err)
                continue
            detection = runs[-1]
            record = detection_record(source.label, detection,
                                      median_timings([r.timings_ms for r in runs]),
                                      camera_pose=run.camera_pose)
            output.write(record)
            if on_result is not None:
                on_result(source, frame, detection, record)
            if run.overlay_dir is not None:
                from skelgrasp.viz import overlay

                write_rgb_png(outputs.claim(run.overlay_dir / overlay_name(source), "--overlay"),
                              overlay(detection, frame.depth_m, frame.rgb))
            yield record
    finally:
        output.close()


INTERRUPTED = threading.Event()
"""Set by Ctrl-C while the command line runs (:func:`on_ctrl_c`)."""


def on_ctrl_c(signum: int, frame: object) -> None:
    """SIGINT: remembered, then raised as Python does. A KeyboardInterrupt can be lost
    where it lands in a library's own callback that clears it, so the loops over frames
    also check the flag between frames (:func:`check_interrupt`): Ctrl-C ends the run
    there at the latest."""
    INTERRUPTED.set()
    raise KeyboardInterrupt


def check_interrupt() -> None:
    """KeyboardInterrupt if Ctrl-C was pressed (:func:`on_ctrl_c`)."""
    if INTERRUPTED.is_set():
        raise KeyboardInterrupt
