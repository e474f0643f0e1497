import json

import cv2
import numpy as np
import pytest

from skelgrasp.errors import InputError
from skelgrasp.io import (
    Frame,
    read_cloud,
    read_depth,
    read_frame,
    read_intrinsics,
    read_rgb,
    write_cloud,
    write_frame,
)
from skelgrasp.types import KINECT_V1, CameraIntrinsics

SMALL = CameraIntrinsics(width=8, height=6, fx=500.0, fy=510.0, cx=3.5, cy=2.5)


def write_json(path, data) -> None:
    path.write_text(json.dumps(data))


def depth_8x6() -> np.ndarray:
    depth = np.linspace(0.5, 1.2, 48).reshape(6, 8)
    depth[0, 0] = 0.0
    depth[1, 1] = np.nan
    return depth


# --------------------------------------------------------------------------- intrinsics


def test_plain_intrinsics(tmp_path):
    path = tmp_path / "k.json"
    write_json(path, {"width": 640, "height": 480, "fx": 525, "fy": 526.5, "cx": 319.5,
                      "cy": 239.5})
    assert read_intrinsics(path) == CameraIntrinsics(640, 480, 525.0, 526.5, 319.5, 239.5)


def test_open3d_intrinsics_are_column_major(tmp_path):
    path = tmp_path / "o3d.json"
    write_json(path, {"width": 640, "height": 480,
                      "intrinsic_matrix": [525.0, 0, 0, 0, 526.0, 0, 319.5, 239.5, 1]})
    k = read_intrinsics(path)
    assert (k.fx, k.fy, k.cx, k.cy, k.width, k.height) == (525.0, 526.0, 319.5, 239.5, 640, 480)


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "JSON object"),
        ('{"width": 640, "height": 480, "fx": 525, "fy": 525, "cx": 319.5}', "lacks cy"),
        ('{"fx": 525, "fy": 525, "cx": 1, "cy": 1, "height": 480}', "lacks width"),
        ('{"width": 640, "height": 480, "fx": "525", "fy": 525, "cx": 1, "cy": 1}',
         "fx must be a number"),
        ('{"width": 640, "height": 480, "fx": true, "fy": 525, "cx": 1, "cy": 1}',
         "fx must be a number"),
        ('{"width": 640, "height": 480, "fx": 0, "fy": 525, "cx": 1, "cy": 1}',
         "focal lengths must be positive"),
        ('{"width": 640.5, "height": 480, "fx": 5, "fy": 5, "cx": 1, "cy": 1}',
         "whole numbers"),
        ('{"width": 640, "height": 480, "intrinsic_matrix": [525, 0, 0, 0, 525, 0, 1, 1]}',
         "9 numbers"),
        ('{"width": 640, "height": 480, "intrinsic_matrix": [525, 0, 319.5, 0, 525, 239.5,'
         ' 0, 0, 1]}', "column-major"),
        ('{"width": 640, "height": 480, "intrinsic_matrix": [525, 0, 0, 0, -5, 0, 1, 1, 1]}',
         "focal lengths must be positive"),
    ],
)
def test_malformed_intrinsics_name_file_and_problem(tmp_path, content, problem):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(InputError, match=problem) as info:
        read_intrinsics(path)
    assert str(path) in str(info.value)


def test_missing_intrinsics_file(tmp_path):
    with pytest.raises(InputError, match="does not exist") as info:
        read_intrinsics(tmp_path / "none.json")
    assert "none.json" in str(info.value)


# --------------------------------------------------------------------------- depth and rgb


def test_depth_png_round_trip_rounds_to_nearest_mm(tmp_path):
    depth = depth_8x6()
    depth[2, 3] = 0.80049
    depth[2, 4] = 0.80051
    write_frame(tmp_path, depth, SMALL)
    stored = cv2.imread(str(tmp_path / "depth.png"), cv2.IMREAD_UNCHANGED)
    assert stored.dtype == np.uint16
    assert stored[2, 3] == 800 and stored[2, 4] == 801
    assert stored[0, 0] == 0 and stored[1, 1] == 0
    back = read_depth(tmp_path / "depth.png", SMALL)
    assert back.dtype == np.float32
    expected = np.nan_to_num(depth)
    np.testing.assert_allclose(back, expected, atol=0.0005 + 1e-6)


def test_depth_npy_keeps_metres_and_turns_nan_into_missing(tmp_path):
    depth = depth_8x6()
    np.save(tmp_path / "d.npy", depth)
    back = read_depth(tmp_path / "d.npy")
    assert back.dtype == np.float32 and back[1, 1] == 0 and back[0, 0] == 0
    np.testing.assert_allclose(back, np.nan_to_num(depth), rtol=1e-6)


def write_png(path, image) -> None:
    assert cv2.imwrite(str(path), image)


@pytest.mark.parametrize(
    ("name", "make", "problem"),
    [
        ("gray8.png", lambda p: write_png(p, np.full((6, 8), 100, np.uint8)),
         "is 8-bit; depth PNG must be 16-bit millimetres"),
        ("colour.png", lambda p: write_png(p, np.full((6, 8, 3), 100, np.uint8)),
         "has 3 channels"),
        ("metres.png", lambda p: write_png(p, np.full((6, 8), 1, np.uint16)),
         "looks like metres stored in a PNG"),
        ("mm.npy", lambda p: np.save(p, np.full((6, 8), 800.0)),
         "depth looks like millimetres, expected metres"),
        ("int.npy", lambda p: np.save(p, np.full((6, 8), 800, np.uint16)), "must be float"),
        ("cube.npy", lambda p: np.save(p, np.ones((2, 6, 8))), "must be 2-D"),
        ("negative.npy", lambda p: np.save(p, np.full((6, 8), -0.8)), "negative"),
        ("zeros.png", lambda p: write_png(p, np.zeros((6, 8), np.uint16)), "no valid depth"),
        ("nan.npy", lambda p: np.save(p, np.full((6, 8), np.nan)), "no valid depth"),
        ("junk.png", lambda p: p.write_bytes(b"not a png"), "not an image"),
        ("junk.npy", lambda p: p.write_bytes(b"not an array"), "not a readable .npy"),
        ("depth.tiff", lambda p: p.write_bytes(b""), "unsupported format"),
    ],
)
def test_bad_depth_files_name_file_and_problem(tmp_path, name, make, problem):
    path = tmp_path / name
    make(path)
    with pytest.raises(InputError, match=problem) as info:
        read_depth(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("name", ["absent.png", "absent.npy"])
def test_missing_depth_file(tmp_path, name):
    with pytest.raises(InputError, match="does not exist") as info:
        read_depth(tmp_path / name)
    assert name in str(info.value)


def test_depth_size_mismatch_names_both_sizes(tmp_path):
    np.save(tmp_path / "d.npy", np.full((6, 8), 0.8))
    with pytest.raises(InputError, match="8 x 6 pixels but the intrinsics are 640 x 480"):
        read_depth(tmp_path / "d.npy", KINECT_V1)


def test_rgb_is_returned_in_rgb_order(tmp_path):
    bgr = np.zeros((6, 8, 3), np.uint8)
    bgr[..., 0] = 255  # blue in OpenCV's order
    write_png(tmp_path / "c.png", bgr)
    rgb = read_rgb(tmp_path / "c.png", SMALL)
    assert rgb.shape == (6, 8, 3) and rgb.dtype == np.uint8
    assert (rgb[..., 2] == 255).all() and (rgb[..., :2] == 0).all()


def test_rgb_size_mismatch_and_16_bit(tmp_path):
    write_png(tmp_path / "c.png", np.zeros((6, 8, 3), np.uint8))
    with pytest.raises(InputError, match="8 x 6 pixels but the intrinsics are 640 x 480"):
        read_rgb(tmp_path / "c.png", KINECT_V1)
    write_png(tmp_path / "c16.png", np.zeros((6, 8, 3), np.uint16))
    with pytest.raises(InputError, match="8-bit"):
        read_rgb(tmp_path / "c16.png")


# --------------------------------------------------------------------------- frame folders


def test_frame_folder_round_trip(tmp_path):
    depth = depth_8x6()
    rgb = np.random.default_rng(0).integers(0, 256, (6, 8, 3), dtype=np.uint8)
    folder = write_frame(tmp_path / "frame", depth, SMALL, rgb)
    assert sorted(p.name for p in folder.iterdir()) == ["depth.png", "intrinsics.json",
                                                        "rgb.png"]
    frame = read_frame(folder)
    assert isinstance(frame, Frame)
    assert frame.intrinsics == SMALL
    np.testing.assert_array_equal(frame.rgb, rgb)
    np.testing.assert_allclose(frame.depth_m, np.nan_to_num(depth), atol=0.0005 + 1e-6)
    assert frame.source == str(folder)


def test_frame_folder_with_npy_depth_and_no_rgb(tmp_path):
    write_frame(tmp_path, np.full((6, 8), 0.8), SMALL)
    (tmp_path / "depth.png").unlink()
    np.save(tmp_path / "depth.npy", np.full((6, 8), 0.8123))
    frame = read_frame(tmp_path)
    assert frame.rgb is None
    np.testing.assert_allclose(frame.depth_m, 0.8123, rtol=1e-6)


def test_frame_folder_problems(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        read_frame(tmp_path / "nowhere")
    with pytest.raises(InputError, match="no depth.png or depth.npy and no intrinsics.json"):
        read_frame(tmp_path)
    write_frame(tmp_path, np.full((6, 8), 0.8), SMALL)
    (tmp_path / "intrinsics.json").unlink()
    with pytest.raises(InputError, match=r"has no intrinsics\.json"):
        read_frame(tmp_path)
    write_frame(tmp_path, np.full((6, 8), 0.8), SMALL)
    (tmp_path / "depth.png").unlink()
    with pytest.raises(InputError, match=r"has no depth\.png or depth\.npy"):
        read_frame(tmp_path)


def test_frame_folder_depth_not_matching_intrinsics(tmp_path):
    write_frame(tmp_path, np.full((6, 8), 0.8), SMALL)
    write_json(tmp_path / "intrinsics.json", {"width": 640, "height": 480, "fx": 525,
                                              "fy": 525, "cx": 319.5, "cy": 239.5})
    with pytest.raises(InputError, match="depth.png is 8 x 6 pixels"):
        read_frame(tmp_path)


def test_write_frame_refuses_bad_arrays(tmp_path):
    with pytest.raises(InputError, match="intrinsics are 8 x 6"):
        write_frame(tmp_path, np.full((5, 8), 0.8), SMALL)
    with pytest.raises(InputError, match="negative"):
        write_frame(tmp_path, np.full((6, 8), -0.8), SMALL)
    with pytest.raises(InputError, match="65.535 m"):
        write_frame(tmp_path, np.full((6, 8), 70.0), SMALL)
    with pytest.raises(InputError, match="uint8"):
        write_frame(tmp_path, np.full((6, 8), 0.8), SMALL, np.zeros((6, 8, 3)))


# --------------------------------------------------------------------------- point clouds


def cloud(shape) -> np.ndarray:
    points = np.random.default_rng(1).normal(0.0, 0.3, shape)
    points[..., 2] += 0.8
    return points


@pytest.mark.parametrize("suffix", [".ply", ".pcd"])
@pytest.mark.parametrize("binary", [True, False])
def test_unorganised_cloud_round_trip_is_exact_in_float32(tmp_path, suffix, binary):
    points = cloud((50, 3))
    path = tmp_path / f"c{suffix}"
    write_cloud(path, points, binary=binary)
    back = read_cloud(path)
    assert back.shape == (50, 3) and back.dtype == np.float64
    np.testing.assert_array_equal(back, points.astype(np.float32))


@pytest.mark.parametrize("binary", [True, False])
def test_organised_pcd_keeps_its_shape_and_nans(tmp_path, binary):
    points = cloud((4, 5, 3))
    points[1, 2] = np.nan
    write_cloud(tmp_path / "o.pcd", points, binary=binary)
    header = (tmp_path / "o.pcd").read_bytes().split(b"DATA")[0].decode()
    assert "WIDTH 5" in header and "HEIGHT 4" in header
    back = read_cloud(tmp_path / "o.pcd")
    assert back.shape == (4, 5, 3)
    np.testing.assert_array_equal(back, points.astype(np.float32))


def test_organised_ply_is_stored_in_row_order(tmp_path):
    points = cloud((4, 5, 3))
    write_cloud(tmp_path / "o.ply", points)
    np.testing.assert_array_equal(read_cloud(tmp_path / "o.ply"),
                                  points.reshape(-1, 3).astype(np.float32))


def test_reads_foreign_ply_with_extra_properties_and_faces(tmp_path):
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


@pytest.mark.parametrize(
    ("name", "content", "problem"),
    [
        ("a.ply", b"not a ply", "not a PLY"),
        ("b.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n", "end_header"),
        ("c.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                  b"property float y\nproperty float z\nend_header\n\x00\x00", "truncated"),
        ("d.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                  b"property float y\nend_header\n1 2\n", "no z field"),
        ("e.pcd", b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\n"
                  b"DATA binary_compressed\n", "binary_compressed is not supported"),
        ("f.pcd", b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\n"
                  b"DATA ascii\n1 2 3\n", "expected 2 ASCII points"),
        ("g.xyz", b"", "unsupported format"),
    ],
)
def test_bad_clouds_name_file_and_problem(tmp_path, name, content, problem):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(InputError, match=problem) as info:
        read_cloud(path)
    assert str(path) in str(info.value)


def test_write_cloud_refuses_wrong_shape(tmp_path):
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        write_cloud(tmp_path / "c.ply", np.zeros((5, 2)))
