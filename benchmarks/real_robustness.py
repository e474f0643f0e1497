"""The real frames of ``tests/data/real`` changed as other cells and sensors would show them.

Each object-bearing frame is mirrored, turned, cropped, resampled to half and double its
resolution, given more depth noise, pixels lost at random (3, 8 and 15 %) and in blobs,
inpainted, rounded to millimetres, and crossed by a bar entering from an image border 15 or
30 cm in front of all it covers (a robot's arm). The grasp is plausible when
its centre lies in a hand-labelled object box (moved with the frame) and not on the bar.
Prints a table (Y plausible, n no grasp, X a grasp elsewhere) and writes
``benchmarks/results/real_robustness.json``.

    python benchmarks/real_robustness.py
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from test_real import OBJECTS, read  # noqa: E402

from skelgrasp import GraspDetector  # noqa: E402
from skelgrasp.types import CameraIntrinsics  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "real_robustness.json"

Boxes = list[list[float]]
Change = Callable[[np.ndarray, CameraIntrinsics, Boxes],
                  tuple[np.ndarray, CameraIntrinsics, Boxes, np.ndarray | None]]
"""depth, camera, boxes -> the changed ones, and the bar's pixels (None without a bar)."""


def mirrored(depth, camera, boxes):
    w = camera.width
    return (depth[:, ::-1].copy(),
            CameraIntrinsics(w, camera.height, camera.fx, camera.fy, w - 1 - camera.cx,
                             camera.cy),
            [[w - 1 - x1, y0, w - 1 - x0, y1] for x0, y0, x1, y1 in boxes], None)


def upside_down(depth, camera, boxes):
    h = camera.height
    return (depth[::-1].copy(),
            CameraIntrinsics(camera.width, h, camera.fx, camera.fy, camera.cx,
                             h - 1 - camera.cy),
            [[x0, h - 1 - y1, x1, h - 1 - y0] for x0, y0, x1, y1 in boxes], None)


def turned(depth, camera, boxes):
    """A quarter turn (the image transposed)."""
    return (depth.T.copy(),
            CameraIntrinsics(camera.height, camera.width, camera.fy, camera.fx, camera.cy,
                             camera.cx),
            [[y0, x0, y1, x1] for x0, y0, x1, y1 in boxes], None)


def half(depth, camera, boxes):
    return (depth[::2, ::2].copy(),
            CameraIntrinsics(camera.width // 2, camera.height // 2, camera.fx / 2,
                             camera.fy / 2, camera.cx / 2, camera.cy / 2),
            [[v / 2 for v in box] for box in boxes], None)


def double(depth, camera, boxes):
    return (np.repeat(np.repeat(depth, 2, axis=0), 2, axis=1),
            CameraIntrinsics(camera.width * 2, camera.height * 2, camera.fx * 2,
                             camera.fy * 2, camera.cx * 2 + 0.5, camera.cy * 2 + 0.5),
            [[v * 2 for v in box] for box in boxes], None)


def cropped(depth, camera, boxes):
    """A tenth off every side."""
    h, w = depth.shape
    y, x = h // 10, w // 10
    return (depth[y:h - y, x:w - x].copy(),
            CameraIntrinsics(w - 2 * x, h - 2 * y, camera.fx, camera.fy, camera.cx - x,
                             camera.cy - y),
            [[x0 - x, y0 - y, x1 - x, y1 - y] for x0, y0, x1, y1 in boxes], None)


def noisier(depth, camera, boxes):
    """Kinect-like axial noise on top of the sensor's own."""
    out, ok = depth.copy(), depth > 0
    noise = np.random.default_rng(1).normal(size=int(ok.sum()))
    out[ok] += (noise * 0.0024 * depth[ok] ** 2).astype(out.dtype)
    return out, camera, boxes, None


def dropouts(share: float, seed: int) -> Change:
    def change(depth, camera, boxes):
        out = depth.copy()
        out[np.random.default_rng(seed).random(depth.shape) < share] = 0.0
        return out, camera, boxes, None
    return change


def blobs(depth, camera, boxes):
    """40 holes of 2 to 8 pixels' radius."""
    out, rng = depth.copy(), np.random.default_rng(3)
    for _ in range(40):
        y, x = int(rng.integers(0, depth.shape[0])), int(rng.integers(0, depth.shape[1]))
        cv2.circle(out, (x, y), int(rng.integers(2, 8)), 0.0, -1)
    return out, camera, boxes, None


def inpainted(depth, camera, boxes):
    """Every hole filled (Navier-Stokes), as Dex-Net's frames are."""
    return (cv2.inpaint(depth, (depth <= 0).astype(np.uint8), 3, cv2.INPAINT_NS), camera,
            boxes, None)


def millimetres(depth, camera, boxes):
    return (np.round(depth * 1000) / 1000).astype(np.float32), camera, boxes, None


def bar(side: str, at: float, nearer_m: float) -> Change:
    """A 40 pixel wide bar from the ``side`` border, a third of the image long, at ``at``
    of the border's length, ``nearer_m`` nearer than the nearest point it covers (in front
    of all it hides, as an arm is)."""
    def change(depth, camera, boxes):
        h, w = depth.shape
        pixels = np.zeros(depth.shape, dtype=bool)
        if side in ("top", "bottom"):
            x = int(at * w)
            rows = slice(0, h // 3) if side == "top" else slice(h - h // 3, h)
            pixels[rows, max(0, x - 20):x + 20] = True
        else:
            y = int(at * h)
            cols = slice(0, w // 3) if side == "left" else slice(w - w // 3, w)
            pixels[max(0, y - 20):y + 20, cols] = True
        out = depth.copy()
        out[pixels] = depth[pixels & (depth > 0)].min() - nearer_m
        return out, camera, boxes, pixels
    return change


CHANGES: dict[str, Change] = {
    "as recorded": lambda d, c, b: (d, c, b, None),
    "mirrored": mirrored, "upside down": upside_down, "turned": turned,
    "half resolution": half, "double resolution": double, "cropped": cropped,
    "noisier": noisier, "3 % lost (seed 2)": dropouts(0.03, 2),
    "3 % lost (seed 5)": dropouts(0.03, 5), "8 % lost (seed 2)": dropouts(0.08, 2),
    "8 % lost (seed 5)": dropouts(0.08, 5), "15 % lost (seed 2)": dropouts(0.15, 2),
    "15 % lost (seed 5)": dropouts(0.15, 5), "holes": blobs, "inpainted": inpainted,
    "millimetres": millimetres,
    **{f"bar {side} {at:g}, {near * 100:.0f} cm": bar(side, at, near)
       for side in ("top", "bottom", "left", "right") for at in (0.3, 0.5, 0.7)
       for near in (0.15, 0.3)},
}


def verdict(detection, boxes: Boxes, bar_px: np.ndarray | None) -> str:
    if detection.grasp is None:
        return "n"
    x, y = detection.grasp.rect.center_px
    on_box = any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in boxes)
    row, col = int(round(y)), int(round(x))
    on_bar = (bar_px is not None and 0 <= row < bar_px.shape[0]
              and 0 <= col < bar_px.shape[1] and bar_px[row, col])
    return "Y" if on_box and not on_bar else "X"


def main() -> None:
    names = [name for name, boxes in sorted(OBJECTS.items()) if boxes]
    table: dict[str, dict[str, str]] = {}
    for change_name, change in CHANGES.items():
        row = {}
        for name in names:
            frame = read(name)
            depth, camera, boxes, bar_px = change(frame.depth_m.astype(np.float32),
                                                  frame.intrinsics, OBJECTS[name])
            row[name] = verdict(GraspDetector(camera).detect(depth), boxes, bar_px)
        table[change_name] = row
        print(f"{change_name:24s} {' '.join(row.values())}", flush=True)
    plausible = sum(v == "Y" for row in table.values() for v in row.values())
    total = len(table) * len(names)
    print(f"plausible: {plausible} / {total}; frames: {', '.join(names)}")
    RESULTS.write_text(json.dumps({"frames": names, "plausible": plausible, "total": total,
                                   "verdicts": table}, indent=1) + "\n")
    print(f"written to {RESULTS}")


if __name__ == "__main__":
    main()
