"""The shape families of ``benchmarks/novel_shapes.py``: meshes the simulator can load."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import novel_shapes  # noqa: E402


@pytest.mark.parametrize("family", [novel_shapes.SHAPES, novel_shapes.PROBES],
                         ids=["issue", "probe"])
def test_every_shape_is_closed_convex_parts_of_a_graspable_size(family):
    for name, make in family.items():
        parts = make()
        assert parts, name
        for part in parts:
            # Each part is convex and closed: the simulator collides with it as it is.
            assert part.is_watertight, name
            assert part.volume > 0, name
            assert np.isclose(part.volume, part.convex_hull.volume, rtol=1e-6), name
        extents = trimesh.util.concatenate(parts).extents
        # Thin enough somewhere for the 10 cm stroke, small enough for the scenes.
        assert 0.005 <= extents.min() < 0.1 and extents.max() <= 0.17, (name, extents)


def test_the_families_share_no_name():
    assert not set(novel_shapes.SHAPES) & set(novel_shapes.PROBES)


def test_the_command_writes_one_obj_per_shape_with_a_group_per_part(tmp_path):
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "novel_shapes.py"),
                          str(tmp_path), "--family", "probe"],
                         capture_output=True, text=True, check=True)
    assert "wrote 12 shapes" in run.stdout
    files = sorted(p.stem for p in tmp_path.glob("*.obj"))
    assert files == sorted(novel_shapes.PROBES)
    torus = (tmp_path / "torus.obj").read_text()
    groups = [line for line in torus.splitlines() if line.startswith("o ")]
    assert len(groups) == len(novel_shapes.torus())
    mesh = trimesh.load(tmp_path / "torus.obj", force="mesh")
    # 4.5 cm to the tube's centre plus the 1.1 cm tube: 11.2 cm across, 2.2 cm tall.
    assert np.allclose(mesh.extents[2], 0.022, atol=1e-4)
    assert 0.108 < mesh.extents[0] < 0.113
