"""What the ROS and bag tests share: their optional parts, the sample frames, detect's lines."""

from __future__ import annotations

import json
from pathlib import Path

from helpers.optional import require
from skelgrasp.cli import main
from skelgrasp.io import read_frame
from skelgrasp.samples import sample_frames

VOLATILE = ("frame", "timings_ms")
"""The fields of a JSON line that name where a frame came from or how long it took."""


def require_ros():
    """rospy and Debian's ROS 1 tools, or skip/fail (see :func:`require`)."""
    require("rospy", "needs Debian's ROS 1 (make test installs it as root)")
    require("rosbag", "needs Debian's python3-rosbag (make test installs it as root)")
    require("rosgraph", "needs Debian's ROS 1 (make test installs it as root)")


def require_rosbags():
    require("rosbags", "needs the ros extra (pip install 'skelgrasp[ros]')")


def samples():
    """``(name, Frame)`` of each sample frame."""
    return [(p.name, read_frame(p)) for p in sample_frames()]


def stable(record: dict) -> dict:
    """A JSON line without its frame name and timings."""
    return {k: v for k, v in record.items() if k not in VOLATILE}


def detect_lines(argv: list, tmp_path: Path, name: str = "out.jsonl") -> tuple[int, list[dict]]:
    """``skelgrasp detect ARGV --out FILE``'s status and lines."""
    out = tmp_path / name
    code = main(["detect", *[str(a) for a in argv], "--out", str(out)])
    lines = [json.loads(line) for line in out.read_text().splitlines()] if out.exists() else []
    return code, lines


def folder_lines(tmp_path: Path) -> list[dict]:
    """``skelgrasp detect`` on the sample frame folders."""
    code, lines = detect_lines(sample_frames(), tmp_path, "folders.jsonl")
    assert code == 0
    return lines
