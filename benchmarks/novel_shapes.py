"""Write a set of shapes the detector was not built around, as OBJ meshes for the simulator.

Two families. ``issue`` (the default): rings, open tubes, a hex nut, a dumbbell, brackets, a
channel, a T-pipe, a blower, a cross, a wedge, a slab, a cone and a stool, the kinds of
objects issue 7 names (holes a finger may go into, thin walls, plates on a bar, thin slabs),
none of them tuned for. ``probe``: a star, a torus, a bowl, a pipe elbow, an I-beam, a
three-armed star, a hook, a capsule, a coin-thin disc, a pyramid, a crescent and a gear,
written after the detector was finished and run once each time it changes, never tuned
for, as a check of how it does on shapes it has never met (as the held-back ones are).
Each is a union of convex parts, one ``o`` group per part, so the simulator collides with
the exact geometry and needs no convex decomposition. Sizes fit the default gripper (WSG 50,
11 cm stroke).

    python benchmarks/novel_shapes.py DIR [--family issue|probe]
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


def _prism(outline: list[tuple[float, float]], height_m: float) -> trimesh.Trimesh:
    """The convex prism over a convex ``outline`` (x, y metres), ``height_m`` tall."""
    return trimesh.convex.convex_hull(np.asarray([(x, y, z) for x, y in outline
                                                  for z in (0.0, height_m)]))


def _polar(radius_m: float, angle_rad: float) -> tuple[float, float]:
    return radius_m * math.cos(angle_rad), radius_m * math.sin(angle_rad)


def _ring_segments(outer_m: float, inner_m: float, height_m: float, count: int,
                   arc_rad: float = 2 * math.pi) -> list[trimesh.Trimesh]:
    """A flat ring (annulus of ``height_m``), or the part of it over ``arc_rad`` from the +x
    axis, as ``count`` convex wedge-shaped segments."""
    return [_prism([_polar(r, a) for r in (inner_m, outer_m)
                    for a in (arc_rad * k / count, arc_rad * (k + 1) / count)], height_m)
            for k in range(count)]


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


def star() -> list[trimesh.Trimesh]:
    """A five-pointed star, 9 cm across, 2 cm thick: a pentagon core and five points."""
    inner, outer, height = 0.019, 0.045, 0.02
    core = _prism([_polar(inner, 2 * math.pi * k / 5 + math.pi / 5) for k in range(5)], height)
    points = [_prism([_polar(outer, a), _polar(inner, a - math.pi / 5),
                      _polar(inner, a + math.pi / 5)], height)
              for a in (2 * math.pi * k / 5 for k in range(5))]
    return [core, *points]


def torus() -> list[trimesh.Trimesh]:
    """A lying ring of round section (4.5 cm to the tube's centre, the tube 1.1 cm thick),
    as 18 convex pieces each the hull of two circular sections."""
    major, minor, count = 0.045, 0.011, 18
    section = [(minor * math.cos(b), minor * math.sin(b)) for b in
               np.linspace(0, 2 * math.pi, 12, endpoint=False)]
    parts = []
    for k in range(count):
        ends = (2 * math.pi * k / count, 2 * math.pi * (k + 1) / count)
        points = [((major + r) * math.cos(a), (major + r) * math.sin(a), minor + z)
                  for a in ends for r, z in section]
        parts.append(trimesh.convex.convex_hull(np.asarray(points)))
    return parts


def bowl() -> list[trimesh.Trimesh]:
    """An open bowl: a 5 mm floor and a flared wall 4.5 cm tall, 11 cm across at the rim."""
    floor = cylinder(radius=0.03, height=0.005, sections=24)
    floor.apply_translation([0, 0, 0.0025])
    parts = [floor]
    count, bottom, top, height, wall = 24, 0.03, 0.055, 0.045, 0.005
    for k in range(count):
        ends = (2 * math.pi * k / count, 2 * math.pi * (k + 1) / count)
        points = [((r + d) * math.cos(a), (r + d) * math.sin(a), z) for a in ends
                  for r, z in ((bottom, 0.0), (top, height)) for d in (0.0, wall)]
        parts.append(trimesh.convex.convex_hull(np.asarray(points)))
    return parts


def elbow() -> list[trimesh.Trimesh]:
    """A pipe elbow lying flat: two 7 cm legs of 2.6 cm pipe at a right angle."""
    legs = [_at(cylinder(radius=0.013, height=0.07), about="y", angle_rad=math.pi / 2,
                x=0.035, z=0.013),
            _at(cylinder(radius=0.013, height=0.07), about="x", angle_rad=math.pi / 2,
                y=0.035, z=0.013)]
    joint = trimesh.creation.icosphere(subdivisions=2, radius=0.013)
    joint.apply_translation([0, 0, 0.013])
    return [*legs, joint]


def i_beam() -> list[trimesh.Trimesh]:
    """An I-beam lying on a flange: 12 cm long, 4 cm tall, flanges 4 cm wide."""
    return [_at(box([0.12, 0.04, 0.005]), z=0.0025), _at(box([0.12, 0.005, 0.03]), z=0.02),
            _at(box([0.12, 0.04, 0.005]), z=0.0375)]


def tri_star() -> list[trimesh.Trimesh]:
    """Three arms 6 cm long and 2 cm wide from a common centre, 2.5 cm thick."""
    return [_at(box([0.06, 0.02, 0.025]), x=0.03, z=0.0125).apply_transform(
        trimesh.transformations.rotation_matrix(2 * math.pi * k / 3, [0, 0, 1]))
        for k in range(3)]


def hook() -> list[trimesh.Trimesh]:
    """A J-hook of 1.2 cm square bar lying flat: a 10 cm shank and a 5 cm bend."""
    return [_at(box([0.1, 0.012, 0.012]), z=0.006),
            _at(box([0.012, 0.05, 0.012]), x=0.044, y=0.019, z=0.006),
            _at(box([0.03, 0.012, 0.012]), x=0.029, y=0.038, z=0.006)]


def capsule() -> list[trimesh.Trimesh]:
    """A capsule lying down: 3.6 cm thick, 11 cm long."""
    return [_at(trimesh.creation.capsule(height=0.074, radius=0.018), about="y",
                angle_rad=math.pi / 2, z=0.018)]


def disc() -> list[trimesh.Trimesh]:
    """A coin-like disc, 7 cm across and 8 mm thick."""
    return [_at(cylinder(radius=0.035, height=0.008, sections=32), z=0.004)]


def pyramid() -> list[trimesh.Trimesh]:
    """A square pyramid, 7 cm base, 5 cm tall (no vertical faces at all)."""
    base = [(x, y, 0.0) for x in (-0.035, 0.035) for y in (-0.035, 0.035)]
    return [trimesh.convex.convex_hull(np.asarray(base + [(0.0, 0.0, 0.05)]))]


def crescent() -> list[trimesh.Trimesh]:
    """A flat crescent of 8 convex pieces: 2.4 cm wide, 3 cm thick, on a 5 cm radius."""
    return _ring_segments(0.062, 0.038, 0.03, 8, arc_rad=math.radians(160))


def gear() -> list[trimesh.Trimesh]:
    """A gear: a 6 cm disc 1.5 cm thick with 10 teeth 8 mm deep."""
    body = _at(cylinder(radius=0.03, height=0.015, sections=30), z=0.0075)
    teeth = [_prism([_polar(r, a + d) for r in (0.029, 0.038) for d in (-0.1, 0.1)], 0.015)
             for a in (2 * math.pi * k / 10 for k in range(10))]
    return [body, *teeth]


PROBES: dict[str, Callable[[], list[trimesh.Trimesh]]] = {
    "star": star, "torus": torus, "bowl": bowl, "elbow": elbow, "i_beam": i_beam,
    "tri_star": tri_star, "hook": hook, "capsule": capsule, "disc": disc, "pyramid": pyramid,
    "crescent": crescent, "gear": gear,
}
"""Shapes written after the detector, never tuned for (the ``probe`` family)."""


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
    parser.add_argument("--family", choices=("issue", "probe"), default="issue",
                        help="issue: the shapes issue 7 names (default); probe: shapes never "
                             "tuned for")
    args = parser.parse_args()
    shapes = SHAPES if args.family == "issue" else PROBES
    args.out.mkdir(parents=True, exist_ok=True)
    for name, make in shapes.items():
        write_obj(args.out / f"{name}.obj", make())
    print(f"wrote {len(shapes)} shapes to {args.out}")


if __name__ == "__main__":
    main()
