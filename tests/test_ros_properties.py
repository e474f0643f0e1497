"""Property tests (hypothesis, 10^4 cases in all): any Image and CameraInfo message decodes to a
frame or one InputError line, valid ones to exactly their values; any damaged bag reads as
frames and one-line errors; any camera pose file is a rigid transform or one line."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from helpers.ros import require_rosbags

from skelgrasp.errors import InputError
from skelgrasp.io import Frame
from skelgrasp.sensors.messages import COLOUR_ENCODINGS, DEPTH_ENCODINGS, frame_from_messages
from skelgrasp.types import CameraIntrinsics

pytest.importorskip("hypothesis", reason="needs hypothesis (the dev extra)")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

SETTINGS = {"deadline": None, "derandomize": True, "database": None,
            "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large]}


def _header(sec, nsec):
    return SimpleNamespace(stamp=SimpleNamespace(secs=sec, nsecs=nsec), frame_id="c")


def _one_line(err):
    text = str(err)
    assert text and "\n" not in text and "Traceback" not in text
    return text


def _info(width, height, k):
    return SimpleNamespace(header=_header(1, 2), width=width, height=height, K=k)


sizes = st.integers(min_value=-2, max_value=9)
numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(-10, 10), st.just(None), st.text(max_size=3))


@st.composite
def any_messages(draw):
    width, height = draw(sizes), draw(sizes)
    encoding = draw(st.sampled_from([*DEPTH_ENCODINGS, *COLOUR_ENCODINGS, "bayer_rggb8",
                                     "", "16SC1"]))
    step = draw(st.integers(-4, 40))
    data = draw(st.one_of(st.binary(max_size=400),
                          st.binary(min_size=max(step * max(height, 0), 0),
                                    max_size=max(step * max(height, 0), 0) + 8)))
    depth = SimpleNamespace(header=_header(draw(st.integers(0, 2**31)),
                                           draw(st.integers(0, 10**9 - 1))),
                            width=width, height=height, encoding=encoding, step=step,
                            is_bigendian=draw(st.integers(0, 1)), data=data)
    k = draw(st.one_of(st.lists(numbers, max_size=10),
                       st.lists(st.floats(-1e3, 1e3), min_size=9, max_size=9), st.none()))
    info = _info(draw(sizes), draw(sizes), k)
    rgb = draw(st.one_of(st.none(), st.builds(
        SimpleNamespace, header=st.just(_header(1, 2)), width=sizes, height=sizes,
        encoding=st.sampled_from([*COLOUR_ENCODINGS, "16UC1", "yuv422"]),
        step=st.integers(-3, 40), is_bigendian=st.just(0), data=st.binary(max_size=300))))
    return depth, info, rgb


@settings(max_examples=5000, **SETTINGS)
@given(any_messages())
def test_any_message_is_a_frame_or_one_line(messages):
    depth, info, rgb = messages
    try:
        frame = frame_from_messages(depth, info, rgb, source="/depth@1.2")
    except InputError as err:
        assert _one_line(err).startswith("/depth@1.2: ")
        return
    assert isinstance(frame, Frame)
    assert frame.depth_m.shape == (depth.height, depth.width) == frame.intrinsics.shape
    assert frame.depth_m.dtype == np.float32 and np.isfinite(frame.depth_m).all()
    assert (frame.depth_m >= 0).all() and (frame.depth_m > 0).any()
    if frame.rgb is not None:
        assert frame.rgb.shape == (*frame.intrinsics.shape, 3) and frame.rgb.dtype == np.uint8


@st.composite
def valid_depth(draw):
    height, width = draw(st.integers(1, 8)), draw(st.integers(1, 8))
    raw = np.frombuffer(draw(st.binary(min_size=2 * height * width,
                                       max_size=2 * height * width)), dtype="<u2")
    # Missing pixels among millimetres a tabletop camera sees.
    mm = np.where(raw % 5 == 0, 0, 200 + raw % 2801).astype(np.uint16).reshape(height, width)
    encoding = draw(st.sampled_from(["16UC1", "mono16", "32FC1"]))
    big = draw(st.booleans())
    pad = draw(st.integers(0, 5))
    if encoding == "32FC1":
        values = (mm.astype(np.float32) / np.float32(1000)).astype(">f4" if big else "<f4")
        values = np.where(mm == 0, np.float32(draw(st.sampled_from([0.0, math.nan]))), values
                          ).astype(values.dtype)
    else:
        values = mm.astype(">u2" if big else "<u2")
    rows = values.view(np.uint8).reshape(height, -1)
    padded = np.concatenate([rows, np.full((height, pad), 7, np.uint8)], axis=1)
    image = SimpleNamespace(header=_header(3, 4), width=width, height=height,
                            encoding=encoding, step=padded.shape[1], is_bigendian=int(big),
                            data=padded.tobytes())
    return image, mm


@settings(max_examples=2500, **SETTINGS)
@given(valid_depth())
def test_valid_depth_decodes_to_its_values_exactly(case):
    image, mm = case
    info = _info(image.width, image.height, [5.0, 0, 2.0, 0, 5.0, 2.0, 0, 0, 1])
    if not mm.any():
        with pytest.raises(InputError, match="no valid depth"):
            frame_from_messages(image, info, source="d")
        return
    frame = frame_from_messages(image, info, source="d")
    # The same float32 metres a millimetre PNG gives (skelgrasp.io.read_depth).
    expected = mm.astype(np.float32) / np.float32(1000)
    assert np.array_equal(frame.depth_m, expected)
    assert frame.intrinsics == CameraIntrinsics(image.width, image.height, 5.0, 5.0, 2.0, 2.0)


@settings(max_examples=1500, **SETTINGS)
@given(st.text(alphabet="0123456789.-e +naif{}[]\":,\n", max_size=120),
       st.sampled_from(["pose.txt", "pose.json"]))
def test_any_camera_pose_file_is_rigid_or_one_line(tmp_path_factory, text, name):
    from skelgrasp.robot_frame import read_camera_pose

    path = tmp_path_factory.getbasetemp() / name
    path.write_text(text)
    try:
        pose = read_camera_pose(path)
    except InputError as err:
        assert str(path) in _one_line(err)
        return
    r = pose.matrix[:3, :3]
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-5) and np.linalg.det(r) > 0
    assert np.array_equal(pose.matrix[3], [0, 0, 0, 1])


@pytest.fixture(scope="module")
def tiny_bags(tmp_path_factory):
    """Two small frames as a ROS 1 .bag and a ROS 2 .mcap, as bytes."""
    require_rosbags()
    from skelgrasp.sensors.bags import write_frames_bag

    camera = CameraIntrinsics(width=6, height=4, fx=5.0, fy=5.0, cx=2.5, cy=1.5)
    depth = np.full((4, 6), 0.7, np.float32)
    depth[1:3, 2:4] = 0.6
    rgb = np.zeros((4, 6, 3), np.uint8)
    frames = [Frame(depth_m=depth, intrinsics=camera, rgb=rgb, source="t")] * 2
    folder = tmp_path_factory.mktemp("tiny")
    out = {}
    for suffix in (".bag", ".mcap"):
        write_frames_bag(folder / f"t{suffix}", frames)
        out[suffix] = (folder / f"t{suffix}").read_bytes()
    return out


@st.composite
def damage(draw, size):
    cut = draw(st.integers(0, size))
    flips = draw(st.lists(st.tuples(st.integers(0, max(size - 1, 0)), st.integers(1, 255)),
                          max_size=4))
    return cut, flips


@settings(max_examples=500, **SETTINGS)
@given(st.data())
@pytest.mark.parametrize("suffix", [".bag", ".mcap"])
def test_any_damaged_bag_reads_as_frames_or_one_line(tiny_bags, tmp_path_factory, suffix,
                                                      data):
    from skelgrasp.sensors.bags import bag_frames

    original = tiny_bags[suffix]
    cut, flips = data.draw(damage(len(original)))
    content = bytearray(original[:cut] if data.draw(st.booleans()) else original)
    for at, xor in flips:
        if at < len(content):
            content[at] ^= xor
    path = tmp_path_factory.getbasetemp() / f"damaged{suffix}"
    path.write_bytes(bytes(content))
    read = 0
    try:
        for frame in bag_frames(path):
            try:
                assert frame.read().depth_m.shape == (4, 6)
                read += 1
            except InputError as err:
                assert frame.label in _one_line(err) or str(path) in str(err)
    except InputError as err:
        assert str(path) in _one_line(err)
    assert read <= 2
    if bytes(content) == original:
        assert read == 2
