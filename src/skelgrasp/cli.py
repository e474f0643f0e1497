"""The ``skelgrasp`` command line: ``detect``, ``live``, ``demo``, ``ros``, ``sim``, ``sweep``."""

from __future__ import annotations

import argparse
import json
import math
import signal
import statistics
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from skelgrasp import compiled
from skelgrasp.config import (
    PRESETS,
    DetectorConfig,
    load_cell,
    load_settings,
    parse_overrides,
    parse_plane,
)
from skelgrasp.detector import GraspDetector
from skelgrasp.errors import InputError
from skelgrasp.io import (
    INTRINSICS_FILES,
    Frame,
    frame_from_cloud,
    read_frame,
    read_frame_files,
    require_cloud_support,
    write_rgb_png,
)
from skelgrasp.outputs.paths import OutputPaths
from skelgrasp.outputs.records import detection_record
from skelgrasp.robot_frame import CameraPose, read_camera_pose
from skelgrasp.samples import sample_frames
from skelgrasp.strategies import STRATEGIES
from skelgrasp.types import Detection, GripperSpec, SupportPlane

if TYPE_CHECKING:
    from skelgrasp.outputs.liveview import LiveView
from skelgrasp.workspace import Workspace, parse_workspace

EXIT_OK = 0
EXIT_INPUT = 2
EXIT_INTERRUPTED = 130
"""Ctrl-C: the files written so far are closed and complete, the run is cut short."""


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


def _overlay_name(source: Any) -> str:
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


def run_detect(sources: Iterable[Any], strategy: str, config: DetectorConfig,
               gripper: GripperSpec, out: Path | None, overlay_dir: Path | None,
               repeat: int,
               on_error: Callable[[Any, InputError], None] | None = None, *,
               workspace: Workspace | None = None, support: SupportPlane | None = None,
               camera_pose: CameraPose | None = None,
               on_result: OnResult | None = None, outputs: OutputPaths | None = None
               ) -> Iterator[dict[str, Any]]:
    """Detect on each frame in turn and write its JSON line; yields each record.

    ``sources`` are :class:`FrameSource` or anything with a ``label`` and a ``read()``
    that returns a :class:`Frame` (a bag's messages). Every line is flushed as soon as it
    is written. An unusable frame raises :class:`InputError` after the earlier frames'
    lines were written, unless ``on_error`` is given: then it is called with the frame and
    the error, and the run goes on with the next frame. ``on_result`` sees each frame's
    source, frame, detection and record after its line was written. ``outputs`` knows the
    run's inputs (each source's files are added to it): no output is written over one, nor
    over any file that was there before (:class:`OutputPaths`).
    """
    if overlay_dir is not None:
        overlay_dir.mkdir(parents=True, exist_ok=True)
    outputs = outputs if outputs is not None else OutputPaths()
    output = _LazyOutput(out, outputs)
    detectors: dict[Any, GraspDetector] = {}
    try:
        for source in sources:
            _check_interrupt()
            if isinstance(source, FrameSource):
                outputs.add_inputs(source.input_paths())
            try:
                frame = source.read()
                detector = detectors.get(frame.intrinsics)
                if detector is None:
                    detector = GraspDetector(frame.intrinsics, gripper, config, strategy,
                                             workspace=workspace, support=support)
                    detectors[frame.intrinsics] = detector
                try:
                    runs = [detector.detect(frame.depth_m, frame.rgb) for _ in range(repeat)]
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
                                      camera_pose=camera_pose)
            output.write(record)
            if on_result is not None:
                on_result(source, frame, detection, record)
            if overlay_dir is not None:
                from skelgrasp.viz import overlay

                write_rgb_png(outputs.claim(overlay_dir / _overlay_name(source), "--overlay"),
                              overlay(detection, frame.depth_m, frame.rgb))
            yield record
    finally:
        output.close()


def _sources(args: argparse.Namespace) -> list[FrameSource]:
    scale = args.depth_scale
    sources = [FrameSource(label=str(path), folder=Path(path), depth_scale=scale)
               for path in args.frames]
    loose = (args.depth, args.intrinsics, args.rgb)
    if any(loose):
        if args.depth is None or args.intrinsics is None:
            raise InputError("--depth and --intrinsics go together (no intrinsics given)"
                             if args.intrinsics is None else "--intrinsics needs --depth")
        sources.append(FrameSource(label=str(args.depth), depth=Path(args.depth),
                                   intrinsics=Path(args.intrinsics),
                                   rgb=Path(args.rgb) if args.rgb else None,
                                   depth_scale=scale))
    sources += [FrameSource(label=str(path), cloud=Path(path)) for path in args.cloud]
    if not sources and not args.bag:
        raise InputError("no frames given: name FRAME_DIR..., --depth FILE --intrinsics FILE, "
                         "--cloud FILE... or --bag PATH")
    return sources


def _outputs(args: argparse.Namespace, sources: list[FrameSource]) -> OutputPaths:
    """The run's output names, knowing every file it reads; ``--out`` and the overlays'
    first names are checked against them before anything is detected or written."""
    inputs: list[str | Path] = [p for source in sources for p in source.input_paths()]
    inputs += [p for p in (args.config, args.camera_pose, args.workspace, args.bag) if p]
    outputs = OutputPaths(inputs)
    if args.out:
        outputs.refuse_input(args.out, "--out")
    if args.out_bag:
        outputs.refuse_input(args.out_bag, "--out-bag")
    if args.overlay:
        for source in sources:
            outputs.refuse_input(Path(args.overlay) / _overlay_name(source), "--overlay")
    return outputs


def _settings(args: argparse.Namespace) -> tuple[DetectorConfig, GripperSpec]:
    config, gripper = load_settings(args.config, preset=args.preset)
    if args.set:
        config = config.replace(**parse_overrides(args.set))
    if args.top_k is not None:
        config = config.replace(top_k=args.top_k)
    return config, gripper


def _add_detector_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--strategy", choices=sorted(STRATEGIES), default="skeleton",
                        help="where candidate rectangles go (default: skeleton, the paper's)")
    parser.add_argument("--preset", choices=sorted(PRESETS), default=None,
                        help="start from a preset: default (the support's top-down view, "
                             "the gripper as it is) or paper (the paper as published: its "
                             "steps on the camera's image); overrides the --config file's")
    parser.add_argument("--config", metavar="FILE.toml",
                        help="TOML file with [detector] parameters and a [gripper] table")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                        help="override one detector parameter, e.g. --set radius_m=0.03")
    parser.add_argument("--top-k", type=int, metavar="K", default=None,
                        help="return the K best grasps, best first, in a \"grasps\" list "
                             "(\"grasp\" stays the best); every object is then evaluated")


def _add_camera_pose_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--camera-pose", metavar="FILE",
                        help="T_base_camera, the camera's pose in the robot's base frame "
                             "(JSON with matrix, or position_m and orientation_xyzw, and "
                             "frame_id; or text: 16 numbers of a 4 x 4 matrix, or x y z qx qy "
                             "qz qw): every grasp gets position_base_m and "
                             "orientation_base_xyzw")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="skelgrasp",
        description="Top-down two-finger grasps for novel objects from one RGB-D frame.")
    commands = parser.add_subparsers(dest="command", required=True)

    detect = commands.add_parser(
        "detect", help="detect grasps on saved frames",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Detect a grasp on every frame and print one JSON line per frame.",
        epilog="Frames are taken in the order: FRAME_DIRs, --depth, --cloud files (name\n"
               "FRAME_DIRs before --cloud, which takes every file after it).\n"
               "An unusable frame (missing file, wrong unit or depth scale, size mismatch,\n"
               "a cloud that is not organised, ...) gets one line on stderr and is skipped;\n"
               "the other frames are still detected, their lines are written and flushed\n"
               "one by one, and the exit status is 2 at the end. A frame with nothing\n"
               "graspable is a result (\"grasp\": null), exit status 0.")
    detect.add_argument("frames", nargs="*", metavar="FRAME_DIR",
                        help="folders with depth.png (or depth.npy), intrinsics.json (or a "
                             "3 x 3 intrinsics.txt, or AutoLab's intrinsics.intr), rgb.png")
    detect.add_argument("--depth", metavar="FILE", help="a depth image outside a frame folder")
    detect.add_argument("--intrinsics", metavar="FILE",
                        help="its intrinsics: JSON (plain, Open3D or AutoLab .intr), or a "
                             "text file with the 3 x 3 camera matrix (the size is the "
                             "depth's)")
    detect.add_argument("--rgb", metavar="FILE",
                        help="its colour image (optional; another resolution of the same "
                             "aspect ratio is scaled to the depth)")
    detect.add_argument("--depth-scale", type=float, metavar="S",
                        help="units per metre of 16-bit depth PNGs: 1000 for millimetres "
                             "(default), 5000 for TUM RGB-D, 10000 for RealSense SR300 "
                             "recordings; wins over intrinsics.json's depth_scale")
    detect.add_argument("--cloud", action="extend", nargs="+", default=[], metavar="FILE",
                        help="organised point clouds as frames (PCD ascii, binary, "
                             "binary_compressed; PLY), metres; repeatable; needs "
                             "pip install 'skelgrasp[clouds]'")
    _add_detector_options(detect)
    detect.add_argument("--workspace", metavar="SPEC",
                        help="where objects may be: a mask image (non-zero inside), "
                             "x,y,x,y,... a polygon in camera pixels, or "
                             "box:X0,Y0,Z0,X1,Y1,Z1 metres in the support frame (default: "
                             "the support's own area; overrides [workspace] in --config)")
    detect.add_argument("--support-plane", metavar="A,B,C,D",
                        help="calibrated support plane a x + b y + c z + d = 0 in the camera "
                             "frame, metres (default: fitted to every frame; overrides "
                             "[support] in --config)")
    detect.add_argument("--bag", metavar="PATH",
                        help="frames from a recording: a ROS 1 .bag, a ROS 2 .mcap or a ROS 2 "
                             "bag folder (sqlite3 or MCAP), one line per depth message, after "
                             "any other frames; needs pip install 'skelgrasp[ros]'")
    detect.add_argument("--depth-topic", metavar="TOPIC",
                        help="the bag's depth image topic (default: the one sensor_msgs/Image "
                             "topic in 16UC1 or 32FC1)")
    detect.add_argument("--info-topic", metavar="TOPIC",
                        help="its CameraInfo topic (default: the one CameraInfo topic, or the "
                             "camera_info beside the depth topic)")
    detect.add_argument("--rgb-topic", metavar="TOPIC",
                        help="its colour topic (default: the one colour Image topic, if any)")
    detect.add_argument("--out-bag", metavar="FILE.mcap",
                        help="with --bag: write its frames and the results (grasps, best "
                             "grasp, finger markers, overlays) to a ROS 2 .mcap (or a ROS 1 "
                             ".bag), to open in Foxglove or replay into ROS")
    _add_camera_pose_option(detect)
    detect.add_argument("--out", metavar="FILE.jsonl", help="write JSON lines here, not stdout")
    detect.add_argument("--overlay", metavar="DIR", help="write a PNG of every step per frame")
    detect.add_argument("--repeat", type=int, default=1, metavar="N",
                        help="run N times per frame and report median timings")
    _add_view_options(detect)

    live = commands.add_parser(
        "live", help="detect grasps on a camera's frames as they come",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Detect a grasp on every frame of a camera (or of its recording) and "
                    "print one JSON line per frame, as detect does.",
        epilog="A rate line goes to stderr every second. Ctrl-C ends the run: the lines\n"
               "and the recording written so far are closed and complete, exit status\n"
               "130. A playback ends after its last frame (exit status 0). No camera or\n"
               "an unreadable recording: one line on stderr, exit status 2.")
    live.add_argument("--realsense", action="store_true", required=True,
                      help="an Intel RealSense camera (needs pip install "
                           "'skelgrasp[realsense]'): depth scale and intrinsics from the "
                           "device or the recording, colour aligned to the depth")
    live.add_argument("--serial", metavar="S", help="the camera's serial number (default: "
                                                    "the first connected)")
    recording = live.add_mutually_exclusive_group()
    recording.add_argument("--record", metavar="FILE.db3",
                           help="record the camera's streams to this file while running")
    recording.add_argument("--playback", metavar="FILE.db3",
                           help="play a recording back instead of a camera, every frame")
    live.add_argument("--max-frames", type=int, metavar="N", help="stop after N frames")
    _add_detector_options(live)
    live.add_argument("--out", metavar="FILE.jsonl", help="write JSON lines here, not stdout")
    live.add_argument("--overlay", metavar="DIR", help="write a PNG of every step per frame")
    _add_camera_pose_option(live)
    _add_view_options(live)

    demo = commands.add_parser(
        "demo", help="detect on the embedded sample frames",
        description="Detect a grasp on each sample frame shipped with the package and write "
                    "one overlay per frame and detections.jsonl to --out (never over a file "
                    "already there: a clash gets a _2 name).")
    _add_detector_options(demo)
    demo.add_argument("--out", metavar="DIR", default="demo_out",
                      help="where the overlays and detections.jsonl go (default demo_out)")

    ros = commands.add_parser(
        "ros", help="a ROS 1 node: grasps for every depth image",
        description="The skelgrasp ROS 1 node: subscribes depth/image_raw, depth/camera_info "
                    "and rgb/image_raw; publishes ~grasps, ~grasp, ~markers and ~overlay; "
                    "serves ~detect. ROS remappings (name:=new) and private parameters "
                    "(_radius_m:=0.03) follow the options.")
    _add_detector_options(ros)
    _add_camera_pose_option(ros)
    _add_view_options(ros)

    sim = commands.add_parser(
        "sim", help="the simulated pick-and-place benchmark (MuJoCo)",
        description="Run the pick-and-place benchmark in MuJoCo: scenes of real meshes "
                    "(isolated, clutter, bin), a simulated depth camera, the detector's "
                    "grasps executed by a parallel gripper; prints each strategy's success "
                    "rate and writes the attempts (needs pip install 'skelgrasp[sim]').")
    try:
        from skelgrasp.sim.cli import add_arguments
    except ImportError as err:
        sim.set_defaults(sim_missing=str(err))
    else:
        add_arguments(sim)

    sweep = commands.add_parser(
        "sweep", help="a benchmark sweep over detector and gripper parameters, scenarios and "
                      "seeds (MuJoCo; local or Ray)",
        description="Run the simulated benchmark over every combination a sweep file (TOML) "
                    "names: detector and gripper parameters, scenarios, seeds; locally or on "
                    "Ray, resumable, with a report of each combination's success rate.")
    try:
        from skelgrasp.sim.sweep_cli import add_arguments as add_sweep_arguments
    except ImportError as err:
        sweep.add_argument("sweep_file", nargs="?")
        sweep.set_defaults(sim_missing=str(err))
    else:
        add_sweep_arguments(sweep)
    return parser


def _detect(args: argparse.Namespace) -> int:
    if args.repeat < 1:
        raise InputError(f"--repeat must be at least 1, got {args.repeat}")
    if args.depth_scale is not None and not (math.isfinite(args.depth_scale)
                                             and args.depth_scale > 0):
        raise InputError(f"--depth-scale must be a positive number of units per metre (1000 "
                         f"for millimetres), got {args.depth_scale:g}")
    for path in args.cloud:
        if Path(path).suffix.lower() not in (".pcd", ".ply"):
            # The likeliest cause: a FRAME_DIR named after --cloud, which takes every path.
            raise InputError(f"--cloud {path}: not a .pcd or .ply file; --cloud takes every "
                             f"path after it, so name FRAME_DIRs before --cloud")
    if args.cloud:
        require_cloud_support(args.cloud)
    config, gripper = _settings(args)
    camera_pose = read_camera_pose(args.camera_pose) if args.camera_pose else None
    workspace, support = load_cell(args.config, camera_pose)
    if args.workspace is not None:
        workspace = parse_workspace(args.workspace)
    if args.support_plane is not None:
        support = parse_plane(args.support_plane, "--support-plane")
    out = Path(args.out) if args.out else None
    frame_sources = _sources(args)
    outputs = _outputs(args, frame_sources)
    sources: Iterable[Any] = frame_sources
    result_bag, on_result = None, None
    if args.bag is not None:
        sources, result_bag, on_result = _bag_sources(args, sources, gripper, config,
                                                      camera_pose)
    else:
        given = [flag for flag, value in (("--depth-topic", args.depth_topic),
                                          ("--info-topic", args.info_topic),
                                          ("--rgb-topic", args.rgb_topic),
                                          ("--out-bag", args.out_bag)) if value]
        if given:
            raise InputError(f"{', '.join(given)} need(s) --bag PATH")
    failed: list[Any] = []

    def report(source: Any, err: InputError) -> None:
        failed.append(source)
        print(f"skelgrasp: error: {err}", file=sys.stderr, flush=True)

    view = _open_view(args, config, gripper)
    try:
        try:
            for _ in run_detect(sources, args.strategy, config, gripper, out,
                                Path(args.overlay) if args.overlay else None, args.repeat,
                                on_error=report, workspace=workspace, support=support,
                                camera_pose=camera_pose,
                                on_result=_chain(on_result, _publisher(view)),
                                outputs=outputs):
                pass
        except BaseException:
            if result_bag is not None:
                result_bag.abort()
            raise
        if result_bag is not None:
            result_bag.close()
        if view is not None:
            _hold(view)
    finally:
        if view is not None:
            view.close()
    return EXIT_INPUT if failed else EXIT_OK


def _add_view_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--view", action="store_true",
                        help="serve a live view for Foxglove on ws://127.0.0.1:PORT: the "
                             "depth, the overlay, the grasp's fingers in 3D, the timings "
                             "(needs pip install 'skelgrasp[view]')")
    parser.add_argument("--view-port", type=int, default=8765, metavar="PORT",
                        help="the live view's port (default 8765, Foxglove's; 0: any free)")


def _view_port(args: argparse.Namespace) -> int | None:
    """The live view's port, or None without ``--view``."""
    if not args.view:
        return None
    if not 0 <= args.view_port <= 65535:
        raise InputError(f"--view-port must be a port number (0 to 65535), got "
                         f"{args.view_port}")
    return int(args.view_port)


def _open_view(args: argparse.Namespace, config: DetectorConfig, gripper: GripperSpec
               ) -> LiveView | None:
    port = _view_port(args)
    if port is None:
        return None
    from skelgrasp.outputs.liveview import LiveView

    view = LiveView(port=port, gripper=gripper, config=config)
    print(f"skelgrasp: live view on {view.url} (in Foxglove: Open connection, Foxglove "
          f"WebSocket)", file=sys.stderr, flush=True)
    return view


def _chain(*callbacks: OnResult | None) -> OnResult | None:
    """One ``on_result`` calling each given one in turn (None when none is given)."""
    given = [c for c in callbacks if c is not None]
    if not given:
        return None

    def each(source: Any, frame: Frame, detection: Detection, record: dict[str, Any]) -> None:
        for callback in given:
            callback(source, frame, detection, record)

    return each


def _publisher(view: LiveView | None, stamps: dict[Frame, int] | None = None
               ) -> OnResult | None:
    """The ``on_result`` of :func:`run_detect` that publishes to ``view``; a frame's time
    stamp is its camera's (``stamps``) or the time it was detected."""
    if view is None:
        return None

    def publish(source: Any, frame: Frame, detection: Detection, record: dict[str, Any]
                ) -> None:
        stamp_ns = stamps.pop(frame, None) if stamps is not None else None
        view.publish(frame, detection, stamp_ns=time.time_ns() if stamp_ns is None
                     else stamp_ns, timings=record["timings_ms"])

    return publish


def _hold(view: LiveView) -> None:
    """Keep the last frame on view until Ctrl-C (the run itself is complete)."""
    print(f"skelgrasp: every frame done; {view.url} shows the last one until Ctrl-C",
          file=sys.stderr, flush=True)
    try:
        while True:
            time.sleep(0.2)
            _check_interrupt()
    except KeyboardInterrupt:
        pass


def _live(args: argparse.Namespace) -> int:
    from skelgrasp.outputs.rate import RateLine
    from skelgrasp.sensors.realsense import RealSense

    if args.max_frames is not None and args.max_frames < 1:
        raise InputError(f"--max-frames must be at least 1, got {args.max_frames}")
    config, gripper = _settings(args)
    camera_pose = read_camera_pose(args.camera_pose) if args.camera_pose else None
    workspace, support = load_cell(args.config, camera_pose)
    outputs = OutputPaths(p for p in (args.config, args.camera_pose, args.playback) if p)
    if args.out:
        outputs.refuse_input(args.out, "--out")
    camera = RealSense(serial=args.serial, record=args.record, playback=args.playback)
    rate = RateLine("skelgrasp: live")
    stamps: dict[Frame, int] = {}
    failed: list[FrameSource] = []

    def sources() -> Iterator[FrameSource]:
        for count, shot in enumerate(camera.frames()):
            if args.max_frames is not None and count >= args.max_frames:
                return
            stamps[shot.frame] = shot.stamp_ns
            yield FrameSource(label=shot.frame.source, frame=shot.frame)

    def report(source: FrameSource, err: InputError) -> None:
        failed.append(source)
        print(f"skelgrasp: error: {err}", file=sys.stderr, flush=True)

    view = None
    records = None
    try:
        view = _open_view(args, config, gripper)
        publish = _publisher(view, stamps)

        def done(source: Any, frame: Frame, detection: Detection, record: dict[str, Any]
                 ) -> None:
            rate.tick(detection.timings_ms["total"])
            if publish is not None:
                publish(source, frame, detection, record)

        records = run_detect(sources(), args.strategy, config, gripper,
                             Path(args.out) if args.out else None,
                             Path(args.overlay) if args.overlay else None, 1,
                             on_error=report, workspace=workspace, support=support,
                             camera_pose=camera_pose, on_result=done, outputs=outputs)
        for _ in records:
            pass
    except KeyboardInterrupt:
        rate.finish("interrupted")
        return EXIT_INTERRUPTED
    finally:
        if records is not None:
            records.close()  # closes --out, whatever stopped the run
        camera.close()
        if view is not None:
            view.close()
    rate.finish()
    return EXIT_INPUT if failed else EXIT_OK


def _bag_sources(args: argparse.Namespace, sources: Iterable[Any], gripper: GripperSpec,
                 config: DetectorConfig, camera_pose: CameraPose | None) -> tuple[Any, Any, Any]:
    """The frames of ``--bag`` after ``sources``, and the ``--out-bag`` writer with the
    hook that fills it (None, None without ``--out-bag``)."""
    import itertools

    from skelgrasp.sensors.bags import BagFrame, ResultBag, bag_frames

    topics: list[Any] = []
    frames = bag_frames(args.bag, depth_topic=args.depth_topic, info_topic=args.info_topic,
                        rgb_topic=args.rgb_topic, topics_out=topics)
    if args.out_bag is None:
        return itertools.chain(sources, frames), None, None
    result_bag = ResultBag(args.out_bag)

    def on_result(source: Any, frame: Frame, detection: Detection,
                  record: dict[str, Any]) -> None:
        if isinstance(source, BagFrame):
            result_bag.add(source, topics[0], detection, record, frame.depth_m, frame.rgb,
                           gripper, config.depth_threshold_m, camera_pose)

    return itertools.chain(sources, frames), result_bag, on_result


def _ros(args: argparse.Namespace, ros_args: list[str]) -> int:
    from skelgrasp.ros.node import NodeSettings, run_node

    config, gripper = _settings(args)
    camera_pose = read_camera_pose(args.camera_pose) if args.camera_pose else None
    workspace, support = load_cell(args.config, camera_pose)
    return run_node(NodeSettings(config=config, gripper=gripper, strategy=args.strategy,
                                 workspace=workspace, support=support,
                                 camera_pose=camera_pose, view_port=_view_port(args)),
                    ros_args)


def _demo(args: argparse.Namespace) -> int:
    config, gripper = _settings(args)
    out = Path(args.out)
    sources = [FrameSource(label=str(p), folder=p) for p in sample_frames()]
    out.mkdir(parents=True, exist_ok=True)
    for record in run_detect(sources, args.strategy, config, gripper,
                             out / "detections.jsonl", out, repeat=1):
        grasp = record["grasp"]
        where = (f"grasp at px ({grasp['center_px'][0]:.0f}, {grasp['center_px'][1]:.0f}), "
                 f"angle {grasp['angle_rad']:+.2f} rad, z {grasp['position_m'][2]:.3f} m"
                 if grasp else record["reason"])
        print(f"{Path(record['frame']).name:>10}: {where}  "
              f"({record['timings_ms']['total']:.1f} ms)")
    if compiled.enabled():
        print("(the first frame's time includes loading the compiled loops, once a process)")
    print(f"overlays and detections.jsonl written to {out}/")
    return EXIT_OK


_INTERRUPTED = threading.Event()
"""Set by Ctrl-C while :func:`main` runs (:func:`_on_ctrl_c`)."""


def _on_ctrl_c(signum: int, frame: object) -> None:
    """SIGINT: remembered, then raised as Python does. A KeyboardInterrupt can be lost
    where it lands in a library's own callback that clears it (numba's runtime, as a
    compiled loop returns), so the loops over frames also check the flag between frames
    (:func:`_check_interrupt`): Ctrl-C ends the run there at the latest."""
    _INTERRUPTED.set()
    raise KeyboardInterrupt


def _check_interrupt() -> None:
    """KeyboardInterrupt if Ctrl-C was pressed (:func:`_on_ctrl_c`)."""
    if _INTERRUPTED.is_set():
        raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    _INTERRUPTED.clear()
    # Only over Python's own handler, in the main thread: a SIGINT ignored (a job in the
    # background) or handled by the caller stays as it is.
    latch = (threading.current_thread() is threading.main_thread()
             and signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    if latch:
        signal.signal(signal.SIGINT, _on_ctrl_c)
    try:
        return _main(argv)
    finally:
        if latch:
            signal.signal(signal.SIGINT, signal.default_int_handler)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    # ROS takes its remappings and parameters (name:=value) from the command line.
    ros_args = [a for a in unknown if ":=" in a] if args.command == "ros" else []
    unknown = [a for a in unknown if a not in ros_args]
    # Without the sim extra its flags are unknown: say what is missing, not "unrecognized".
    if unknown and not getattr(args, "sim_missing", None):
        parser.error(f"unrecognized arguments: {' '.join(unknown)}")
    try:
        if args.command == "detect":
            return _detect(args)
        if args.command == "ros":
            return _ros(args, ros_args)
        if args.command == "live":
            return _live(args)
        if args.command == "demo":
            return _demo(args)
        if getattr(args, "sim_missing", None):
            raise InputError(f"the simulator needs the sim extra (pip install "
                             f"'skelgrasp[sim]'): {args.sim_missing}")
        if args.command == "sweep":
            from skelgrasp.sim.sweep_cli import run as run_sweep

            return run_sweep(args)
        from skelgrasp.sim.cli import run

        return run(args)
    except InputError as err:
        print(f"skelgrasp: error: {err}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("skelgrasp: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as err:
        print(f"skelgrasp: error: {err.strerror or err}: {err.filename or ''}".rstrip(": "),
              file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":
    sys.exit(main())
