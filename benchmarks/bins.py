"""Grasps in totes as bin-picking cells' cameras see them, on rendered frames with exact truth.

A tote (walls 8 to 15 cm, 30 to 40 cm across, turned up to 17 degrees) on the table holds one
of ``accuracy.py``'s piles (6 to 10 objects, the ``piles`` set), or a dense pile of 15 to 30
(the ``dense`` set): boxes, flat packages 1 to 3 cm thick, slim boxes, cans standing and lying
and balls, each dropped at a random spot inside the walls onto what lies there (its base at
the highest top under its footprint, no higher than the rim), so that they touch, overlap and
stack. Two cameras as Dex-Net's data use them: a PhoXi (516 x 386, f = 552.5 px, GQ-CNN's
calibration) and a Primesense (640 x 480, f = 525 px), 0.6 to 0.85 m above the table, tilted
0 to 25 degrees; each frame clean and with Kinect-like noise. A grasp counts when, seen by a
camera straight above the tote, its centre lies on an object of the pile (not a wall, not the
floor) and step 4 passes there on the noise-free render with that object's true mask, fingers
clear by 2.5 cm (``accuracy.correct``). A tote frame always holds an object, so "no grasp" is
a miss. A dense frame also says whether the grasped object is in the pile's top layer (nothing
lies on it) and whether it is the highest, and judges the detector's five best grasps
(``top_k = 5``) the same way: how many are correct, on how many distinct objects. Writes
``results/bins.json`` (running one set keeps the other's entries there).

    python benchmarks/bins.py [--scenes 20] [--dense 20] [--set all|piles|dense]
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TypeVar

import numpy as np
from accuracy import correct  # noqa: E402
from tqdm import tqdm

from skelgrasp import DetectorConfig, GraspDetector  # noqa: E402
from skelgrasp.synthetic import (  # noqa: E402
    PHOXI,
    Box,
    Cylinder,
    Primitive,
    RenderedScene,
    Sphere,
    add_noise,
    clutter_scene,
    render,
    render_posed,
    seen_from_above,
    tilted_camera,
    tote,
)
from skelgrasp.types import KINECT_V1, Grasp  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "bins.json"
CAMERAS = {"phoxi": PHOXI,
           "primesense": KINECT_V1}  # the Primesense sensor inside the Kinect v1
TOP_K = 5
GRID_STEP_M = 0.002
"""Cell of a dense pile's height map (metres)."""
WALL_GAP_M = 0.003
"""Nearest an object of a dense pile comes to a wall's inner face (metres)."""
FULL_TRIES = 500
"""Spots tried in a row for one object before a dense pile's tote counts as full."""

P = TypeVar("P", bound=Primitive)


def turned(obj: P, yaw: float) -> P:
    """A solid turned by ``yaw`` about the table's centre."""
    c, s = math.cos(yaw), math.sin(yaw)
    return replace(obj, x=c * obj.x - s * obj.y, y=s * obj.x + c * obj.y, yaw=obj.yaw + yaw)


def dense_object(rng: np.random.Generator) -> Primitive:
    """One object of a dense pile, at the tote's centre (sizes in metres)."""
    kind = rng.choice(["box", "box", "package", "package", "slim", "slim", "can",
                       "lying_can", "lying_can", "ball"])
    yaw = float(rng.uniform(-math.pi / 2, math.pi / 2))
    if kind == "box":
        return Box(x=0.0, y=0.0, yaw=yaw, lx=float(rng.uniform(0.05, 0.12)),
                   ly=float(rng.uniform(0.03, 0.07)), h=float(rng.uniform(0.03, 0.07)))
    if kind == "package":  # a flat package: a carton, a padded envelope
        return Box(x=0.0, y=0.0, yaw=yaw, lx=float(rng.uniform(0.08, 0.16)),
                   ly=float(rng.uniform(0.05, 0.09)), h=float(rng.uniform(0.01, 0.03)))
    if kind == "slim":  # a slim box: toothpaste, a pencil case
        return Box(x=0.0, y=0.0, yaw=yaw, lx=float(rng.uniform(0.08, 0.16)),
                   ly=float(rng.uniform(0.02, 0.035)), h=float(rng.uniform(0.02, 0.04)))
    if kind == "can":
        return Cylinder(x=0.0, y=0.0, radius=float(rng.uniform(0.02, 0.04)),
                        h=float(rng.uniform(0.05, 0.12)))
    if kind == "lying_can":
        return Cylinder(x=0.0, y=0.0, yaw=yaw, radius=float(rng.uniform(0.015, 0.035)),
                        h=float(rng.uniform(0.06, 0.14)), upright=False)
    return Sphere(x=0.0, y=0.0, radius=float(rng.uniform(0.02, 0.04)))


def dense_pile(seed: int, inner_m: float, wall_h_m: float
               ) -> tuple[list[Primitive], list[bool]]:
    """15 to 30 objects dropped into a tote of half-width ``inner_m`` (its own frame): each at
    a random spot with its footprint inside the walls, its base on the highest top under its
    footprint, its top no higher than the rim ``wall_h_m``; fewer where the tote is full
    first (no spot in ``FULL_TRIES`` tries). Also whether something lies on each (the ones
    that nothing does are the pile's top layer). Deterministic for a seed."""
    rng = np.random.default_rng(seed)
    count = int(rng.integers(15, 31))
    # The map reaches past the walls by more than any object's reach, so that a footprint
    # across a wall is seen.
    axis = np.arange(-inner_m - 0.1, inner_m + 0.1 + GRID_STEP_M / 2, GRID_STEP_M)
    gx, gy = np.meshgrid(axis, axis)
    heights = np.zeros_like(gx)
    owner = np.full(gx.shape, -1)  # the object whose top each cell shows, -1: the floor
    placed: list[Primitive] = []
    covered: list[bool] = []
    tries = 0
    while len(placed) < count and tries < FULL_TRIES:
        tries += 1
        spot = rng.uniform(-inner_m, inner_m, size=2)
        obj = replace(dense_object(rng), x=float(spot[0]), y=float(spot[1]))
        # Only the cells within its reach (a whole map's footprint is a millisecond a try).
        lo = np.floor((spot - obj.reach - axis[0]) / GRID_STEP_M).astype(int) - 1
        hi = np.ceil((spot + obj.reach - axis[0]) / GRID_STEP_M).astype(int) + 2
        near = (slice(lo[1], hi[1]), slice(lo[0], hi[0]))
        cells = obj.footprint(gx[near], gy[near])
        inside = np.abs(np.stack([gx[near][cells], gy[near][cells]])) <= inner_m - WALL_GAP_M
        if not inside.all():
            continue
        obj = replace(obj, base=float(heights[near][cells].max()))
        if obj.base + obj.height > wall_h_m:
            continue
        for under in np.unique(owner[near][cells]):
            if under >= 0:
                covered[under] = True
        heights[near][cells] = obj.base + obj.height
        owner[near][cells] = len(placed)
        placed.append(obj)
        covered.append(False)
        tries = 0
    if len(placed) < 15:
        raise RuntimeError(f"dense_pile({seed}) placed only {len(placed)} objects")
    return placed, covered


def tote_camera(rng: np.random.Generator) -> tuple[float, float, float, float, float]:
    """A frame's tilt (degrees), table distance (m), tote yaw (rad), half-width and wall
    height (m), drawn in this order."""
    tilt_deg = float(rng.uniform(0, 25))
    table_z = float(rng.uniform(0.6, 0.85))
    yaw = float(rng.uniform(-0.3, 0.3))
    return (tilt_deg, table_z, yaw, float(rng.uniform(0.15, 0.2)),
            float(rng.uniform(0.08, 0.15)))


def judged(grasp: Grasp | None, rotation: np.ndarray, centre: np.ndarray,
           above: RenderedScene, objects: int) -> tuple[int | None, bool]:
    """The label under a grasp seen from above (None for no grasp, 0 off the render) and
    whether it is correct: on one of the pile's ``objects`` (labels ``1..objects``; the walls
    come after) and passing step 4 there on the truth."""
    if grasp is None:
        return None, False
    grasp = replace(grasp, rect=seen_from_above(grasp, rotation, centre, above))
    x, y = (int(round(v)) for v in grasp.rect.center_px)
    inside = 0 <= x < above.intrinsics.width and 0 <= y < above.intrinsics.height
    label = int(above.labels[y, x]) if inside else 0
    return label, bool(label) and label <= objects and correct(above, above, grasp)


def pile_frames(scenes: int) -> list[dict]:
    """The ``piles`` set: ``accuracy.py``'s piles ``0..scenes-1`` in a tote, each camera."""
    rng = np.random.default_rng(0)
    rows = []
    cases = [(camera, k) for camera in CAMERAS for k in range(scenes)]
    for camera, k in tqdm(cases, desc="bins", unit="tote"):
        tilt_deg, table_z, yaw, inner_m, wall_h_m = tote_camera(rng)
        walls = [turned(b, yaw) for b in tote(inner_m, wall_h_m)]
        pile = clutter_scene(k).objects
        rotation, centre = tilted_camera(math.radians(tilt_deg), table_z)
        seen = render_posed(list(pile) + walls, rotation, centre, CAMERAS[camera], table_z)
        above = render(list(pile) + walls, CAMERAS[camera], table_z)
        for noise in (False, True):
            observed = add_noise(seen, k) if noise else seen
            detection = GraspDetector(seen.intrinsics).detect(observed.depth)
            label, ok = judged(detection.grasp, rotation, centre, above, len(pile))
            rows.append({"camera": camera, "scene": k, "noise": noise,
                         "tilt_deg": round(tilt_deg, 1), "table_m": round(table_z, 3),
                         "correct": ok, "on_wall": label is not None and label > len(pile),
                         "reason": detection.reason})
    return rows


@dataclass(frozen=True)
class DenseTote:
    """One frame of the ``dense`` set: its pile (and which of it lies under others), the
    camera's pose and tilt, the frame as seen and the render straight above."""

    camera: str
    seed: int
    tilt_deg: float
    table_z: float
    pile: list[Primitive]
    covered: list[bool]
    rotation: np.ndarray
    centre: np.ndarray
    seen: RenderedScene
    above: RenderedScene


def dense_cases(scenes: int) -> list[tuple[str, int, tuple[float, ...]]]:
    """The ``dense`` set's frames before rendering: ``(camera, pile seed, the tote and
    camera drawn for it)``, pile seeds ``0..scenes-1`` for the PhoXi, ``scenes..`` for the
    Primesense, drawn in that order from one generator."""
    rng = np.random.default_rng(1)
    return [(camera, k + scenes * index, tote_camera(rng))
            for index, camera in enumerate(CAMERAS) for k in range(scenes)]


def dense_tote(camera: str, seed: int, drawn: tuple[float, ...]) -> DenseTote:
    """One case of :func:`dense_cases`, rendered."""
    tilt_deg, table_z, yaw, inner_m, wall_h_m = drawn
    pile, covered = dense_pile(seed, inner_m, wall_h_m)
    pile = [turned(o, yaw) for o in pile]
    walls = [turned(b, yaw) for b in tote(inner_m, wall_h_m)]
    rotation, centre = tilted_camera(math.radians(tilt_deg), table_z)
    seen = render_posed(pile + walls, rotation, centre, CAMERAS[camera], table_z)
    above = render(pile + walls, CAMERAS[camera], table_z)
    return DenseTote(camera=camera, seed=seed, tilt_deg=tilt_deg, table_z=table_z, pile=pile,
                     covered=covered, rotation=rotation, centre=centre, seen=seen, above=above)


def dense_frames(scenes: int) -> list[dict]:
    """The ``dense`` set (:func:`dense_cases`), each clean and noisy, judged at the
    detector's default and with its five best grasps."""
    rows = []
    five = DetectorConfig().replace(top_k=TOP_K)
    for case in tqdm(dense_cases(scenes), desc="bins dense", unit="tote"):
        frame = dense_tote(*case)
        camera, seed, tilt_deg, table_z = frame.camera, frame.seed, frame.tilt_deg, frame.table_z
        pile, covered, rotation, centre = frame.pile, frame.covered, frame.rotation, frame.centre
        seen, above = frame.seen, frame.above
        tops = np.array([o.base + o.height for o in pile])
        visible = int(np.isin(np.arange(1, len(pile) + 1), above.labels).sum())
        for noise in (False, True):
            observed = add_noise(seen, seed) if noise else seen
            detection = GraspDetector(seen.intrinsics).detect(observed.depth)
            label, ok = judged(detection.grasp, rotation, centre, above, len(pile))
            on_pile = label is not None and 0 < label <= len(pile)
            grasped = ("none" if label is None else "floor" if label == 0
                       else "object" if on_pile else "wall")
            many = GraspDetector(seen.intrinsics, config=five).detect(observed.depth)
            labels_ok = [judged(g, rotation, centre, above, len(pile)) for g in many.grasps]
            rows.append({
                "camera": camera, "seed": seed, "noise": noise,
                "tilt_deg": round(tilt_deg, 1), "table_m": round(table_z, 3),
                "objects": len(pile), "visible": visible,
                "top_layer_objects": covered.count(False),
                "correct": ok, "on_wall": grasped == "wall", "grasped": grasped,
                "object_height_m": round(pile[label - 1].height, 3) if on_pile else None,
                "object_base_m": round(pile[label - 1].base, 3) if on_pile else None,
                "top_layer": on_pile and not covered[label - 1],
                "highest": on_pile and bool(tops[label - 1] >= tops.max()),
                "reason": detection.reason,
                "top5_grasps": len(many.grasps),
                "top5_correct": sum(g_ok for _, g_ok in labels_ok),
                "top5_objects": len({lb for lb, _ in labels_ok if 0 < lb <= len(pile)}),
                "top5_on_wall": sum(lb > len(pile) for lb, _ in labels_ok)})
    return rows


def summarised(rows: list[dict], dense: bool) -> dict[str, dict[str, int]]:
    """Counts per camera and noise: ``phoxi/clean`` (piles) or ``phoxi/dense-clean``."""
    summary = {}
    for camera in CAMERAS:
        for noise in (False, True):
            picked = [r for r in rows if r["camera"] == camera and r["noise"] == noise]
            key = f"{camera}/{'dense-' if dense else ''}{'noise' if noise else 'clean'}"
            summary[key] = {"correct": sum(r["correct"] for r in picked), "frames": len(picked),
                            "on_wall": sum(r["on_wall"] for r in picked)}
            if dense:
                summary[key] |= {
                    "on_floor": sum(r["grasped"] == "floor" for r in picked),
                    "no_grasp": sum(r["grasped"] == "none" for r in picked),
                    "objects": sum(r["objects"] for r in picked),
                    "on_top_layer": sum(r["top_layer"] for r in picked),
                    "on_highest": sum(r["highest"] for r in picked),
                    **{k: sum(r[k] for r in picked) for k in
                       ("top5_grasps", "top5_correct", "top5_objects", "top5_on_wall")}}
    return summary


def where(row: dict) -> str:
    """Where a dense frame's grasp is, in words."""
    if row["grasped"] != "object":
        return f"the {row['grasped']}"
    return (f"an object {100 * row['object_height_m']:.1f} cm high on "
            f"{100 * row['object_base_m']:.1f} cm")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=20, help="totes per camera (piles)")
    parser.add_argument("--dense", type=int, default=20, help="dense totes per camera")
    parser.add_argument("--set", choices=("all", "piles", "dense"), default="all",
                        help="which frames to run; the other set's results are kept")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    old = json.loads(args.out.read_text()) if args.out.exists() else {}
    summary = {k: v for k, v in old.get("summary", {}).items()
               if ("dense-" in k) == (args.set == "piles")}
    results = {"frames": old.get("frames", []), "dense_frames": old.get("dense_frames", [])}
    if args.set in ("all", "piles"):
        results["frames"] = pile_frames(args.scenes)
        summary |= summarised(results["frames"], dense=False)
    if args.set in ("all", "dense"):
        results["dense_frames"] = dense_frames(args.dense)
        summary |= summarised(results["dense_frames"], dense=True)
    summary = dict(sorted(summary.items(), key=lambda kv: ("dense-" in kv[0], kv[0])))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"summary": summary, **results}, indent=2) + "\n")
    print("| camera | correct | on a wall |")
    print("|---|---|---|")
    for key, s in summary.items():
        if "dense-" not in key:
            print(f"| {key} | {s['correct']}/{s['frames']} | {s['on_wall']} |")
    print(f"\n| camera | correct | on a wall, the floor, no grasp | objects | on the top layer "
          f"| on the highest | top-{TOP_K}: grasps, correct, objects they are on |")
    print("|---|---|---|---|---|---|---|")
    for key, s in summary.items():
        if "dense-" in key:
            print(f"| {key} | {s['correct']}/{s['frames']} | {s['on_wall']}, {s['on_floor']}, "
                  f"{s['no_grasp']} | {s['objects']} | {s['on_top_layer']} | {s['on_highest']} "
                  f"| {s['top5_grasps']}, {s['top5_correct']}, {s['top5_objects']} |")
    for r in results["frames"]:
        if not r["correct"]:
            print(f"miss: {r['camera']} tote {r['scene']} {'noise' if r['noise'] else 'clean'} "
                  f"(tilt {r['tilt_deg']} deg, table {r['table_m']} m): {r['reason']}")
    for r in results["dense_frames"]:
        if not r["correct"]:
            print(f"miss: {r['camera']} dense {r['seed']} {'noise' if r['noise'] else 'clean'} "
                  f"({r['objects']} objects, tilt {r['tilt_deg']} deg, table {r['table_m']} m): "
                  f"on {where(r)}, {r['reason']}")
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
