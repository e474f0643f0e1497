"""Point clouds through pypcd4 and plyfile (the optional ``clouds`` extra): every PCD encoding,
PLY, organised clouds as frames with their intrinsics recovered, and the errors."""

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pypcd4")
pytest.importorskip("plyfile")

from skelgrasp.errors import InputError  # noqa: E402
from skelgrasp.io import frame_from_cloud, read_cloud, write_cloud  # noqa: E402
from skelgrasp.types import CameraIntrinsics  # noqa: E402

REAL_PCD = Path(__file__).parent / "data" / "real" / "pcl" / "milk_cartoon_all_small_clorox.pcd"
CAMERA = CameraIntrinsics(width=40, height=30, fx=52.5, fy=53.0, cx=19.5, cy=14.25)


def organised(camera: CameraIntrinsics = CAMERA) -> tuple[np.ndarray, np.ndarray]:
    """A pinhole camera's organised cloud over a tilted plane with a box on it and a few
    holes, and its colours."""
    rows, cols = np.mgrid[0:camera.height, 0:camera.width]
    z = 0.8 + 0.004 * rows
    z[10:20, 15:25] -= 0.05
    x = (cols - camera.cx) * z / camera.fx
    y = (rows - camera.cy) * z / camera.fy
    points = np.stack([x, y, z], axis=-1)
    points[3, 4] = np.nan
    points[12:14, 30:33] = np.nan
    rgb = np.random.default_rng(2).integers(0, 256, points.shape, dtype=np.uint8)
    return points, rgb


def unorganised(n: int = 50) -> np.ndarray:
    points = np.random.default_rng(1).normal(0.0, 0.3, (n, 3))
    points[:, 2] += 0.8
    return points


# --------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("encoding", ["ascii", "binary", "binary_compressed"])
def test_each_pcd_encoding_round_trips_exactly(tmp_path, encoding):
    points, rgb = organised()
    path = tmp_path / "o.pcd"
    write_cloud(path, points, encoding=encoding, rgb=rgb)
    header = path.read_bytes().split(b"DATA")[0].decode()
    assert "WIDTH 40" in header and "HEIGHT 30" in header
    assert f"DATA {encoding}\n".encode() in path.read_bytes()
    back = read_cloud(path)
    assert back.shape == (30, 40, 3) and back.dtype == np.float64
    np.testing.assert_array_equal(back, points.astype(np.float32))
    np.testing.assert_array_equal(frame_from_cloud(path).rgb, rgb)
    flat = unorganised()
    write_cloud(tmp_path / "u.pcd", flat, encoding=encoding)
    np.testing.assert_array_equal(read_cloud(tmp_path / "u.pcd"), flat.astype(np.float32))


@pytest.mark.parametrize("binary", [True, False])
def test_organised_ply_round_trips_with_its_grid(tmp_path, binary):
    points, rgb = organised()
    path = tmp_path / "o.ply"
    write_cloud(path, points, binary=binary, rgb=rgb)
    header = path.read_bytes().split(b"end_header")[0].decode()
    assert "obj_info num_cols 40" in header and "obj_info num_rows 30" in header
    np.testing.assert_array_equal(read_cloud(path), points.astype(np.float32))
    frame = frame_from_cloud(path)
    np.testing.assert_array_equal(frame.rgb, rgb)
    assert frame.depth_m.shape == (30, 40)
    flat = unorganised()
    write_cloud(tmp_path / "u.ply", flat, binary=binary)
    np.testing.assert_array_equal(read_cloud(tmp_path / "u.ply"), flat.astype(np.float32))


# --------------------------------------------------------------------------- clouds as frames


@pytest.mark.parametrize("suffix", [".pcd", ".ply"])
def test_frame_from_cloud_recovers_the_camera(tmp_path, suffix):
    points, _ = organised()
    path = tmp_path / f"o{suffix}"
    write_cloud(path, points)
    frame = frame_from_cloud(path)
    k = frame.intrinsics
    assert (k.width, k.height) == (40, 30)
    for name in ("fx", "fy", "cx", "cy"):
        assert getattr(k, name) == pytest.approx(getattr(CAMERA, name), abs=1e-3)
    assert frame.rgb is None and frame.source == str(path)
    assert frame.depth_m.dtype == np.float32
    assert frame.depth_m[3, 4] == 0 and (frame.depth_m[12:14, 30:33] == 0).all()
    np.testing.assert_allclose(frame.depth_m[0, 0], 0.8, rtol=1e-6)


def test_real_kinect_pcd_is_a_640_x_480_frame_with_its_focal_length():
    frame = frame_from_cloud(REAL_PCD)
    k = frame.intrinsics
    assert (k.width, k.height) == (640, 480)
    assert k.fx == pytest.approx(525, rel=0.02) and k.fy == pytest.approx(525, rel=0.02)
    assert k.cx == pytest.approx(319.5, abs=1) and k.cy == pytest.approx(239.5, abs=1)
    assert frame.rgb is not None and frame.rgb.shape == (480, 640, 3) and frame.rgb.std() > 10
    valid = frame.depth_m > 0
    assert 0.6 < valid.mean() < 0.95
    assert 0.5 < float(np.median(frame.depth_m[valid])) < 1.5
    assert read_cloud(REAL_PCD).shape == (480, 640, 3)


def test_real_pcd_written_in_every_encoding_reads_back_the_same(tmp_path):
    points = read_cloud(REAL_PCD)
    rgb = frame_from_cloud(REAL_PCD).rgb
    for encoding in ("ascii", "binary", "binary_compressed"):
        write_cloud(tmp_path / f"{encoding}.pcd", points, encoding=encoding, rgb=rgb)
        np.testing.assert_array_equal(read_cloud(tmp_path / f"{encoding}.pcd"), points)


PLY_HEAD = "ply\nformat ascii 1.0\n"
PLY_XYZ = "property float x\nproperty float y\nproperty float z\n"


def grid_rows(points: np.ndarray) -> str:
    rows = points.reshape(-1, 3).astype(np.float32).tolist()
    return "".join(" ".join(f"{v:.9g}" for v in p) + "\n" for p in rows)


def test_ply_grid_from_a_comment_or_a_camera_element(tmp_path):
    points, _ = organised()
    n = 40 * 30
    (tmp_path / "comment.ply").write_text(
        f"{PLY_HEAD}comment organised cloud, width 40 height 30\nelement vertex {n}\n"
        f"{PLY_XYZ}end_header\n{grid_rows(points)}")
    (tmp_path / "camera.ply").write_text(
        f"{PLY_HEAD}element vertex {n}\n{PLY_XYZ}element camera 1\n"
        f"property float view_px\nproperty int viewportx\nproperty int viewporty\n"
        f"end_header\n{grid_rows(points)}0 40 30\n")
    for name in ("comment.ply", "camera.ply"):
        frame = frame_from_cloud(tmp_path / name)
        assert frame.intrinsics.fx == pytest.approx(CAMERA.fx, abs=1e-3), name


def test_ply_with_pcl_range_grid_of_valid_points_only(tmp_path):
    points, _ = organised()
    flat = points.reshape(-1, 3)
    valid = np.isfinite(flat).all(axis=1)
    index = np.cumsum(valid) - 1
    cells = "".join(f"1 {i}\n" if ok else "0\n" for ok, i in zip(valid, index, strict=True))
    (tmp_path / "pcl.ply").write_text(
        f"{PLY_HEAD}obj_info num_cols 40\nobj_info num_rows 30\nelement vertex {valid.sum()}\n"
        f"{PLY_XYZ}element range_grid {len(flat)}\nproperty list uchar int vertex_indices\n"
        f"end_header\n{grid_rows(flat[valid])}{cells}")
    np.testing.assert_array_equal(read_cloud(tmp_path / "pcl.ply"), points.astype(np.float32))
    assert frame_from_cloud(tmp_path / "pcl.ply").depth_m[3, 4] == 0


# --------------------------------------------------------------------------- errors


def test_unorganised_clouds_are_refused_as_frames(tmp_path):
    write_cloud(tmp_path / "u.pcd", unorganised())
    with pytest.raises(InputError, match=r"is not organised \(PCD HEIGHT is 1") as info:
        frame_from_cloud(tmp_path / "u.pcd")
    assert str(tmp_path / "u.pcd") in str(info.value)
    write_cloud(tmp_path / "u.ply", unorganised())
    with pytest.raises(InputError, match="is not organised .* gives no width and height"):
        frame_from_cloud(tmp_path / "u.ply")
    (tmp_path / "w.ply").write_text(f"{PLY_HEAD}comment width 40 height 30\nelement vertex 2\n"
                                    f"{PLY_XYZ}end_header\n0 0 1\n0 0 1\n")
    with pytest.raises(InputError, match="40 x 30 grid, but it has 2 vertices, not 1200"):
        frame_from_cloud(tmp_path / "w.ply")


def test_an_organised_grid_that_is_no_pinhole_camera_is_refused(tmp_path):
    scrambled = unorganised(40 * 30).reshape(30, 40, 3)
    write_cloud(tmp_path / "s.pcd", scrambled)
    with pytest.raises(InputError, match="not the organised cloud of a pinhole camera"):
        frame_from_cloud(tmp_path / "s.pcd")
    points, _ = organised()
    write_cloud(tmp_path / "m.pcd", points[:, ::-1])  # mirrored: x falls along the row
    with pytest.raises(InputError, match="falls as the column grows"):
        frame_from_cloud(tmp_path / "m.pcd")


def test_a_cloud_in_millimetres_names_the_factor(tmp_path):
    points, _ = organised()
    write_cloud(tmp_path / "mm.pcd", points * 1000)
    with pytest.raises(InputError, match="in metres: divide them by 1000"):
        frame_from_cloud(tmp_path / "mm.pcd")


def test_reads_foreign_ply_with_extra_properties_faces_and_big_endian(tmp_path):
    text = (
        "ply\nformat ascii 1.0\ncomment other tool\nelement vertex 2\n"
        "property double x\nproperty double y\nproperty double z\nproperty uchar red\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0.1 0.2 0.3 255\n0.4 0.5 0.6 0\n3 0 1 1\n"
    )
    (tmp_path / "f.ply").write_text(text)
    np.testing.assert_allclose(read_cloud(tmp_path / "f.ply"), [[0.1, 0.2, 0.3],
                                                                [0.4, 0.5, 0.6]])
    dtype = np.dtype([("x", ">f4"), ("y", ">f4"), ("z", ">f4"), ("n", ">i2")])
    rows = np.array([(1, 2, 3, 7), (4, 5, 6, 8)], dtype=dtype)
    header = (b"ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty float x\n"
              b"property float y\nproperty float z\nproperty short n\nend_header\n")
    (tmp_path / "b.ply").write_bytes(header + rows.tobytes())
    np.testing.assert_array_equal(read_cloud(tmp_path / "b.ply"), [[1, 2, 3], [4, 5, 6]])


def test_reads_foreign_pcd_with_rgb_field(tmp_path):
    dtype = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<u4")])
    rows = np.array([(1, 2, 3, 0xFF0000), (4, 5, 6, 0x00FF00)], dtype=dtype)
    header = (b"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\n"
              b"COUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\n"
              b"DATA binary\n")
    (tmp_path / "c.pcd").write_bytes(header + rows.tobytes())
    np.testing.assert_array_equal(read_cloud(tmp_path / "c.pcd"), [[1, 2, 3], [4, 5, 6]])


PCD_HEAD = b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"


@pytest.mark.parametrize(
    ("name", "content", "problem"),
    [
        ("a.ply", b"not a ply", "not a PLY file"),
        ("b.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n",
         "not a PLY file"),
        ("c.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                  b"property float y\nproperty float z\nend_header\n\x00\x00",
         "truncated: its header claims 3 rows of vertex, more than its 2 bytes"),
        ("d.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                  b"property float y\nend_header\n1 2\n", "no z field"),
        ("e.ply", b"ply\nformat ascii 1.0\nelement face 0\n"
                  b"property list uchar int vertex_indices\nend_header\n", "no vertex element"),
        ("f.pcd", PCD_HEAD + b"WIDTH 2\nHEIGHT 1\nDATA ascii\n1 2 3\n", "header POINTS"),
        ("g.pcd", PCD_HEAD + b"WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n" + bytes(12),
         "truncated: the header says 2 points, the data holds 1"),
        ("h.pcd", PCD_HEAD + b"WIDTH 2\nHEIGHT 2\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n",
         "WIDTH 2 x HEIGHT 2 but POINTS 2"),
        ("i.pcd", PCD_HEAD + b"WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary_compressed\n"
                  b"\x10\x00\x00\x00\x18\x00\x00\x00garbage", "not a PCD file"),
        ("j.pcd", b"\x89PNG\r\n\x1a\n" + bytes(40), "not a PCD file"),
        ("k.xyz", b"", "unsupported format"),
    ],
)
def test_bad_clouds_name_file_and_problem(tmp_path, name, content, problem):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(InputError, match=problem) as info:
        read_cloud(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_write_cloud_refuses_wrong_shape_colour_and_encoding(tmp_path):
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        write_cloud(tmp_path / "c.ply", np.zeros((5, 2)))
    with pytest.raises(InputError, match="uint8 of the points' shape"):
        write_cloud(tmp_path / "c.pcd", np.zeros((5, 3)), rgb=np.zeros((4, 3), np.uint8))
    with pytest.raises(InputError, match="PCD encoding must be one of"):
        write_cloud(tmp_path / "c.pcd", np.zeros((5, 3)), encoding="lzf")
    with pytest.raises(InputError, match="missing"):
        read_cloud(tmp_path / "missing.pcd")
