"""The ``skelgrasp`` command line: ``detect``, ``live``, ``demo``, ``ros``, ``sim``, ``sweep``.

This module parses the arguments and dispatches: the commands are
:mod:`skelgrasp.commands` (and :mod:`skelgrasp.sim.cli` for the simulator's)."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from skelgrasp import commands
from skelgrasp.config import PRESETS
from skelgrasp.errors import InputError
from skelgrasp.runner import INTERRUPTED, on_ctrl_c
from skelgrasp.strategies import STRATEGIES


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
    """The ``skelgrasp`` command line's parser, one subcommand per task."""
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


def _add_view_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--view", action="store_true",
                        help="serve a live view for Foxglove on ws://127.0.0.1:PORT: the "
                             "depth, the overlay, the grasp's fingers in 3D, the timings "
                             "(needs pip install 'skelgrasp[view]')")
    parser.add_argument("--view-port", type=int, default=8765, metavar="PORT",
                        help="the live view's port (default 8765, Foxglove's; 0: any free)")


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default: ``sys.argv[1:]``); returns the exit status."""
    INTERRUPTED.clear()
    # Only over Python's own handler, in the main thread: a SIGINT ignored (a job in the
    # background) or handled by the caller stays as it is.
    latch = (threading.current_thread() is threading.main_thread()
             and signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    if latch:
        signal.signal(signal.SIGINT, on_ctrl_c)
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
            return commands.detect(args)
        if args.command == "ros":
            return commands.ros(args, ros_args)
        if args.command == "live":
            return commands.live(args)
        if args.command == "demo":
            return commands.demo(args)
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
        return commands.EXIT_INPUT
    except KeyboardInterrupt:
        print("skelgrasp: interrupted", file=sys.stderr)
        return commands.EXIT_INTERRUPTED
    except OSError as err:
        print(f"skelgrasp: error: {err.strerror or err}: {err.filename or ''}".rstrip(": "),
              file=sys.stderr)
        return commands.EXIT_INPUT


if __name__ == "__main__":
    sys.exit(main())
