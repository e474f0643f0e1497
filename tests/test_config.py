"""Configuration: the paper's defaults, TOML files and overrides, with clear errors."""

import pytest

from skelgrasp.config import DetectorConfig, load_settings, parse_overrides
from skelgrasp.errors import InputError
from skelgrasp.types import WSG50


def test_paper_defaults():
    config, gripper = load_settings(None)
    assert (config.radius_m, config.threshold, config.depth_threshold_m) == (0.02, 0.35, 0.03)
    assert (gripper.max_opening_m, gripper.finger_thickness_m) == (0.10, 0.025)
    assert gripper == WSG50


def test_toml_overrides_detector_and_gripper(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('[detector]\nradius_m = 0.03\nfill = "polygon"\nstride_px = 2\n'
                    '[gripper]\nmax_opening_m = 0.085\n')
    config, gripper = load_settings(path)
    assert config.radius_m == 0.03 and config.fill == "polygon" and config.stride_px == 2
    assert gripper.max_opening_m == 0.085 and gripper.finger_thickness_m == 0.025


def test_overrides_from_the_command_line():
    config = DetectorConfig().replace(**parse_overrides(["threshold=0.4", "fill=polygon"]))
    assert config.threshold == 0.4 and config.fill == "polygon"


@pytest.mark.parametrize("text, message", [
    ("radius_m = 0.0\n", "radius_m must be positive"),
    ("radius = 1\n", "unknown parameter"),
    ("threshold = 'high'\n", "threshold must be a number"),
    ("stride_px = 1.5\n", "stride_px must be an integer, got 1.5"),
    ("fill = 'magic'\n", "fill must be"),
    ("radius_m = \n", "not valid TOML"),
    ("[gripper]\nmax_opening_m = -1\n", "gripper"),
    ("grip_depth_m = -0.02\n", "grip_depth_m must be >= 0, got -0.02"),
    ("min_grip_depth_m = 0\n", "min_grip_depth_m must be above 0 and at most grip_depth_m"),
    ("min_grip_depth_m = 0.04\n", r"at most grip_depth_m \(0.03\), got 0.04"),
    ("friction_coefficient = 0\n", "friction_coefficient must be positive"),
    ("preshape_clearance_m = -0.01\n", "preshape_clearance_m must be >= 0"),
    ("split_step_m = -1\n", "split_step_m must be >= 0"),
    ("top_k = 0\n", "top_k must be an integer >= 1"),
    ("dropout_obstacle_m = -0.01\n", "dropout_obstacle_m must be >= 0, got -0.01"),
    ("max_judged = -1\n", r"max_judged must be an integer >= 0 \(0: no bound\), got -1"),
])
def test_bad_files(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        load_settings(path)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_settings(tmp_path / "none.toml")


def test_bad_override():
    with pytest.raises(InputError, match="NAME=VALUE"):
        parse_overrides(["radius_m"])


def test_presets_paper_and_default(tmp_path):
    from skelgrasp.config import preset_config

    assert preset_config("paper") == DetectorConfig(view="camera", max_objects=5,
                                                    compared_objects=0)
    assert preset_config("default") == DetectorConfig()
    file = tmp_path / "p.toml"
    file.write_text('[detector]\npreset = "paper"\nradius_m = 0.03\n')
    config, _ = load_settings(file)
    assert config == DetectorConfig(view="camera", max_objects=5, compared_objects=0,
                                    radius_m=0.03)
    # A preset named by the caller (the command line's --preset) wins over the file's.
    config, _ = load_settings(file, preset="default")
    assert config == DetectorConfig(radius_m=0.03)
    file.write_text('[detector]\npreset = "fast"\n')
    with pytest.raises(InputError, match="unknown preset 'fast'; choose from default, paper"):
        load_settings(file)
