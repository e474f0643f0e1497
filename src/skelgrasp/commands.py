"""The commands ``skelgrasp detect``, ``live``, ``demo`` and ``ros``: from the parsed
arguments to the run (:mod:`skelgrasp.runner`); :mod:`skelgrasp.cli` parses and dispatches."""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from skelgrasp.config import DetectorConfig, load_cell, load_settings, parse_overrides, parse_plane
from skelgrasp.errors import InputError
from skelgrasp.io import Frame, require_cloud_support
from skelgrasp.outputs.paths import OutputPaths
from skelgrasp.robot_frame import CameraPose, read_camera_pose
from skelgrasp.runner import (
    DetectRun,
    FrameSource,
    OnResult,
    check_interrupt,
    overlay_name,
    run_detect,
)
from skelgrasp.samples import sample_frames
from skelgrasp.types import Detection, GripperSpec
from skelgrasp.view.workspace import parse_workspace

if TYPE_CHECKING:
    from skelgrasp.outputs.liveview import LiveView

EXIT_OK = 0
EXIT_INPUT = 2
EXIT_INTERRUPTED = 130
"""Ctrl-C: the files written so far are closed and complete, the run is cut short."""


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


IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
"""Names that say an image, not the folder ``--overlay`` takes."""


def _overlay_folder(overlay: str | None) -> Path | None:
    """``--overlay``'s folder (None: no overlays); :class:`InputError` where it names a file
    that is there, or a new one by an image's name (a folder ``grasp.png`` would be made)."""
    if not overlay:
        return None
    folder = Path(overlay)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"--overlay {folder} is a file: it takes a folder, where each "
                         f"frame's overlay goes as FRAME.png")
    if not folder.exists() and folder.suffix.lower() in IMAGE_SUFFIXES:
        raise InputError(f"--overlay {folder} names an image: it takes a folder, where each "
                         f"frame's overlay goes as FRAME.png (--overlay {folder.parent})")
    return folder


def _outputs(args: argparse.Namespace, sources: list[FrameSource], overlays: Path | None
             ) -> OutputPaths:
    """The run's output names, knowing every file it reads; ``--out`` and the overlays'
    first names (in the folder ``overlays``) are checked against them before anything is
    detected or written."""
    inputs: list[str | Path] = [p for source in sources for p in source.input_paths()]
    inputs += [p for p in (args.config, args.camera_pose, args.workspace, args.bag) if p]
    outputs = OutputPaths(inputs)
    if args.out:
        outputs.refuse_input(args.out, "--out")
    if args.out_bag:
        outputs.refuse_input(args.out_bag, "--out-bag")
    if overlays is not None:
        for source in sources:
            outputs.refuse_input(overlays / overlay_name(source), "--overlay")
    return outputs


def _settings(args: argparse.Namespace) -> tuple[DetectorConfig, GripperSpec]:
    config, gripper = load_settings(args.config, preset=args.preset)
    if args.set:
        config = config.replace(**parse_overrides(args.set))
    if args.top_k is not None:
        config = config.replace(top_k=args.top_k)
    return config, gripper


def detect(args: argparse.Namespace) -> int:
    """``skelgrasp detect``: every frame given, one JSON line each; exit status 2 when one
    was unusable.

    Returns
    -------
    int
        The exit status: 0, or 2 when a frame was unusable.
    """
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
    overlays = _overlay_folder(args.overlay)
    outputs = _outputs(args, frame_sources, overlays)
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
            run = DetectRun(args.strategy, config, gripper, out, overlays, args.repeat,
                            workspace=workspace, support=support, camera_pose=camera_pose)
            for _ in run_detect(sources, run, on_error=report,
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


def view_port(args: argparse.Namespace) -> int | None:
    """The live view's port, or None without ``--view``."""
    if not args.view:
        return None
    if not 0 <= args.view_port <= 65535:
        raise InputError(f"--view-port must be a port number (0 to 65535), got "
                         f"{args.view_port}")
    return int(args.view_port)


def _open_view(args: argparse.Namespace, config: DetectorConfig, gripper: GripperSpec
               ) -> LiveView | None:
    port = view_port(args)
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
            check_interrupt()
    except KeyboardInterrupt:
        pass


def live(args: argparse.Namespace) -> int:
    """``skelgrasp live``: a RealSense camera's (or its recording's) frames as they come."""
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
    overlays = _overlay_folder(args.overlay)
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

        run = DetectRun(args.strategy, config, gripper, Path(args.out) if args.out else None,
                        overlays,
                        workspace=workspace, support=support, camera_pose=camera_pose)
        records = run_detect(sources(), run, on_error=report, on_result=done, outputs=outputs)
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
    result_bag = ResultBag(args.out_bag, gripper=gripper, finger_depth_m=config.depth_threshold_m,
                           camera_pose=camera_pose)

    def on_result(source: Any, frame: Frame, detection: Detection,
                  record: dict[str, Any]) -> None:
        if isinstance(source, BagFrame):
            result_bag.add(source, topics[0], detection, record, frame)

    return itertools.chain(sources, frames), result_bag, on_result


def ros(args: argparse.Namespace, ros_args: list[str]) -> int:
    """``skelgrasp ros``: the ROS 1 node, with ROS's own arguments (``name:=value``)."""
    from skelgrasp.ros.node import NodeSettings, run_node

    config, gripper = _settings(args)
    camera_pose = read_camera_pose(args.camera_pose) if args.camera_pose else None
    workspace, support = load_cell(args.config, camera_pose)
    return run_node(NodeSettings(config=config, gripper=gripper, strategy=args.strategy,
                                 workspace=workspace, support=support,
                                 camera_pose=camera_pose, view_port=view_port(args)),
                    ros_args)


def demo(args: argparse.Namespace) -> int:
    """``skelgrasp demo``: the embedded sample frames, their overlays and JSON lines."""
    config, gripper = _settings(args)
    out = Path(args.out)
    sources = [FrameSource(label=str(p), folder=p) for p in sample_frames()]
    out.mkdir(parents=True, exist_ok=True)
    run = DetectRun(args.strategy, config, gripper, out / "detections.jsonl", out)
    for record in run_detect(sources, run):
        grasp = record["grasp"]
        where = (f"grasp at px ({grasp['center_px'][0]:.0f}, {grasp['center_px'][1]:.0f}), "
                 f"angle {grasp['angle_rad']:+.2f} rad, z {grasp['position_m'][2]:.3f} m"
                 if grasp else record["reason"])
        print(f"{Path(record['frame']).name:>10}: {where}  "
              f"({record['timings_ms']['total']:.1f} ms)")
    print(f"overlays and detections.jsonl written to {out}/")
    return EXIT_OK
