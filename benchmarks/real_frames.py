"""The detector on the real frames of ``tests/data/real``: where each grasp lands, and a picture.

For every frame: the grasp's camera pixel, whether it lies on a hand-labelled object
(``tests/data/real/objects.json``; empty frames must get none), the support's tilt and the
time. Writes ``benchmarks/results/real_frames.json`` and ``docs/real_frames.png`` (each frame
with its grasp, on the colour image where ``--colour`` names the folder of the original
recordings, else on the depth), and prints a table.

    python benchmarks/real_frames.py [--colour ../shared/real]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from test_real import OBJECTS, read  # noqa: E402

from skelgrasp import GraspDetector  # noqa: E402
from skelgrasp.viz import CHOSEN, depth_image, draw_rect  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "real_frames.json"
PICTURE = ROOT / "docs" / "real_frames.png"


def colour_of(name: str, folder: Path | None, shape: tuple[int, int]) -> np.ndarray | None:
    """The frame's colour image from the original recordings, if there is one."""
    if folder is None:
        return None
    group, stem = name.split("/")
    if group == "arc-bin":
        image = cv2.imread(str(folder / group / f"{stem}.color.png"))
        return None if image is None else image[..., ::-1].copy()
    pcd = folder / group / f"{stem}.pcd"
    if pcd.exists():
        from skelgrasp.io import frame_from_cloud

        rgb = frame_from_cloud(pcd).rgb
        return None if rgb is None or rgb.shape[:2] != shape else rgb
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--colour", type=Path, help="folder of the original recordings")
    args = parser.parse_args()
    rows, tiles = [], []
    for name in sorted(OBJECTS):
        frame = read(name)
        detection = GraspDetector(frame.intrinsics).detect(frame.depth_m)
        boxes = OBJECTS[name]
        grasp = detection.grasp
        if grasp is None:
            hit = not boxes
        else:
            x, y = grasp.rect.center_px
            hit = any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in boxes)
        view = detection.view
        rows.append({
            "frame": name, "objects": len(boxes), "reason": detection.reason,
            "grasp_px": None if grasp is None else list(grasp.rect.center_px),
            "correct": hit,
            "tilt_deg": None if view is None else math.degrees(view.support.tilt_rad),
            "total_ms": detection.timings_ms["total"]})
        image = colour_of(name, args.colour, frame.depth_m.shape)
        image = depth_image(frame.depth_m) if image is None else image
        for x0, y0, x1, y1 in boxes:
            cv2.rectangle(image, (x0, y0), (x1, y1), (255, 255, 255), 1)
        if grasp is not None:
            draw_rect(image, grasp.rect, CHOSEN, 3)
        text = f"{name.split('/')[1][:28]}: {'ok' if hit else 'WRONG'} ({detection.reason})"
        cv2.putText(image, text, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 3)
        cv2.putText(image, text, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1)
        tiles.append(cv2.resize(image, (480, 360), interpolation=cv2.INTER_AREA))
    while len(tiles) % 3:
        tiles.append(np.zeros_like(tiles[0]))
    grid = np.concatenate([np.concatenate(tiles[i:i + 3], axis=1)
                           for i in range(0, len(tiles), 3)], axis=0)
    PICTURE.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(PICTURE), grid[..., ::-1])
    correct = sum(r["correct"] for r in rows)
    RESULTS.write_text(json.dumps({"correct": correct, "frames": rows}, indent=2) + "\n")
    print("| frame | objects | grasp (px) | on an object / none when empty | tilt | ms |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        where = ("none" if r["grasp_px"] is None
                 else f"({r['grasp_px'][0]:.0f}, {r['grasp_px'][1]:.0f})")
        tilt = "-" if r["tilt_deg"] is None else f"{r['tilt_deg']:.1f}"
        print(f"| {r['frame']} | {r['objects']} | {where} | {'yes' if r['correct'] else 'NO'} "
              f"| {tilt} | {r['total_ms']:.1f} |")
    print(f"\n{correct} of {len(rows)} frames right; picture: {PICTURE}")


if __name__ == "__main__":
    main()
