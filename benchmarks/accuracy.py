"""Grasp accuracy of every strategy on rendered scenes with exact ground truth.

A grasp counts as correct when its centre lies on an object and its rectangle passes the
final selection on the noise-free truth: that object's true mask, the exact depth, fingers
clear by 2.5 cm (th less a margin for the sensor's noise), or by the object's height less
5 mm for an object lower than 3 cm (a 2 cm slab is held to 1.5 cm; the paper's constant th
would call every grasp on it wrong). Scenes: the five isolated shapes of the tests, 22
isolated shapes of the kinds issue 7 names (``shapes``: open tubes, rings, a nut, a
dumbbell, lying bars, slabs and plates, a flat L, a cross, a T pipe, a thin post...), built
from the renderer's primitives (a dumbbell's bar and plates are three objects to the
judge, so a finger on a plate is wrong), and a set of cluttered piles, each noise-free and
under Kinect-like noise. Writes ``benchmarks/results/accuracy.json``.

    python benchmarks/accuracy.py [--piles 20] [--seeds 5]
"""

from __future__ import annotations

import argparse
import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np
from tqdm import tqdm

from skelgrasp import DetectorConfig, GraspDetector  # noqa: E402
from skelgrasp.steps.selection import (  # noqa: E402
    VERDICTS,
    JudgementParams,
    judge_rectangles,
    object_zone,
    sample_code,
)
from skelgrasp.strategies import STRATEGIES  # noqa: E402
from skelgrasp.synthetic import (  # noqa: E402
    Box,
    Cylinder,
    LShape,
    Primitive,
    RenderedScene,
    Ring,
    Sphere,
    add_noise,
    ball_scene,
    box_scene,
    clutter_scene,
    cylinder_scene,
    l_shape_scene,
    render,
    ring_scene,
)
from skelgrasp.types import Grasp  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "accuracy.json"
ISOLATED = {"box": box_scene, "cylinder": cylinder_scene, "ball": ball_scene,
            "l_shape": l_shape_scene, "ring": ring_scene}
TH_M = 0.025
"""How far below an object's top the fingers must be clear (object lower than TH_M + 5 mm:
its height less 5 mm)."""


def _along(yaw_deg: float, distance_m: float) -> dict[str, float]:
    """``x`` and ``y`` of the point ``distance_m`` from the origin at ``yaw_deg``."""
    yaw = math.radians(yaw_deg)
    return {"x": distance_m * math.cos(yaw), "y": distance_m * math.sin(yaw)}


SHAPES: dict[str, list[Primitive]] = {
    "open_tube": [Ring(x=0.01, y=0.0, outer=0.032, inner=0.027, h=0.075)],
    "wide_tube": [Ring(x=0.0, y=0.01, outer=0.045, inner=0.040, h=0.045)],
    "flat_ring": [Ring(x=-0.01, y=0.0, outer=0.040, inner=0.028, h=0.012)],
    "nut": [Ring(x=0.0, y=-0.01, outer=0.034, inner=0.016, h=0.022)],
    "mug_body": [Ring(x=0.015, y=0.005, outer=0.040, inner=0.035, h=0.09)],
    "big_ring": [Ring(x=0.005, y=-0.01, outer=0.065, inner=0.035, h=0.05)],
    "dumbbell": [Cylinder(x=0.0, y=0.0, yaw=math.radians(20), radius=0.011, h=0.17,
                          upright=False, base=0.025),
                 *(Cylinder(**_along(20, side * 0.065), yaw=math.radians(20), radius=0.036,
                            h=0.022, upright=False) for side in (1, -1))],
    "t_pipe": [Cylinder(x=0.0, y=0.0, yaw=math.radians(30), radius=0.013, h=0.14,
                        upright=False),
               Cylinder(**_along(120, 0.0325), yaw=math.radians(120), radius=0.013,
                        h=0.065, upright=False)],
    "bar": [Cylinder(x=0.0, y=0.01, yaw=math.radians(-35), radius=0.02, h=0.15,
                     upright=False)],
    "lying_can": [Cylinder(x=0.01, y=0.0, yaw=math.radians(70), radius=0.033, h=0.10,
                           upright=False)],
    "can": [Cylinder(x=0.0, y=0.0, radius=0.035, h=0.10)],
    "post": [Cylinder(x=0.0, y=0.0, radius=0.012, h=0.12)],
    "slab_2cm": [Box(x=0.0, y=0.0, yaw=math.radians(15), lx=0.11, ly=0.075, h=0.02)],
    "plate_1cm": [Box(x=0.0, y=0.0, yaw=math.radians(-20), lx=0.09, ly=0.06, h=0.01)],
    "flat_l": [LShape(x=0.0, y=0.0, yaw=math.radians(-40), lx=0.10, ly=0.08,
                      arm_width=0.025, h=0.02)],
    "cross": [Box(x=0.0, y=0.0, yaw=math.radians(a), lx=0.13, ly=0.024, h=0.02)
              for a in (10, 100)],
    "tall_box": [Box(x=0.0, y=0.0, yaw=math.radians(25), lx=0.05, ly=0.05, h=0.15)],
    "cube": [Box(x=0.01, y=0.01, yaw=math.radians(40), lx=0.06, ly=0.06, h=0.06)],
    "box_60": [Box(x=0.01, y=-0.005, yaw=math.radians(60), lx=0.12, ly=0.06, h=0.06)],
    "block": [Box(x=0.0, y=0.0, lx=0.07, ly=0.03, h=0.045)],
    "ball_6cm": [Sphere(x=0.0, y=0.0, radius=0.03)],
    "ball_4cm": [Sphere(x=0.01, y=-0.01, radius=0.02)],
}
"""The ``shapes`` group: one scene each (several primitives are several objects)."""


def correct(scene: RenderedScene, clean: RenderedScene, grasp: Grasp | None) -> bool:
    """Whether the grasp is on an object and clear of everything on the noise-free truth."""
    if grasp is None:
        return False
    rect = grasp.rect
    x, y = (int(round(v)) for v in rect.center_px)
    label = int(clean.labels[y, x])
    if label == 0:
        return False
    mask = clean.labels == label
    height_m = clean.table_z - float(clean.depth[mask].min())
    params = JudgementParams.from_config(DetectorConfig(),
                                         depth_threshold_m=min(TH_M, height_m - 0.005))
    code = sample_code(mask, object_zone(mask, margin_px=1), clean.depth)
    verdict = judge_rectangles(
        np.array([rect.center_px]), np.array([rect.angle_rad]), np.array([rect.length_px]),
        np.array([rect.width_px]), code, clean.depth, params=params).verdict[0]
    return VERDICTS[verdict] == "valid"


def scenes(piles: int, seeds: int) -> list[tuple[str, str, RenderedScene, RenderedScene]]:
    """``(group, name, observed, truth)`` for every scene and noise seed (None = clean)."""
    out = []
    made = [("isolated", name, make()) for name, make in ISOLATED.items()]
    made += [("shapes", name, render(objects)) for name, objects in SHAPES.items()]
    made += [("clutter", f"pile{k}", clutter_scene(k)) for k in range(piles)]
    for group, name, clean in made:
        truth = render(clean.objects, clean.intrinsics, clean.table_z)
        out.append((group, f"{name}/clean", clean, truth))
        out += [(group, f"{name}/noise{s}", add_noise(clean, s), truth) for s in range(seeds)]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--piles", type=int, default=20)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    cases = scenes(args.piles, args.seeds)
    tally: dict[str, dict[str, list[int]]] = {s: defaultdict(lambda: [0, 0]) for s in STRATEGIES}
    failures: dict[str, list[str]] = {s: [] for s in STRATEGIES}
    for group, name, scene, truth in tqdm(cases, desc="accuracy", unit="scene"):
        for strategy in STRATEGIES:
            detection = GraspDetector(scene.intrinsics, strategy=strategy).detect(scene.depth)
            ok = correct(scene, truth, detection.grasp)
            for key in (group, name.split("/")[0]):
                tally[strategy][key][0] += ok
                tally[strategy][key][1] += 1
            if not ok:
                failures[strategy].append(f"{name}: {detection.reason}")
    results = {s: {k: {"correct": c, "scenes": n, "rate": c / n} for k, (c, n) in t.items()}
               for s, t in tally.items()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"results": results, "failures": failures,
                                    "piles": args.piles, "noise_seeds": args.seeds},
                                   indent=2) + "\n")
    keys = ["isolated", "shapes", "clutter", *ISOLATED]
    print("| strategy | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    for strategy, rows in results.items():
        cells = [f"{rows[k]['correct']}/{rows[k]['scenes']} ({100 * rows[k]['rate']:.0f} %)"
                 for k in keys]
        print(f"| {strategy} | " + " | ".join(cells) + " |")
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
