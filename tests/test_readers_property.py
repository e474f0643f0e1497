"""Property tests of every frame reader: random and corrupted bytes and values go in, and
out comes either a usable frame or an InputError of one line, never another exception.

About 10^4 cases in all (each test's count is below; SKELGRASP_PROPERTY_SCALE multiplies
them for a longer hunt). Cases are derived from a fixed seed, so a run is repeatable and a
failure shows the smallest input that still fails.
"""

import io
import json
import math
import os
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from helpers.optional import require

require("hypothesis", "needs the dev extra's hypothesis")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

from skelgrasp.cloud import check_depth, check_tabletop_depth  # noqa: E402
from skelgrasp.errors import InputError  # noqa: E402
from skelgrasp.io import (  # noqa: E402
    Frame,
    frame_from_cloud,
    read_cloud,
    read_depth,
    read_depth_scale,
    read_frame,
    read_intrinsics,
    read_rgb,
    write_cloud,
    write_depth_png,
    write_intrinsics,
    write_rgb_png,
)
from skelgrasp.types import CameraIntrinsics  # noqa: E402

SCALE = int(os.environ.get("SKELGRASP_PROPERTY_SCALE", "1"))


def cases(n: int) -> settings:
    return settings(max_examples=n * SCALE, deadline=None, database=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


CAMERA = CameraIntrinsics(width=16, height=12, fx=20.0, fy=20.0, cx=7.5, cy=5.5)
WORK = Path(tempfile.mkdtemp(prefix="skelgrasp-prop-"))


def write(name: str, data: bytes) -> Path:
    path = WORK / name
    path.write_bytes(data)
    return path


def one_line(call, *args, **kwargs):
    """The reader's result, or None after an InputError of one line naming a problem."""
    try:
        return call(*args, **kwargs)
    except InputError as err:
        message = str(err)
        assert message and "\n" not in message and len(message) < 1000, repr(message)
        return None


def check_frame_depth(depth: np.ndarray, camera: CameraIntrinsics | None = None) -> None:
    assert depth.ndim == 2 and np.issubdtype(depth.dtype, np.floating)
    assert not np.any(depth < 0)
    if camera is not None:
        assert depth.shape == camera.shape


def check_camera(camera: CameraIntrinsics) -> None:
    assert camera.width > 0 and camera.height > 0 and camera.fx > 0 and camera.fy > 0
    assert all(math.isfinite(v) for v in (camera.fx, camera.fy, camera.cx, camera.cy))


# --------------------------------------------------------------------------- valid files

def _depth_mm() -> np.ndarray:
    depth = np.full(CAMERA.shape, 800, np.uint16)
    depth[4:8, 5:11] = 740
    depth[0, 0] = 0
    return depth


def _valid_files() -> dict[str, bytes]:
    """One valid file of each kind, to corrupt."""
    files: dict[str, bytes] = {}
    write_depth_png(WORK / "v.png", _depth_mm() / 1000.0)
    files["depth.png"] = (WORK / "v.png").read_bytes()
    buffer = io.BytesIO()
    np.save(buffer, _depth_mm().astype(np.float32) / 1000)
    files["depth.npy"] = buffer.getvalue()
    write_intrinsics(WORK / "v.json", CAMERA)
    files["intrinsics.json"] = (WORK / "v.json").read_bytes()
    files["intrinsics.txt"] = b"20 0 7.5\n0 20 5.5\n0 0 1\n"
    rgb = np.random.default_rng(0).integers(0, 255, CAMERA.shape + (3,), dtype=np.uint8)
    write_rgb_png(WORK / "v_rgb.png", rgb)
    files["rgb.png"] = (WORK / "v_rgb.png").read_bytes()
    files["rgb.jpg"] = cv2.imencode(".jpg", rgb)[1].tobytes()
    try:
        rows, cols = np.indices(CAMERA.shape)
        z = _depth_mm() / 1000.0
        points = np.stack([(cols - CAMERA.cx) * z / CAMERA.fx,
                           (rows - CAMERA.cy) * z / CAMERA.fy, z], axis=-1)
        points[0, 0] = np.nan
        for name, kwargs in [("cloud_ascii.pcd", {"encoding": "ascii"}),
                             ("cloud_binary.pcd", {"encoding": "binary"}),
                             ("cloud_compressed.pcd", {"encoding": "binary_compressed"}),
                             ("cloud_ascii.ply", {"binary": False}),
                             ("cloud_binary.ply", {"binary": True})]:
            write_cloud(WORK / name, points, rgb=rgb, **kwargs)
            files[name] = (WORK / name).read_bytes()
    except InputError:
        pass  # no clouds extra: the cloud tests skip
    return files


VALID = _valid_files()


@st.composite
def corrupted(draw, base: bytes) -> bytes:
    """``base`` with some bytes overwritten, a slice cut out or repeated, or cut short."""
    data = bytearray(base)
    for _ in range(draw(st.integers(0, 6))):
        if not data:
            break
        kind = draw(st.sampled_from(["set", "set", "cut", "copy", "insert"]))
        i = draw(st.integers(0, len(data) - 1))
        if kind == "set":
            data[i] = draw(st.integers(0, 255))
        elif kind == "cut":
            del data[i:i + draw(st.integers(1, 64))]
        elif kind == "copy":
            data[i:i] = data[i:i + draw(st.integers(1, 64))]
        else:
            data[i:i] = draw(st.binary(min_size=1, max_size=16))
    if draw(st.booleans()):
        data = data[:draw(st.integers(0, len(data)))]
    return bytes(data)


def mutated_or_random(name: str) -> st.SearchStrategy[bytes]:
    return st.one_of(corrupted(VALID[name]), st.binary(max_size=256))


# --------------------------------------------------------------------------- intrinsics

JSON_NUMBERS = st.one_of(
    st.integers(-10**6, 10**6), st.integers(), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, -1, 16, 12, 20.0, 7.5, 1e308, -0.0, 10**400]))
JSON_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), JSON_NUMBERS, st.text(max_size=8)),
    lambda inner: st.one_of(st.lists(inner, max_size=10),
                            st.dictionaries(st.text(max_size=5), inner, max_size=4)),
    max_leaves=6)
KEYS = ["width", "height", "fx", "fy", "cx", "cy", "depth_scale", "intrinsic_matrix"]


@st.composite
def intrinsics_json(draw) -> bytes:
    data = {key: draw(st.one_of(JSON_NUMBERS, JSON_VALUES))
            for key in draw(st.lists(st.sampled_from(KEYS), unique=True))}
    if draw(st.booleans()):
        data.update({"width": 16, "height": 12})
    if "intrinsic_matrix" in data and draw(st.booleans()):
        data["intrinsic_matrix"] = draw(st.lists(JSON_NUMBERS, min_size=9, max_size=9))
    top = draw(st.sampled_from(["object", "object", "object", "other"]))
    value = data if top == "object" else draw(JSON_VALUES)
    return json.dumps(value).encode()


@cases(1200)
@given(intrinsics_json())
def test_intrinsics_json_values(data):
    path = write("intrinsics.json", data)
    camera = one_line(read_intrinsics, path)
    if camera is not None:
        check_camera(camera)
    scale = one_line(read_depth_scale, path)
    assert scale is None or (math.isfinite(scale) and scale > 0)


MATRIX_WORDS = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                         st.integers().map(str), st.sampled_from(["0", "1", "nan", "x", "1e999"]))


@cases(1000)
@given(st.one_of(
    st.lists(MATRIX_WORDS, max_size=12).map(lambda w: " ".join(w).encode()),
    mutated_or_random("intrinsics.txt"), mutated_or_random("intrinsics.json")),
    st.sampled_from(["intrinsics.txt", "intrinsics.json"]),
    st.sampled_from([None, (12, 16)]))
def test_intrinsics_files_of_any_bytes(data, name, shape):
    camera = one_line(read_intrinsics, write(name, data), shape)
    if camera is not None:
        check_camera(camera)


# --------------------------------------------------------------------------- depth


@st.composite
def encoded_images(draw) -> bytes:
    dtype = draw(st.sampled_from([np.uint8, np.uint16]))
    channels = draw(st.sampled_from([1, 3, 4]))
    shape = (draw(st.integers(1, 20)), draw(st.integers(1, 20)))
    shape = shape if channels == 1 else shape + (channels,)
    image = draw(hnp.arrays(dtype, shape, elements=st.integers(0, np.iinfo(dtype).max)))
    if draw(st.booleans()):  # a plausible tabletop somewhere in it
        image[...] = np.asarray(draw(st.sampled_from([800, 740, 0, 65535, 4]))).astype(dtype)
    ext = ".png" if dtype == np.uint16 else draw(st.sampled_from([".png", ".jpg", ".bmp"]))
    ok, buffer = cv2.imencode(ext, image)
    assert ok
    return buffer.tobytes()


DEPTH_SCALES = st.sampled_from([None, 1000.0, 5000.0, 1.0, 0.0, -1.0, float("nan"),
                                float("inf"), 1e-300, 1e300])


@cases(1200)
@given(encoded_images(), st.sampled_from([None, CAMERA]), DEPTH_SCALES, st.booleans())
def test_depth_png_of_any_image(data, camera, scale, tabletop):
    depth = one_line(read_depth, write("depth.png", data), camera, scale, tabletop=tabletop)
    if depth is not None:
        check_frame_depth(depth, camera)


@cases(1200)
@given(mutated_or_random("depth.png"), st.sampled_from([None, CAMERA]), DEPTH_SCALES)
def test_depth_png_of_corrupted_bytes(data, camera, scale):
    depth = one_line(read_depth, write("depth.png", data), camera, scale)
    if depth is not None:
        check_frame_depth(depth, camera)


NPY_DTYPES = st.one_of(hnp.floating_dtypes(), hnp.integer_dtypes(), hnp.boolean_dtypes(),
                       hnp.complex_number_dtypes(), hnp.datetime64_dtypes(),
                       hnp.byte_string_dtypes(max_len=4), hnp.unicode_string_dtypes(max_len=4),
                       st.just(np.dtype([("x", "<f4"), ("y", "<f4")])))


@st.composite
def npy_arrays(draw) -> bytes:
    dtype = draw(NPY_DTYPES)
    shape = draw(st.sampled_from([(12, 16), (12, 16, 1), (12, 16, 3), (0, 16), (5,), (),
                                  (2, 3, 4, 1), (12, 1)]))
    array = draw(hnp.arrays(dtype, shape))
    if draw(st.booleans()) and np.issubdtype(dtype, np.floating):
        array[...] = draw(st.sampled_from([0.8, 800.0, -0.1, 0.0, float("nan"), 0.08]))
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


@cases(1200)
@given(st.one_of(npy_arrays(), mutated_or_random("depth.npy")),
       st.sampled_from([None, CAMERA]), st.booleans())
def test_depth_npy_of_any_array_or_bytes(data, camera, tabletop):
    depth = one_line(read_depth, write("depth.npy", data), camera, tabletop=tabletop)
    if depth is not None:
        check_frame_depth(depth, camera)
        assert np.all(np.isfinite(depth))


@cases(800)
@given(st.one_of(
    hnp.arrays(st.one_of(hnp.floating_dtypes(), hnp.integer_dtypes(), hnp.boolean_dtypes()),
               hnp.array_shapes(min_dims=0, max_dims=4, max_side=20)),
    hnp.arrays(np.float64, (12, 16), elements=st.floats(allow_nan=True, allow_infinity=True))),
    st.sampled_from([None, CAMERA]), st.sampled_from([None, 1000.0, 1.0]))
def test_depth_arrays_as_a_detector_gets_them(array, camera, scale):
    depth = one_line(check_depth, array, camera)
    if depth is not None:
        # What no camera measures (NaN, negative, infinite) is missing depth to the steps.
        assert depth.ndim == 2 and np.issubdtype(depth.dtype, np.floating)
        assert camera is None or depth.shape == camera.shape
        one_line(check_tabletop_depth, depth, "depth", scale)


# --------------------------------------------------------------------------- colour


@cases(1000)
@given(st.one_of(encoded_images(), mutated_or_random("rgb.png"),
                 mutated_or_random("rgb.jpg")),
       st.sampled_from([None, CAMERA]), st.sampled_from(["rgb.png", "rgb.jpg"]))
def test_rgb_of_any_image_or_bytes(data, camera, name):
    rgb = one_line(read_rgb, write(name, data), camera)
    if rgb is not None:
        assert rgb.dtype == np.uint8 and rgb.ndim == 3 and rgb.shape[2] == 3
        if camera is not None:
            assert rgb.shape[:2] == camera.shape


# --------------------------------------------------------------------------- clouds

CLOUDS = sorted(name for name in VALID if name.startswith("cloud_"))


def check_cloud_frame(path: Path) -> None:
    points = one_line(read_cloud, path)
    if points is not None:
        assert points.ndim in (2, 3) and points.shape[-1] == 3
    frame = one_line(frame_from_cloud, path)
    if frame is not None:
        check_camera(frame.intrinsics)
        check_frame_depth(frame.depth_m, frame.intrinsics)
        assert frame.rgb is None or frame.rgb.shape == frame.intrinsics.shape + (3,)


@st.composite
def pcd_headers(draw) -> bytes:
    """A PCD header whose fields hold random words and numbers, then random data."""
    def field(name: str, good: str) -> str:
        value = draw(st.one_of(st.just(good), st.text(
            alphabet="0123456789 -.xyzrgbaFUIascii", max_size=12)))
        return f"{name} {value}"
    lines = ["# .PCD v0.7", field("VERSION", "0.7"), field("FIELDS", "x y z"),
             field("SIZE", "4 4 4"), field("TYPE", "F F F"), field("COUNT", "1 1 1"),
             field("WIDTH", "4"), field("HEIGHT", "3"), field("VIEWPOINT", "0 0 0 1 0 0 0"),
             field("POINTS", "12"),
             field("DATA", draw(st.sampled_from(["ascii", "binary", "binary_compressed"])))]
    if draw(st.booleans()):
        del lines[draw(st.integers(1, len(lines) - 1))]
    body = draw(st.one_of(st.binary(max_size=200), st.lists(
        st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=40).map(
        lambda v: "\n".join(" ".join(repr(x) for x in v[i:i + 3])
                            for i in range(0, len(v), 3)).encode())))
    return ("\n".join(lines) + "\n").encode() + body


@pytest.mark.skipif(not CLOUDS, reason="the clouds extra (pypcd4, plyfile) is not installed")
@cases(1000)
@given(st.data())
def test_pcd_of_corrupted_or_random_bytes(data):
    name = data.draw(st.sampled_from([n for n in CLOUDS if n.endswith(".pcd")]))
    raw = data.draw(st.one_of(corrupted(VALID[name]), pcd_headers()))
    check_cloud_frame(write("cloud.pcd", raw))


@st.composite
def ply_headers(draw) -> bytes:
    fmt = draw(st.sampled_from(["ascii", "binary_little_endian", "binary_big_endian", "x"]))
    count = draw(st.sampled_from(["12", "0", "-1", "999999999", "a", "3"]))
    kind = draw(st.sampled_from(["float", "double", "uchar", "int", "list uchar int", "bogus"]))
    grid = draw(st.sampled_from(["obj_info num_cols 4\nobj_info num_rows 3\n",
                                 "comment width 4 height 3\n", "", "obj_info num_cols 0\n",
                                 "obj_info num_cols 99999999999\nobj_info num_rows 2\n"]))
    header = (f"ply\nformat {fmt} 1.0\n{grid}element vertex {count}\n"
              f"property {kind} x\nproperty {kind} y\nproperty {kind} z\nend_header\n")
    return header.encode() + draw(st.binary(max_size=200))


@pytest.mark.skipif(not CLOUDS, reason="the clouds extra (pypcd4, plyfile) is not installed")
@cases(900)
@given(st.data())
def test_ply_of_corrupted_or_random_bytes(data):
    name = data.draw(st.sampled_from([n for n in CLOUDS if n.endswith(".ply")]))
    raw = data.draw(st.one_of(corrupted(VALID[name]), ply_headers()))
    check_cloud_frame(write("cloud.ply", raw))


# --------------------------------------------------------------------------- frame folders

FOLDER_FILES = ["depth.png", "depth.npy", "intrinsics.json", "intrinsics.txt", "rgb.png"]


@cases(500)
@given(st.data())
def test_frame_folders_of_any_files(data):
    folder = Path(tempfile.mkdtemp(dir=WORK))
    for name in data.draw(st.lists(st.sampled_from(FOLDER_FILES), unique=True, max_size=4)):
        raw = data.draw(st.one_of(st.just(VALID[name]), corrupted(VALID[name]),
                                  st.binary(max_size=64)))
        (folder / name).write_bytes(raw)
    frame = one_line(read_frame, folder, data.draw(DEPTH_SCALES))
    if frame is not None:
        assert isinstance(frame, Frame)
        check_camera(frame.intrinsics)
        check_frame_depth(frame.depth_m, frame.intrinsics)
        assert frame.rgb is None or frame.rgb.shape == frame.intrinsics.shape + (3,)
