"""Piles in totes: the support with nothing behind it, the tote's walls, its whole inside."""

import json
import math

import cv2
import numpy as np
import pytest

from skelgrasp import DetectorConfig, GraspDetector
from skelgrasp.cli import main
from skelgrasp.io import write_frame
from skelgrasp.synthetic import Box, Cylinder, render_posed, tilted_camera, tote
from skelgrasp.view.support import fit_support
from skelgrasp.view.walls import find_walls


def _plane(rng, n, z, half_x, half_y, x0=0.0, y0=0.0):
    """``n`` camera-frame points of a plane facing the camera at depth ``z`` (metres)."""
    xy = rng.uniform(-1, 1, (n, 2)) * (half_x, half_y) + (x0, y0)
    return np.column_stack([xy, z + rng.normal(0, 0.002, n)])


def test_the_support_is_the_floor_under_a_package_not_the_package():
    rng = np.random.default_rng(0)
    # A package lying on a pile, the largest plane in view, 6 cm above the bin's floor,
    # which shows around it in less area.
    package = _plane(rng, 4000, 0.74, 0.15, 0.12)
    floor = np.concatenate([_plane(rng, 1500, 0.80, 0.05, 0.15, x0=-0.2),
                            _plane(rng, 1500, 0.80, 0.05, 0.15, x0=0.2)])
    plane, _ = fit_support(np.concatenate([package, floor]), tolerance_m=0.01,
                           iterations=200, behind_m=0.35)
    assert plane.source == "fitted"
    assert plane.offset_m == pytest.approx(0.80, abs=0.005)
    # Only what lies within behind_m counts against a plane: a table with the room's floor
    # 70 cm below it beyond its edge stays the support (were the floor counted against the
    # table, the floor would win).
    table = _plane(rng, 3000, 0.80, 0.12, 0.20, x0=-0.1)
    room = _plane(rng, 2500, 1.50, 0.30, 0.30, x0=0.45)
    plane, _ = fit_support(np.concatenate([table, room]), tolerance_m=0.01,
                           iterations=200, behind_m=0.35)
    assert plane.offset_m == pytest.approx(0.80, abs=0.005)


def _tote_samples(rng, inner_x=0.25, inner_y=0.18, wall_h=0.15, step=0.004):
    """Support-frame samples of a tote's four walls (their inner faces) and floor, and a
    tall narrow box inside: ``x``, ``y``, ``h`` and which are raised."""
    xs, ys, hs = [], [], []
    heights = np.arange(0.0, wall_h, step)
    for along, fixed, axis in ((np.arange(-inner_x, inner_x, step), inner_y, 0),
                               (np.arange(-inner_x, inner_x, step), -inner_y, 0),
                               (np.arange(-inner_y, inner_y, step), inner_x, 1),
                               (np.arange(-inner_y, inner_y, step), -inner_x, 1)):
        a, hh = np.meshgrid(along, heights)
        x, y = (a, np.full_like(a, fixed)) if axis == 0 else (np.full_like(a, fixed), a)
        xs.append(x.ravel())
        ys.append(y.ravel())
        hs.append(hh.ravel())
    # A box 10 cm long and 12 cm tall standing inside: its side is not a wall.
    a, hh = np.meshgrid(np.arange(-0.05, 0.05, step), np.arange(0.0, 0.12, step))
    xs.append(a.ravel() + 0.1)
    ys.append(np.full(a.size, 0.05))
    hs.append(hh.ravel())
    x, y, h = (np.concatenate(v).astype(np.float32) for v in (xs, ys, hs))
    h = h + rng.normal(0, 0.002, h.size).astype(np.float32)
    return x, y, h, h > 0.01


def test_the_four_walls_are_found_and_a_box_side_is_not_one():
    x, y, h, raised = _tote_samples(np.random.default_rng(1))
    walls = find_walls(x, y, h, raised, tolerance_m=0.015, min_height_m=0.06,
                       min_length_m=0.2, iterations=200)
    assert walls is not None and len(walls.walls) == 4
    # Each faces into the tote, square to the others.
    normals = sorted((round(w.normal[0]), round(w.normal[1])) for w in walls.walls)
    assert normals == [(-1, 0), (0, -1), (0, 1), (1, 0)]
    for wall in walls.walls:
        assert abs(wall.normal[2]) < 0.05
    # The inside is inside every wall; beyond a wall, or on its samples, is not.
    inside = walls.inside(np.float32([0.0, 0.2, 0.3, 0.0]), np.float32([0.0, 0.1, 0.0, 0.25]),
                          np.float32([0.02, 0.02, 0.02, 0.02]), margin_m=0.03)
    assert inside.tolist() == [True, True, False, False]
    assert walls.top_m == pytest.approx(0.145, abs=0.01)
    box = (np.abs(y - 0.05) < 1e-6) & (np.abs(x - 0.1) <= 0.05)
    assert not walls.samples[box & raised].any()
    # At the samples, what is inside is what the walls' planes say of their coordinates
    # (a sample without depth is not inside).
    x[:5] = y[:5] = h[:5] = np.nan
    walls = find_walls(x, y, h, raised, tolerance_m=0.015, min_height_m=0.06,
                       min_length_m=0.2, iterations=200)
    for margin_m in (-0.015, 0.0, 0.03):
        at_samples = walls.samples_inside(margin_m=margin_m)
        same = np.array_equal(at_samples, walls.inside(x, y, h, margin_m=margin_m))
        assert same and 0 < at_samples.sum() < x.size and not at_samples[:5].any()


def test_no_walls_where_nothing_stands_tall_and_long():
    # Walls 4 cm high (a tray) and a box 12 cm tall but 10 cm long: no tote.
    x, y, h, raised = _tote_samples(np.random.default_rng(2), wall_h=0.04)
    assert find_walls(x, y, h, raised, tolerance_m=0.015, min_height_m=0.06,
                      min_length_m=0.2, iterations=200) is None


@pytest.mark.parametrize("tilt_deg, table_z", [(0, 0.6), (0, 0.5), (25, 0.6), (35, 0.5)])
def test_objects_against_walls_that_run_past_the_image_are_grasped(tilt_deg, table_z):
    # The camera is close enough that the tote's walls run past the image's border: as one
    # surface with them, a box and a can leaning on the walls would be an arm entering the
    # view (and "nothing in the workspace" before walls were told apart).
    rotation, centre = tilted_camera(math.radians(tilt_deg), table_z)
    inner = 0.25
    objects = [Box(x=-inner + 0.03, y=0.0, lx=0.05, ly=0.12, h=0.06),
               Cylinder(x=inner - 0.035, y=0.05, radius=0.03, h=0.07)]
    scene = render_posed(tote(inner=inner, wall_h=0.15) + objects, rotation, centre,
                         table_z=table_z)
    walls = scene.labels.copy()
    assert np.isin(np.concatenate([walls[0], walls[-1], walls[:, 0], walls[:, -1]]),
                   [1, 2, 3, 4]).any()  # the walls do reach the border
    detection = GraspDetector(scene.intrinsics, config=DetectorConfig(top_k=3)).detect(
        scene.depth)
    assert detection.grasps, detection.reason
    for grasp in detection.grasps:
        x, y = (int(round(v)) for v in grasp.rect.center_px)
        assert scene.labels[y, x] in (5, 6)  # on the box or the can, never on a wall


def test_the_json_says_where_the_support_came_from(tmp_path, capsys):
    rotation, centre = tilted_camera(math.radians(25), 0.6)
    scene = render_posed(tote(inner=0.25) + [Box(x=0.0, y=0.0, lx=0.05, ly=0.1, h=0.05)],
                         rotation, centre, table_z=0.6)
    folder = write_frame(tmp_path / "tote", scene.depth, scene.intrinsics)
    assert main(["detect", str(folder)]) == 0
    fitted = json.loads(capsys.readouterr().out)["support"]
    assert fitted["source"] == "fitted" and fitted["estimated"] is True
    plane = ",".join(str(v) for v in (*fitted["normal"], fitted["offset_m"]))
    assert main(["detect", str(folder), f"--support-plane={plane}"]) == 0
    stated = json.loads(capsys.readouterr().out)["support"]
    assert stated["source"] == "stated" and stated["estimated"] is False


def test_a_calibrated_cell_gives_the_support_from_the_tables_height(tmp_path, capsys):
    # A camera 0.6 m above the table, looking straight down: in a base frame whose z is up
    # and whose table stands 0.75 m high, the camera is at z = 1.35 m, its optical axis
    # pointing down (camera z = -base z).
    scene = render_posed([Box(x=0.0, y=0.0, lx=0.05, ly=0.1, h=0.05)],
                         *tilted_camera(0.0, 0.6), table_z=0.6)
    folder = write_frame(tmp_path / "table", scene.depth, scene.intrinsics)
    pose = tmp_path / "pose.txt"
    pose.write_text("1 0 0 0.2\n0 -1 0 0.1\n0 0 -1 1.35\n0 0 0 1\n")
    config = tmp_path / "cell.toml"
    config.write_text("[support]\nheight_base_m = 0.75\n")
    assert main(["detect", str(folder), "--config", str(config), "--camera-pose",
                 str(pose)]) == 0
    record = json.loads(capsys.readouterr().out)
    support = record["support"]
    assert support["source"] == "calibration" and support["estimated"] is False
    assert support["offset_m"] == pytest.approx(0.6, abs=1e-4)
    assert support["normal"] == pytest.approx([0.0, 0.0, -1.0], abs=1e-6)
    assert record["grasp"] is not None
    # Without the camera's pose the height means nothing: one line, exit 2.
    assert main(["detect", str(folder), "--config", str(config)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "needs the camera's pose" in err
    # A camera below the table is a mistake in the cell's numbers.
    config.write_text("[support]\nheight_base_m = 1.5\n")
    assert main(["detect", str(folder), "--config", str(config), "--camera-pose",
                 str(pose)]) == 2
    assert "must stand above the table" in capsys.readouterr().err


def _covered(detection, scene, label, first_px=None):
    """The share of the camera's pixels of object ``label`` (its ``first_px`` columns from
    its left, where given) that the view's object cells cover (each cell drawn where the
    camera sees it, grown by a pixel)."""
    view = detection.view
    rows, cols = np.nonzero(view.objects)
    cam = scene.intrinsics
    vc = view.camera
    depth = view.depth_m[rows, cols]
    points = np.stack([(cols - vc.cx) / vc.fx * depth, (rows - vc.cy) / vc.fy * depth, depth],
                      axis=1)
    seen = view.view_to_camera(points)
    u = np.rint(seen[:, 0] / seen[:, 2] * cam.fx + cam.cx).astype(int)
    v = np.rint(seen[:, 1] / seen[:, 2] * cam.fy + cam.cy).astype(int)
    inside = (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
    drawn = np.zeros(scene.labels.shape, dtype=np.uint8)
    drawn[v[inside], u[inside]] = 1
    drawn = cv2.dilate(drawn, np.ones((3, 3), np.uint8)).astype(bool)
    truth = scene.labels == label
    if first_px is not None:
        left = np.nonzero(truth.any(axis=0))[0][0]
        truth[:, left + first_px:] = False
    return float((drawn & truth).sum() / truth.sum())


@pytest.mark.parametrize("tilt_deg", [0, 25])
def test_a_package_pressed_against_a_wall_is_object_up_to_the_wall(tilt_deg):
    # A flat package 6 cm wide lying against the tote's wall: the top crosses the wall's
    # band, but it is the pile's, not the wall's (and the inside runs to the walls).
    rotation, centre = tilted_camera(math.radians(tilt_deg), 0.6)
    inner = 0.25
    package = Box(x=-inner + 0.03, y=0.0, lx=0.06, ly=0.14, h=0.035)
    scene = render_posed(tote(inner=inner, wall_h=0.15) + [package], rotation, centre,
                         table_z=0.6)
    detection = GraspDetector(scene.intrinsics).detect(scene.depth)
    # Its 2 cm next to the wall (20 px here) are object, as the rest is (a 3 cm margin
    # along the walls left none of them).
    assert _covered(detection, scene, 5, first_px=20) > 0.4
    assert _covered(detection, scene, 5) > 0.7
    for wall in (1, 2, 3, 4):
        assert _covered(detection, scene, wall) < 0.02
