import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from skelgrasp.cloud import check_depth
from skelgrasp.errors import InputError
from skelgrasp.io import (
    Frame,
    read_depth,
    read_depth_scale,
    read_frame,
    read_frame_files,
    read_intrinsics,
    read_rgb,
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


# GQ-CNN's calibration of its PhoXi camera (data/calib/phoxi/phoxi.intr), as AutoLab writes it.
PHOXI_INTR = {"_cy": 191.75, "_cx": 255.5, "_fy": 552.5, "_height": 386, "_fx": 552.5,
              "_width": 516, "_skew": 0.0, "_K": 0, "_frame": "phoxi"}


def test_autolab_intrinsics_as_dex_net_data_ship_them(tmp_path):
    path = tmp_path / "phoxi.intr"
    write_json(path, PHOXI_INTR)
    assert read_intrinsics(path) == CameraIntrinsics(516, 386, 552.5, 552.5, 255.5, 191.75)


@pytest.mark.parametrize(("change", "problem"), [
    ({"_skew": 1.5}, "_skew is 1.5; only cameras without skew"),
    ({"_cy": None}, "lacks _cy"),
    ({"_width": "516"}, "width must be a number"),
])
def test_malformed_autolab_intrinsics(tmp_path, change, problem):
    data = {k: v for k, v in {**PHOXI_INTR, **change}.items() if v is not None}
    path = tmp_path / "bad.intr"
    write_json(path, data)
    with pytest.raises(InputError, match=problem) as info:
        read_intrinsics(path)
    assert str(path) in str(info.value)


def test_frame_folder_as_dex_net_stores_it(tmp_path):
    # A depth array H x W x 1 in metres beside AutoLab intrinsics.
    write_json(tmp_path / "intrinsics.intr", {**PHOXI_INTR, "_width": 8, "_height": 6,
                                              "_cx": 3.5, "_cy": 2.5})
    np.save(tmp_path / "depth.npy", np.full((6, 8, 1), 0.7, dtype=np.float32))
    frame = read_frame(tmp_path)
    assert frame.intrinsics == CameraIntrinsics(8, 6, 552.5, 552.5, 3.5, 2.5)
    assert frame.depth_m.shape == (6, 8)
    np.testing.assert_allclose(frame.depth_m, 0.7)
    write_json(tmp_path / "intrinsics.json", {"width": 8, "height": 6, "fx": 5, "fy": 5,
                                              "cx": 3.5, "cy": 2.5})
    with pytest.raises(InputError, match="has intrinsics.json and intrinsics.intr; keep one"):
        read_frame(tmp_path)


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
         r"median depth 0.001 m is implausible .* is the depth scale 1 \(metres\), not 1000\? "
         r"pass --depth-scale 1"),
        ("mm.npy", lambda p: np.save(p, np.full((6, 8), 800.0)),
         r"is the depth scale 1000 \(millimetres\), not 1\? a depth .npy holds metres"),
        ("far.npy", lambda p: np.save(p, np.full((6, 8), 7.8)),
         r"median depth 7.80 m is implausible for a tabletop"),
        ("near.npy", lambda p: np.save(p, np.full((6, 8), 0.05)),
         r"median depth 0.05 m is implausible .* no common depth scale"),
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


def test_rgb_of_another_aspect_ratio_and_16_bit(tmp_path):
    write_png(tmp_path / "c.png", np.zeros((6, 10, 3), np.uint8))
    with pytest.raises(InputError, match="10 x 6 pixels but the depth is 640 x 480") as info:
        read_rgb(tmp_path / "c.png", KINECT_V1)
    assert str(tmp_path / "c.png") in str(info.value)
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


# --------------------------------------------------------------------------- real frames, scales

REAL = Path(__file__).parent / "data" / "real"
SR300_DEPTH = REAL / "arc-bin" / "input-0.depth.png"
SR300_K = REAL / "arc-bin" / "camera-0.intrinsics.txt"


def test_sr300_png_with_its_depth_scale_is_a_tabletop_distance():
    depth = read_depth(SR300_DEPTH, depth_scale=10000)
    median = float(np.median(depth[depth > 0]))
    assert depth.shape == (480, 640) and depth.dtype == np.float32
    assert 0.3 < median < 1.5


def test_sr300_png_in_millimetres_names_the_likely_scale():
    with pytest.raises(InputError, match=r"is the depth scale 10000 .* pass --depth-scale "
                                         r"10000") as info:
        read_depth(SR300_DEPTH)
    assert str(SR300_DEPTH) in str(info.value) and "\n" not in str(info.value)


def test_matrix_text_intrinsics_take_their_size_from_the_depth():
    camera = read_intrinsics(SR300_K, (480, 640))
    assert (camera.width, camera.height) == (640, 480)
    assert camera.fx == pytest.approx(619.871277) and camera.cy == pytest.approx(238.906021)
    with pytest.raises(InputError, match="without the image size"):
        read_intrinsics(SR300_K)
    frame = read_frame_files(SR300_DEPTH, SR300_K, depth_scale=10000)
    assert frame.intrinsics == camera and frame.source == str(SR300_DEPTH)


@pytest.mark.parametrize(("content", "problem"), [
    ("1 0 2\n0 1 3\n", "9 finite numbers"),
    ("500 0 1\n0 500 2\n1 0 1\n", "row-major camera matrix"),
])
def test_bad_matrix_text_intrinsics(tmp_path, content, problem):
    path = tmp_path / "k.txt"
    path.write_text(content)
    with pytest.raises(InputError, match=problem):
        read_intrinsics(path, (6, 8))


def test_frame_folder_with_matrix_text_intrinsics(tmp_path):
    write_frame(tmp_path, depth_8x6(), SMALL)
    (tmp_path / "intrinsics.json").unlink()
    np.savetxt(tmp_path / "intrinsics.txt", SMALL.matrix)
    assert read_frame(tmp_path).intrinsics == SMALL


def test_depth_scale_from_intrinsics_json_and_the_argument_wins(tmp_path):
    write_png(tmp_path / "depth.png", np.full((6, 8), 7800, np.uint16))
    write_json(tmp_path / "intrinsics.json", {"width": 8, "height": 6, "fx": 500, "fy": 500,
                                              "cx": 3.5, "cy": 2.5, "depth_scale": 10000})
    assert read_depth_scale(tmp_path / "intrinsics.json") == 10000
    np.testing.assert_allclose(read_frame(tmp_path).depth_m, 0.78, rtol=1e-6)
    np.testing.assert_allclose(read_frame(tmp_path, depth_scale=5000).depth_m, 1.56, rtol=1e-6)
    with pytest.raises(InputError, match="not 1000"):
        read_frame(tmp_path, depth_scale=1000)
    write_json(tmp_path / "intrinsics.json", {"width": 8, "height": 6, "fx": 500, "fy": 500,
                                              "cx": 3.5, "cy": 2.5, "depth_scale": -1})
    with pytest.raises(InputError, match="depth_scale must be a positive number"):
        read_frame(tmp_path)


def test_dexnet_h_w_1_npy_is_accepted(tmp_path):
    depth = depth_8x6()[:, :, None]
    np.save(tmp_path / "d.npy", depth.astype(np.float32))
    back = read_depth(tmp_path / "d.npy", SMALL)
    assert back.shape == (6, 8)
    np.testing.assert_allclose(back, np.nan_to_num(depth[:, :, 0]), rtol=1e-6)
    assert check_depth(np.full((6, 8, 1), 0.8), SMALL).shape == (6, 8)
    with pytest.raises(InputError, match="2-D"):
        check_depth(np.full((6, 8, 2), 0.8), SMALL)


def test_check_depth_names_the_likely_scale_and_keeps_virtual_depth():
    with pytest.raises(InputError, match=r"1/10000 m \(depth scale 10000: 0.78 m\)"):
        check_depth(np.full((6, 8), 7800.0), SMALL)
    # A virtual camera may look from 6 m or from 5 cm: only the file readers refuse that.
    assert check_depth(np.full((6, 8), 6.0), SMALL).shape == (6, 8)
    assert check_depth(np.full((6, 8), 0.05), SMALL).shape == (6, 8)


@pytest.mark.parametrize("factor", [2, 0.5])
def test_rgb_of_another_resolution_is_scaled_to_the_depth(tmp_path, factor):
    big = np.zeros((int(6 * factor), int(8 * factor), 3), np.uint8)
    big[..., 2] = 200  # red in OpenCV's order
    write_png(tmp_path / "c.png", big)
    rgb = read_rgb(tmp_path / "c.png", SMALL)
    assert rgb.shape == (6, 8, 3)
    assert (rgb[..., 0] == 200).all() and (rgb[..., 1:] == 0).all()
