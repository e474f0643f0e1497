"""Whether two versions of the detector give the same detections on the speed frames.

A change meant only to make the detector faster should leave every detection as it was.
``--save FILE`` writes a fingerprint of every default frame of ``benchmarks/speed.py``, for
every strategy and ``top_k`` 1 and 3: the reason, each grasp's rectangle, pose, opening and
score, each object's mask, and its candidates' verdicts, rectangles and scores, and the
view's cell flags and heights. ``--compare FILE`` makes the same fingerprint with the code
as it is now and prints what differs; it exits 1 when anything does. Masks and flags are
compared exactly, heights to 10 um, other floats to six decimals (a float sum taken in
another order may differ in its last bits).

    python benchmarks/same_detections.py --save before.json   # on the old commit
    python benchmarks/same_detections.py --compare before.json  # on the new one
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from speed import default_frames
from tqdm import tqdm

from skelgrasp import DetectorConfig, GraspDetector
from skelgrasp.strategies import STRATEGIES
from skelgrasp.types import Detection, Grasp


def _digest(*arrays: np.ndarray) -> str:
    """A short hash of the arrays' bytes (after rounding, for floats)."""
    h = hashlib.sha1()
    for array in arrays:
        h.update(np.ascontiguousarray(array).tobytes())
    return h.hexdigest()[:16]


def _grasp(grasp: Grasp) -> list[float]:
    pose = grasp.pose
    return [round(float(v), 6) for v in (*grasp.rect.center_px, grasp.rect.angle_rad,
                                         *pose.position_m, *pose.orientation_xyzw,
                                         pose.opening_m, grasp.score)]


def fingerprint(detection: Detection) -> dict[str, Any]:
    """What must stay the same, for one detection."""
    out: dict[str, Any] = {
        "reason": detection.reason,
        "grasps": [_grasp(g) for g in detection.grasps],
        "objects": [{
            "mask": _digest(o.mask),
            "best": o.best,
            "candidates": _digest(o.candidates.verdicts,
                                  np.round(o.candidates.rects, 6),
                                  np.round(o.candidates.score, 6)),
        } for o in detection.objects],
    }
    view = detection.view
    if view is not None:
        out["view"] = {
            "shape": list(view.objects.shape),
            "flags": _digest(view.objects, view.workspace, view.filled, view.shadowed),
            "heights": _digest(np.round(np.nan_to_num(view.height_m), 5)),
        }
    return out


def fingerprints() -> dict[str, Any]:
    """Every default frame, strategy and ``top_k`` 1 and 3."""
    frames, _ = default_frames()
    out = {}
    for frame in tqdm(frames, desc="detections", unit="frame"):
        loaded = frame.load()
        for strategy in STRATEGIES:
            for top_k in (1, 3):
                detector = GraspDetector(loaded.intrinsics, strategy=strategy,
                                         config=DetectorConfig(top_k=top_k))
                out[f"{frame.name} {strategy} top_k={top_k}"] = fingerprint(
                    detector.detect(loaded.depth_m))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--save", type=Path, metavar="FILE")
    group.add_argument("--compare", type=Path, metavar="FILE")
    args = parser.parse_args()
    if args.compare is not None and not args.compare.is_file():
        print(f"same_detections: {args.compare}: no such file", file=sys.stderr)
        return 2
    now = fingerprints()
    if args.save is not None:
        args.save.write_text(json.dumps(now, indent=1) + "\n")
        print(f"{len(now)} detections written to {args.save}")
        return 0
    before = json.loads(args.compare.read_text())
    differ = [key for key in sorted(set(before) | set(now)) if before.get(key) != now.get(key)]
    for key in differ:
        parts = sorted(k for k in set(before.get(key, {})) | set(now.get(key, {}))
                       if before.get(key, {}).get(k) != now.get(key, {}).get(k))
        print(f"differs: {key} ({', '.join(parts)})")
    print(f"{len(now)} detections compared, {len(differ)} differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
