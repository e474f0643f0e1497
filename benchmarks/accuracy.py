"""Grasp accuracy of every strategy on rendered scenes with exact ground truth.

A grasp counts as correct when its centre lies on an object and its rectangle passes the
final selection on the noise-free truth: that object's true mask, the exact depth, fingers
clear by 2.5 cm (th less a margin for the sensor's noise). Scenes: the five isolated shapes
of the tests and a set of cluttered piles, each noise-free and under Kinect-like noise.
Writes ``benchmarks/results/accuracy.json``.

    python benchmarks/accuracy.py [--piles 20] [--seeds 5]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))

from helpers.render import (  # noqa: E402
    RenderedScene,
    add_noise,
    ball_scene,
    box_scene,
    clutter_scene,
    cylinder_scene,
    l_shape_scene,
    render,
    ring_scene,
)

from skelgrasp import GraspDetector  # noqa: E402
from skelgrasp.steps.selection import VERDICTS, judge_rectangles, object_zone  # noqa: E402
from skelgrasp.strategies import STRATEGIES  # noqa: E402
from skelgrasp.types import Grasp  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "accuracy.json"
ISOLATED = {"box": box_scene, "cylinder": cylinder_scene, "ball": ball_scene,
            "l_shape": l_shape_scene, "ring": ring_scene}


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
    verdict = judge_rectangles(
        np.array([rect.center_px]), np.array([rect.angle_rad]), np.array([rect.length_px]),
        np.array([rect.width_px]), mask, object_zone(mask, 1), clean.depth, 0.025).verdict[0]
    return VERDICTS[verdict] == "valid"


def scenes(piles: int, seeds: int) -> list[tuple[str, str, RenderedScene, RenderedScene]]:
    """``(group, name, observed, truth)`` for every scene and noise seed (None = clean)."""
    out = []
    made = [("isolated", name, make()) for name, make in ISOLATED.items()]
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
    keys = ["isolated", "clutter", *ISOLATED]
    print("| strategy | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    for strategy, rows in results.items():
        cells = [f"{rows[k]['correct']}/{rows[k]['scenes']} ({100 * rows[k]['rate']:.0f} %)"
                 for k in keys]
        print(f"| {strategy} | " + " | ".join(cells) + " |")
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
