"""Write a set of shapes the detector was not built around, as OBJ meshes for the simulator.

Rings, open tubes, a hex nut, a dumbbell, brackets, a channel, a T-pipe, a blower, a cross,
a wedge, a slab, a cone and a stool: the kinds of objects issue 7 names (holes a finger may
go into, thin walls, plates on a bar, thin slabs), none of them tuned for. Each is a union of
convex parts, one ``o`` group per part, so the simulator collides with the exact geometry
and needs no convex decomposition. Sizes fit the default gripper (WSG 50, 11 cm stroke).

    python benchmarks/novel_shapes.py DIR
    skelgrasp sim --scenario clutter --rounds 10 --objects 6 --object-set DIR --out OUT
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh
from trimesh.creation import box, cone, cylinder


def _at(mesh: trimesh.Trimesh, *, x: float = 0.0, y: float = 0.0, z: float = 0.0,
        about: str = "", angle_rad: float = 0.0) -> trimesh.Trimesh:
    """``mesh`` turned by ``angle_rad`` about the axis named by ``about``, then moved."""
    if about:
        axis = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[about]
        mesh.apply_transform(trimesh.transformations.rotation_matrix(angle_rad, axis))
    mesh.apply_translation([x, y, z])
    return mesh


def _ring_segments(outer_m: float, inner_m: float, height_m: float, count: int
                   ) -> list[trimesh.Trimesh]:
    """A flat ring (annulus of ``height_m``) as ``count`` convex wedge-shaped segments."""
    parts = []
    for k in range(count):
        a0, a1 = 2 * math.pi * k / count, 2 * math.pi * (k + 1) / count
        corners = [(r * math.cos(a), r * math.sin(a)) for r in (inner_m, outer_m)
                   for a in (a0, a1)]
        points = [(x, y, z) for x, y in corners for z in (0.0, height_m)]
        parts.append(trimesh.convex.convex_hull(np.asarray(points)))
    return parts


def ring() -> list[trimesh.Trimesh]:
    return _ring_segments(0.040, 0.028, 0.012, 16)


def open_tube() -> list[trimesh.Trimesh]:
    return _ring_segments(0.032, 0.027, 0.075, 20)


def wide_tube() -> list[trimesh.Trimesh]:
    return _ring_segments(0.045, 0.040, 0.045, 24)


def hex_nut() -> list[trimesh.Trimesh]:
    return _ring_segments(0.034, 0.016, 0.022, 6)


def dumbbell() -> list[trimesh.Trimesh]:
    bar = _at(cylinder(radius=0.011, height=0.17), about="y", angle_rad=math.pi / 2)
    plates = [_at(cylinder(radius=0.036, height=0.022), about="y", angle_rad=math.pi / 2,
                  x=side * 0.065) for side in (-1, 1)]
    return [bar, *plates]


def l_bracket() -> list[trimesh.Trimesh]:
    return [box([0.09, 0.035, 0.005]),
            _at(box([0.005, 0.035, 0.06]), x=0.0425, z=0.0275)]


def u_channel() -> list[trimesh.Trimesh]:
    return [box([0.085, 0.045, 0.005]),
            *(_at(box([0.005, 0.045, 0.032]), x=side * 0.04, z=0.0185) for side in (-1, 1))]


def t_pipe() -> list[trimesh.Trimesh]:
    run = _at(cylinder(radius=0.013, height=0.14), about="y", angle_rad=math.pi / 2)
    branch = _at(cylinder(radius=0.013, height=0.065), about="x", angle_rad=math.pi / 2,
                 y=0.0325)
    return [run, branch]


def blower() -> list[trimesh.Trimesh]:
    housing = cylinder(radius=0.042, height=0.035)
    outlet = _at(box([0.06, 0.03, 0.03]), x=0.03, y=0.03)
    return [housing, outlet]


def cross() -> list[trimesh.Trimesh]:
    return [box([0.13, 0.024, 0.02]), box([0.024, 0.13, 0.02])]


def wedge() -> list[trimesh.Trimesh]:
    points = [(x, y, 0.0) for x in (-0.035, 0.035) for y in (-0.03, 0.03)]
    points += [(x, -0.03, 0.045) for x in (-0.035, 0.035)]
    return [trimesh.convex.convex_hull(np.asarray(points))]


def slab() -> list[trimesh.Trimesh]:
    return [box([0.11, 0.075, 0.018])]


def upright_cone() -> list[trimesh.Trimesh]:
    return [cone(radius=0.032, height=0.075)]


def stool() -> list[trimesh.Trimesh]:
    top = _at(box([0.075, 0.075, 0.008]), z=0.044)
    legs = [_at(box([0.01, 0.01, 0.04]), x=sx * 0.03, y=sy * 0.03, z=0.02)
            for sx in (-1, 1) for sy in (-1, 1)]
    return [top, *legs]


SHAPES: dict[str, Callable[[], list[trimesh.Trimesh]]] = {
    "ring": ring, "open_tube": open_tube, "wide_tube": wide_tube, "hex_nut": hex_nut,
    "dumbbell": dumbbell, "l_bracket": l_bracket, "u_channel": u_channel, "t_pipe": t_pipe,
    "blower": blower, "cross": cross, "wedge": wedge, "slab": slab, "cone": upright_cone,
    "stool": stool,
}


def write_obj(path: Path, parts: list[trimesh.Trimesh]) -> None:
    """One ``o`` group per convex part, vertex indices global as OBJ has them."""
    lines, offset = [], 1
    for k, part in enumerate(parts):
        lines.append(f"o part{k}")
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in part.vertices]
        lines += [f"f {a + offset} {b + offset} {c + offset}" for a, b, c in part.faces]
        offset += len(part.vertices)
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="directory to write the OBJ files into")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for name, make in SHAPES.items():
        write_obj(args.out / f"{name}.obj", make())
    print(f"wrote {len(SHAPES)} shapes to {args.out}")


if __name__ == "__main__":
    main()
