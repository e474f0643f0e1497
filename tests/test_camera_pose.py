"""--camera-pose: T_base_camera files, grasps mapped into the base frame, every error path."""

import json
import math

import numpy as np
import pytest
from helpers.ros import detect_lines, folder_lines
from scipy.spatial.transform import Rotation

from skelgrasp.cli import main
from skelgrasp.errors import InputError
from skelgrasp.robot_frame import read_camera_pose
from skelgrasp.samples import sample_frames
from skelgrasp.types import GraspPose

# A camera 1 m above the base, 0.5 m along its x, looking straight down (a half turn about x).
T_DOWN = np.array([[1.0, 0.0, 0.0, 0.5],
                   [0.0, -1.0, 0.0, 0.0],
                   [0.0, 0.0, -1.0, 1.0],
                   [0.0, 0.0, 0.0, 1.0]])


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_known_transform_maps_position_and_orientation(tmp_path):
    pose = read_camera_pose(_write(tmp_path, "t.json", json.dumps({"matrix": T_DOWN.tolist()})))
    grasp = GraspPose(position_m=(0.1, 0.2, 0.7), orientation_xyzw=(0.0, 0.0, 0.0, 1.0),
                      opening_m=0.1, object_width_m=0.05)
    position, orientation = pose.grasp_in_base(grasp)
    # Worked by hand: x stays, y and z flip, then the offset.
    assert position == pytest.approx((0.6, -0.2, 0.3), abs=1e-12)
    # The gripper's approach (+z, into the scene) points down in the base frame.
    assert orientation == pytest.approx((1.0, 0.0, 0.0, 0.0), abs=1e-12)
    assert pose.frame_id == "base_link"
    # A gripper turned 90 degrees about its approach: its closing axis +x becomes the
    # camera's +y, the base's -y.
    turned = GraspPose(position_m=(0.0, 0.0, 1.0),
                       orientation_xyzw=tuple(Rotation.from_euler("z", 90, degrees=True)
                                              .as_quat()),
                       opening_m=0.1, object_width_m=0.05)
    position, orientation = pose.grasp_in_base(turned)
    assert position == pytest.approx((0.5, 0.0, 0.0), abs=1e-12)
    axes = Rotation.from_quat(orientation).as_matrix()
    assert axes[:, 0] == pytest.approx((0.0, -1.0, 0.0), abs=1e-12)
    assert axes[:, 2] == pytest.approx((0.0, 0.0, -1.0), abs=1e-12)
    assert orientation[3] >= 0


def test_the_four_forms_give_the_same_pose(tmp_path):
    quat = Rotation.from_matrix(T_DOWN[:3, :3]).as_quat()
    forms = {
        "m.json": json.dumps({"matrix": T_DOWN.tolist(), "frame_id": "world"}),
        "q.json": json.dumps({"position_m": [0.5, 0, 1], "orientation_xyzw": quat.tolist(),
                              "frame_id": "world"}),
        "m.txt": "\n".join(" ".join(f"{v:g}" for v in row) for row in T_DOWN),
        "q.txt": " ".join(f"{v:.17g}" for v in [0.5, 0, 1, *quat]),
    }
    for name, text in forms.items():
        pose = read_camera_pose(_write(tmp_path, name, text))
        assert np.allclose(pose.matrix, T_DOWN, atol=1e-12), name
        assert pose.frame_id == ("world" if name.endswith(".json") else "base_link")


@pytest.mark.parametrize(("name", "text", "problem"), [
    ("missing.json", None, "not found"),
    ("bad.json", "{\"matrix\": [1, 2", "not valid JSON"),
    ("list.json", "[1, 2]", "must hold a JSON object"),
    ("few.txt", "1 2 3", "holds 3 numbers; expected 16"),
    ("words.txt", "one two", "neither JSON nor"),
    ("shear.txt", "1 0.5 0 0  0 1 0 0  0 0 1 0  0 0 0 1", "not a rotation"),
    ("mirror.txt", "-1 0 0 0  0 1 0 0  0 0 1 0  0 0 0 1", "not a rotation"),
    ("row.txt", "1 0 0 0  0 1 0 0  0 0 1 0  0 0 1 1", "last row must be 0 0 0 1"),
    ("norm.txt", "0 0 0  0 0 0 2", "unit quaternion"),
    ("nan.txt", "0 0 nan  0 0 0 1", "finite"),
    ("keys.json", "{\"position_m\": [0, 0, 0]}", "lacks orientation_xyzw"),
    ("both.json", "{\"matrix\": [], \"position_m\": [0, 0, 0]}", "not both"),
    ("extra.json", "{\"translation\": [0, 0, 0]}", "unknown key(s) translation"),
    ("frame.json", "{\"frame_id\": 3, \"position_m\": [0, 0, 0], "
                   "\"orientation_xyzw\": [0, 0, 0, 1]}", "frame_id must be"),
    ("shape.json", "{\"matrix\": [[1, 0, 0], [0, 1, 0]]}", "4 x 4 matrix"),
])
def test_every_bad_file_is_one_line_naming_it(tmp_path, name, text, problem):
    path = tmp_path / name if text is None else _write(tmp_path, name, text)
    with pytest.raises(InputError) as err:
        read_camera_pose(path)
    message = str(err.value)
    assert str(path) in message and problem in message and "\n" not in message


def test_detect_reports_grasps_in_the_base_frame(tmp_path):
    pose_file = _write(tmp_path, "cam.json", json.dumps({"matrix": T_DOWN.tolist(),
                                                          "frame_id": "table"}))
    code, lines = detect_lines([*sample_frames(), "--camera-pose", pose_file], tmp_path)
    assert code == 0
    plain = folder_lines(tmp_path)
    for line, ref in zip(lines, plain, strict=True):
        grasp, expected = line["grasp"], ref["grasp"]
        extra = {"position_base_m", "orientation_base_xyzw", "base_frame"}
        assert set(grasp) == set(expected) | extra
        assert {k: grasp[k] for k in expected} == expected
        p = np.array(expected["position_m"])
        assert grasp["position_base_m"] == pytest.approx(T_DOWN[:3, :3] @ p + T_DOWN[:3, 3])
        base = Rotation.from_quat(grasp["orientation_base_xyzw"]).as_matrix()
        camera = Rotation.from_quat(expected["orientation_xyzw"]).as_matrix()
        assert np.allclose(base, T_DOWN[:3, :3] @ camera, atol=1e-9)
        assert grasp["base_frame"] == "table"
        # A top-down grasp of a camera looking straight down approaches straight down.
        assert base[2, 2] == pytest.approx(-1.0, abs=math.sin(math.radians(5)))


def test_detect_with_a_bad_camera_pose_is_exit_2_and_one_line(tmp_path, capsys):
    bad = _write(tmp_path, "bad.txt", "1 2 3")
    code = main(["detect", str(sample_frames()[0]), "--camera-pose", str(bad)])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and str(bad) in err and "holds 3 numbers" in err
