"""Dotted overrides (detector.NAME, gripper.NAME) and configurations written back as TOML."""

import pytest

from skelgrasp.config import (
    apply_overrides,
    load_settings,
    parse_overrides,
    preset_config,
    settings_toml,
)
from skelgrasp.errors import InputError
from skelgrasp.types import WSG50


def test_dotted_and_bare_keys_reach_the_detector_and_the_gripper():
    config, gripper = apply_overrides(preset_config("default"), WSG50, parse_overrides(
        ["detector.depth_threshold_m=0.04", "smooth_px=3", "gripper.max_opening_m=0.09",
         "detector.fill=polygon"]))
    assert (config.depth_threshold_m, config.smooth_px, config.fill) == (0.04, 3, "polygon")
    assert isinstance(config.smooth_px, int)
    assert gripper.max_opening_m == 0.09 and gripper.finger_thickness_m == 0.025


@pytest.mark.parametrize("pair, words", [
    ("camera.fx=500", "detector.NAME or gripper.NAME"),
    ("detector.nope=1", "unknown parameter(s) nope"),
    ("gripper.nope=1", "gripper: unknown parameter(s) nope"),
    ("gripper.max_opening_m=wide", "gripper: max_opening_m must be a number"),
    ("gripper.max_opening_m=0.2", "palm_length_m"),  # the palm must hold the open fingers
    ("detector.stride_px=1.5", "stride_px must be an integer, got 1.5"),
])
def test_bad_overrides_name_the_problem(pair, words):
    with pytest.raises(InputError) as err:
        apply_overrides(preset_config("default"), WSG50, parse_overrides([pair]))
    assert words in str(err.value)


@pytest.mark.parametrize("preset", ["default", "paper"])
def test_a_configuration_written_as_toml_reads_back_the_same(tmp_path, preset):
    config, gripper = apply_overrides(preset_config(preset), WSG50, {
        "detector.depth_threshold_m": 0.0215, "detector.max_objects": 7,
        "detector.shadows": "hidden", "gripper.finger_length_m": 0.055,
        "gripper.grip_force_n": 35.5})
    path = tmp_path / "best.toml"
    path.write_text(settings_toml(config, gripper, preset))
    assert load_settings(path) == (config, gripper)
    text = path.read_text()
    assert f'preset = "{preset}"' in text and "radius_m" not in text  # only what differs
