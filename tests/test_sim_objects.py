"""Object meshes: reading, splitting, convex decomposition with its cache, broken files."""

import numpy as np
import pytest

# The simulator is the sim extra: a core install skips these tests.
trimesh = pytest.importorskip("trimesh")
pytest.importorskip("mujoco")

from skelgrasp.sim import objects  # noqa: E402
from skelgrasp.sim.objects import (  # noqa: E402
    YCB15,
    MeshError,
    list_objects,
    load_object_set,
    read_mesh_parts,
)

TWO_CUBES_OBJ = """# two unit cubes side by side, as two objects
v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1
v 3 0 0\nv 4 0 0\nv 4 1 0\nv 3 1 0\nv 3 0 1\nv 4 0 1\nv 4 1 1\nv 3 1 1
o left
f 1 2 3 4\nf 5 8 7 6\nf 1 5 6 2\nf 2 6 7 3\nf 3 7 8 4\nf 4 8 5 1
o right
f 9/1/1 10/1/1 11/1/1 12/1/1\nf 13 16 15 14\nf 9 13 14 10\nf 10 14 15 11\nf 11 15 16 12
f 12 16 13 9
"""


def _write_box_stl(path, size=(0.04, 0.06, 0.05)):
    trimesh.creation.box(size).export(path)


def test_multi_part_obj_is_split_into_parts_and_scaled(tmp_path):
    path = tmp_path / "cubes.obj"
    path.write_text(TWO_CUBES_OBJ)
    parts = read_mesh_parts(path, scale=0.01)
    assert len(parts) == 2
    for part in parts:
        assert part.vertices.shape == (8, 3)
        assert len(part.faces) == 12  # quads fan-triangulated
        np.testing.assert_allclose(np.ptp(part.vertices, axis=0), 0.01)


def test_broken_meshes_are_reported_by_name_and_skipped(tmp_path):
    _write_box_stl(tmp_path / "good_box.stl")
    (tmp_path / "garbage.stl").write_bytes(b"\x00\x01 not an stl at all")
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "dangling.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    names, skipped = list_objects(str(tmp_path))
    assert names == ["good_box"]
    reasons = {s.name: s.reason for s in skipped}
    assert set(reasons) == {"garbage", "nan", "flat", "dangling"}
    assert "non-finite" in reasons["nan"] and "garbage.stl" in reasons["garbage"]
    loaded = load_object_set(str(tmp_path))
    assert [o.name for o in loaded.objects] == ["good_box"]
    assert {s.name for s in loaded.skipped} == set(reasons)


def test_unknown_set_and_unusable_directory_are_input_errors(tmp_path):
    with pytest.raises(MeshError, match="neither"):
        list_objects(str(tmp_path / "missing"))
    with pytest.raises(MeshError, match="no .obj or .stl"):
        list_objects(str(tmp_path))


def test_concave_mesh_is_decomposed_once_and_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("SKELGRASP_CACHE", str(tmp_path / "cache"))
    # An L: two boxes touching along a face, written as one mesh.
    bar = trimesh.creation.box((0.08, 0.02, 0.03))
    leg = trimesh.creation.box((0.02, 0.06, 0.03))
    leg.apply_translation((-0.03, 0.04, 0.0))
    ell = trimesh.util.concatenate([bar, leg])
    path = tmp_path / "ell.stl"
    ell.export(path)
    first = load_object_set(str(tmp_path)).objects[0]
    assert len(first.collision) >= 2 and first.non_convex
    assert list((tmp_path / "cache" / "convex").glob("*.npz"))

    def no_coacd(part):
        raise AssertionError("the cache was not used")

    monkeypatch.setattr(objects, "_decompose", no_coacd)
    second = load_object_set(str(tmp_path)).objects[0]
    assert len(second.collision) == len(first.collision)


def test_ycb15_loads_from_the_shipped_decompositions(tmp_path, monkeypatch):
    monkeypatch.setenv("SKELGRASP_CACHE", str(tmp_path))  # a cold cache

    def no_coacd(part):
        raise AssertionError("ycb15 should not need CoACD")

    monkeypatch.setattr(objects, "_decompose", no_coacd)
    ycb = load_object_set("ycb15")
    assert ycb.skipped == ()
    assert [o.name for o in ycb.objects] == list(YCB15)
    by_name = {o.name: o for o in ycb.objects}
    assert by_name["035_power_drill"].non_convex and by_name["025_mug"].non_convex
    assert not by_name["056_tennis_ball"].non_convex
    for obj in ycb.objects:
        assert obj.mass_kg == YCB15[obj.name]
        assert obj.extents_m.min() <= 0.10
        points = np.concatenate([p.vertices for p in obj.visual])
        np.testing.assert_allclose(points.max(axis=0) + points.min(axis=0), 0.0, atol=1e-6)
