"""The detector's parameters: one home, the paper's values as defaults, TOML and CLI overrides."""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import tomli_w
from pydantic import AfterValidator, ConfigDict, ValidationError, model_validator
from pydantic.dataclasses import dataclass
from pydantic_core import PydanticCustomError

from skelgrasp.errors import InputError
from skelgrasp.types import WSG50, GripperSpec, SupportPlane
from skelgrasp.view.workspace import Workspace, workspace_from_table

# The checks of a parameter, by kind: the schema library (pydantic) runs them on every new
# config, and its errors become one line naming the field (:func:`_one_line`).


def _check(ok: Any, problem: str) -> Any:
    """An ``AfterValidator`` refusing a value for which ``ok(value)`` is false: the error
    says what the field must be (``problem``, e.g. "must be positive") and what it got."""

    def check(value: Any) -> Any:
        if not ok(value):
            raise PydanticCustomError("skelgrasp", problem + ", got {value}",
                                      {"value": value})
        return value

    return AfterValidator(check)


Positive = Annotated[float, _check(lambda v: v > 0, "must be positive")]
"""A number above 0 (NaN is refused)."""
NonNegative = Annotated[float, _check(lambda v: v >= 0, "must be >= 0")]
"""A number of at least 0 (NaN is refused)."""
Count = Annotated[int, _check(lambda v: v >= 1, "must be an integer >= 1")]
"""An integer of at least 1 (samples, tries, grasps)."""
FoldAngle = Annotated[float, _check(lambda v: 0 <= v < 90, "must lie in [0, 90)")]
"""An angle in degrees, 0 (off) up to a right angle."""
Whole = Annotated[int, _check(lambda v: v >= 0, "must be an integer >= 0")]
"""A whole number, 0 allowed."""
Pixels = Whole
"""A whole number of pixels, 0 allowed."""
SparseRadius = Annotated[float, _check(lambda v: 0 <= v <= 0.05, "must lie in [0, 0.05]")]
"""A sparse surface's sample spacing in metres: 0 (off) up to 5 cm (farther apart, samples are
not one surface)."""
Bound = Annotated[int, _check(lambda v: v >= 0, "must be an integer >= 0 (0: no bound)")]
"""An upper bound on a count, 0 for none."""

_TYPE_PROBLEMS = {
    "int_parsing": "must be an integer",
    "int_from_float": "must be an integer",
    "int_type": "must be an integer",
    "float_parsing": "must be a number",
    "float_type": "must be a number",
}
"""pydantic's error types, as this project words them."""


def _one_line(err: ValidationError) -> str:
    """A config's validation errors as one line: ``config: NAME PROBLEM, got VALUE``."""
    parts = []
    for error in err.errors(include_url=False):
        name = ".".join(str(part) for part in error["loc"])
        if error["type"] == "skelgrasp":
            problem = error["msg"]
        elif error["type"] == "literal_error":
            problem = f"must be {error['ctx']['expected']}, got {error['input']!r}"
        elif error["type"] in _TYPE_PROBLEMS:
            problem = f"{_TYPE_PROBLEMS[error['type']]}, got {error['input']!r}"
        else:
            problem = error["msg"]
        parts.append(f"{name} {problem}" if name else problem)
    return "config: " + "; ".join(parts)


def _input_errors(cls: type) -> type:
    """``cls`` (a pydantic dataclass) whose construction raises :class:`InputError` with
    :func:`_one_line`'s message, not pydantic's many-line ``ValidationError``: bad input is
    one clear line in this project, wherever a config is made."""
    validated_init = cls.__init__

    @functools.wraps(validated_init)
    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        try:
            validated_init(self, *args, **kwargs)
        except ValidationError as err:
            raise InputError(_one_line(err)) from None

    cls.__init__ = __init__  # type: ignore[method-assign]
    return cls


@_input_errors
@dataclass(frozen=True, config=ConfigDict(extra="forbid"))
class DetectorConfig:
    """Parameters of the four steps. Lengths in metres unless the name says ``_px``."""

    # The view the steps run on (beyond the paper: real cells).
    view: Literal["support", "camera"] = "support"
    """``support``: the steps run on a virtual top-down view of the support (any camera pose,
    a workspace, shadows filled; :mod:`skelgrasp.view`). ``camera``: on the camera's own
    image, as the paper does (a camera straight above a clean table)."""
    view_resolution_m: Positive = 0.0015
    """Size of a view cell on the support: a Kinect's pixel at the paper's 0.8 m, so every
    ``_px`` parameter below means in the view what the paper meant in its image."""
    view_max_size_m: Positive = 1.2
    """The view covers at most this much of the support along each axis."""
    support_tolerance_m: Positive = 0.01
    """Points within this of the support plane are support (the fit's inlier distance)."""
    support_iterations: Count = 200
    """RANSAC hypotheses for the support plane."""
    support_behind_m: Positive = 0.35
    """Points up to this far behind a support hypothesis count against it: the support is
    the surface with nothing behind it (a bin's floor, not the top of a package lying on
    the pile). The deepest pile or bin; what lies deeper (the room's floor beyond a table's
    edge, half a metre down in the PCL mug frame) is another surface."""
    min_object_height_m: Positive = 0.006
    """Anything lower than this above the support is support, not an object (on a clean
    sensor: see ``support_noise_sigmas``). In the simulator, a stool lying on its 8 mm
    seat, legs up, got no grasp in 2 of 4 rounds with 1 cm here (its legs alone were
    fragments) and none was missed with 6 mm."""
    support_noise_sigmas: NonNegative = 4.0
    """An object must also rise this many of the support's own height spreads (a robust
    standard deviation over the frame's support samples) above it: the noise of a far or
    structured-light sensor is not an object. With 3, a Kinect floor frame turned upside
    down got a grasp on noise at the image's corner."""
    noisy_object_height_m: Positive = 0.01
    """... but never more than this is asked of an object: the spread of a warped bin floor
    is not all noise, and must not hide thin objects (the SR300 tote frames spread 3 to
    5 mm, and 1 cm found their objects)."""
    min_object_area_m2: Positive = 0.0003
    """Regions smaller than this (on the support) are fragments, not objects to grasp,
    unless they are long (``min_object_length_m``)."""
    min_object_length_m: Positive = 0.03
    """A region under ``min_object_area_m2`` is still an object when its box's diagonal on
    the support is at least this: a thin wall (a bracket, a channel's side) is long, a
    fragment is short as well as small."""
    workspace_margin_m: NonNegative = 0.015
    """The default workspace, the support's convex hull, shrinks by this (a wall's foot)."""
    sparse_surface_m: SparseRadius = 0.012
    """How far apart the samples of a sparse surface may lie: a dark or shiny object that
    returned depth at a few scattered pixels (black plastic, foil). Its samples are kept
    though no raised sample touches them, and the dropouts between them are the object
    (:mod:`skelgrasp.view.sparse`). 0: a lone raised sample is a speck of noise and a
    dropout is the support around it, whatever lies beside it."""
    shadows: Literal["hidden", "support", "auto"] = "auto"
    """What fills an occlusion shadow in the view: ``hidden``, the top of what could hide
    there (a ramp down from the occluder: fingers never go where something unseen could
    be); ``support``, the support around it (as Dex-Net inpaints); ``auto``, ``hidden``,
    and ``support`` only for a frame that has objects but no grasp otherwise (its reason
    then says "a finger in a shadow")."""
    finger_clearance_m: NonNegative = 0.005
    """In the view, the fingers stop this far above the support and above anything under
    them, and the palm this far above anything under it: an object lower than th is judged
    to its height less this."""
    dropout_obstacle_m: NonNegative = 0.0
    """0: a dropout (a hole in the view that no shadow explains) is filled with the lowest
    height around it, for the fingers as for everything else. Above 0: for the fingers, a
    dropout reaching farther than this from its rim is an obstacle as high as the highest
    seen cell of its rim (an object that returned no depth: black plastic, glass), while
    narrower bands (a depth edge's) stay open. Safer, but fewer grasps: in the simulator's
    pile, 0.008 took collisions from 9 to 1 and success from 63 to 61 % (docs/grip_fit.md)."""
    finger_noise_sigmas: NonNegative = 2.0
    """A finger clears its neighbours by at least this many of the support's own height
    spreads (the sensor's noise in this frame) when that is more than
    ``finger_clearance_m``: in a structured-light sensor's frame of a bin (5 mm spread on
    the shared SR300 frames), a pad 5 mm over a neighbour may be standing on it. 0: the
    clearance alone."""
    preshape_clearance_m: NonNegative = 0.03
    """In the view, the jaws open to the object's width plus this a side (never beyond the
    stroke; :mod:`skelgrasp.steps.fingers`). On 6 clutter rounds of the simulator, 1.5 cm
    gave 91.1 % (41/45) and 3 cm 98.0 % (48/49)."""
    grip_depth_m: NonNegative = 0.03
    """In the view, how deep below the object's top the fingertips aim (th where th is
    larger; at most the finger length less ``finger_clearance_m``): less where the object
    is lower or something under the fingers or the palm is higher. On 6 clutter rounds of
    the simulator, aiming the full finger length gave 74.5 % (41/55, slips of a tapered
    can whose widest part is on top) against 91.1 % (41/45) aiming 3 cm."""
    min_grip_depth_m: float = 0.02
    """In the view, the least depth below the object's top at which the fingers hold (the
    object's height less ``finger_clearance_m`` for an object lower than that): where
    something under the fingers or the palm stops them higher, the grasp is short. Below
    th, the paper's constant 3 cm, a low object beside a taller one (a banana beside two cans,
    under the palm) is grasped 2 to 3 cm deep rather than left; the contact check still
    rejects the pads meeting a round object above its widest part. In the ``bin`` scenario,
    seeds 3 and 4, 3 cm gave 80.3 % (118/147) and 82.6 % (109/132), 2 cm 81.4 % (136/167) and
    85.6 % (137/160), clearing 275 of 399 objects instead of 229."""
    friction_coefficient: Positive = 0.5
    """mu between pad and object: a contact whose normal lies more than atan(mu), 26.6
    degrees, off the closing axis slips (rubber on plastic, metal or cardboard is 0.5 to 1;
    the lower end, so that a grasp judged to hold does)."""
    contact_rise_m: Positive = 0.005
    """A contact's slope is measured over this rise above the fingertips."""
    split_step_m: NonNegative = 0.0
    """In the view, a region is cut at steps of more than this between its cells, and the
    part on top is the object: a contour that wraps touching objects (their tops within the
    link radius of each other) grasps one of them (0, the default: no cut; 0.005 separates
    boxes 1 cm apart in height). Off by default: in the simulator the cut also split single
    objects of several heights (a hammer's head, a drill's body) and grasps on the top part
    alone, far from the whole object's centre of mass, fell (isolated: 91.9 % with a 5 mm
    cut, 100 % without, same scenes)."""
    split_failed_step_m: NonNegative = 0.005
    """In the view, a region that has no valid grasp as a whole is cut at steps of more
    than this, or of the frame's object height where that is more (its noise makes
    smaller steps), as ``split_step_m`` cuts; where that leaves two or more parts an
    object could be, they are tried as objects of their own, highest first, not counted
    against ``max_objects`` (0: never cut). A pile in a bin is often one region, too wide
    for the jaws everywhere; a single object, grasped whole, is never cut."""
    split_fold_deg: FoldAngle = 30.0
    """Such a region is also cut where its surface folds: where the normal turns by more
    than this within a few cells; 0: not at folds
    (:func:`skelgrasp.steps.surfaces.surface_labels`). Packages lying side by side at the
    same height part there."""
    split_neck_m: NonNegative = 0.02
    """And each part is cut at its necks: where an erosion by a disc of this radius leaves
    it in two or more cores (two items touching at a corner; an object's limbs narrower
    than twice this leave none); 0: not at necks."""
    top_k: Count = 1
    """Grasps returned, best first. Above 1, every object (up to ``max_objects``) is
    evaluated; at 1 the search stops at the first object with a grasp, which ranks first."""

    # Step 1a, boundary points (paper Parameters i).
    radius_m: Positive = 0.02
    """r_s: radius of the neighbourhood sphere."""
    threshold: float = 0.35
    """t_h: a point is a boundary point when its score exceeds this."""
    min_neighbors: Count = 5
    """Fewer neighbours than this: too isolated to judge, not a boundary point."""
    stride_px: Count = 4
    """Grid step of the organised cloud the boundary score is computed on (1 = every pixel)."""
    neighbour_search: Literal["grid", "kdtree"] = "grid"
    """Radius search on the organised image grid (fast), or the paper's k-d tree."""

    # Step 1b, closed contour walk.
    link_radius_m: Positive = 0.02
    """The walk's next point must lie within this distance (3D) of the current one."""
    min_start_links: Count = 3
    """The walk starts only at a point with this many boundary points within the link radius."""
    min_loop_points: Count = 12
    """A loop closes only after at least this many points."""
    min_loop_extent_m: Positive = 0.03
    """... and only after the walk has gone at least this far (3D) from its start ..."""
    min_loop_width_m: Positive = 0.01
    """... and only when the loop's mean width (area over extent) is at least this."""

    # Step 1c, object region.
    fill: Literal["flood", "polygon"] = "flood"
    """Flood fill from the loop's mean pixel with the inversion rule (paper), or polygon fill."""
    hole_depth_m: NonNegative = 0.03
    """Pixels inside the loop deeper than the loop's deepest point by this are holes."""
    grow_step_m: NonNegative = 0.006
    """Largest depth step between neighbouring pixels of one surface, for growing the region
    over its object's smooth surface (0: no growing, the paper's region)."""
    grow_depth_m: NonNegative = 0.01
    """How far below the contour's deepest point the region may grow."""
    region_reach_px: Pixels = 80
    """The object region stays within this many pixels of the contour's bounding box."""
    smooth_px: Pixels = 2
    """Radius of the opening that removes noise spurs from the mask (0: none)."""

    # Step 3, rectangles.
    skeleton_radius_px: Positive = 10.0
    """Radius of the circle of local skeleton pixels fitted by orthogonal regression."""
    rect_size: Literal["metric", "fixed"] = "metric"
    """``metric``: rectangle from the gripper's size and the depth; ``fixed``: the paper's px."""
    fixed_length_px: Positive = 80.0
    fixed_width_px: Positive = 20.0

    # Step 4, selection.
    depth_threshold_m: NonNegative = 0.03
    """th: every finger point must lie this much deeper than the object's top."""
    mask_margin_m: NonNegative = 0.008
    """Band around the mask that counts as object, not finger region (the contour runs inside
    the object's rim by up to about 0.4 r_s)."""
    min_finger_valid: float = 0.5
    """Share of a finger region's pixels that must have depth; missing ones are then ignored."""
    sample_step_px: Positive = 2.0
    """Spacing of the depth samples in the rectangle, along and across."""

    # Beyond the paper: several objects per frame.
    max_objects: Count = 10
    """Closed contours tried, highest object first, before giving up on the frame. In a bin
    of 10 objects the top five can all be against the walls, out of the palm's reach:
    with 10 the simulator's bin scenario reached 85.8 % against 84.8 % with 5, and the
    paper protocol's figures were the same (the ``paper`` preset keeps 5)."""
    compared_objects: Whole = 1
    """After the first object with a valid grasp, the search looks at this many more
    objects (a region's parts included), and the grasp is the best of theirs by its score
    (:data:`~skelgrasp.fit.score.SCORE_WEIGHTS`, the object's height one of its terms), not
    simply the first found. Those objects get the ordinary tries only, not the last resorts
    (slid and narrower jaws, a region cut into parts). On the 80 rendered dense totes of
    ``benchmarks/bins.py`` 1 took the grasps that hold on the truth from 51 to 63; in the
    simulator's pile (7 seeds of 6 rounds) success went from 66.5 to 65.8 %, within the
    rounds' noise (docs/grip_fit.md, item 7). 0: the first object with a grasp, highest
    first, as the paper's search. ``top_k`` above 1 looks at every object."""

    max_judged: Bound = 0
    """Rectangles judged in one frame, over all its objects, tries and shadow passes, before
    the search begins no more (0: no bound). A frame in which nothing holds has every
    object tried every way (a full bin: 26,000 rectangles, 200 ms); 4000 holds every frame
    measured under 50 ms on one core, but in the simulator's pile it leaves a grasp unfound
    on one frame in five (the later objects and parts hold them), so there is no bound by
    default. The reason says where a bounded search stopped."""

    # Baselines.
    centroid_angles: Count = 12
    """Orientations tried by the ``centroid`` strategy, evenly over a half turn."""
    major_axis_step_px: Positive = 4.0
    """Spacing of the ``major_axis`` strategy's rectangles along the axis."""

    @model_validator(mode="after")
    def _consistent(self) -> DetectorConfig:
        """The checks that span fields or ranges no kind above has."""
        problem = None
        if not 0 < self.threshold < 1:
            problem = f"threshold must lie in (0, 1), got {self.threshold}"
        elif not 0 <= self.min_finger_valid <= 1:
            problem = f"min_finger_valid must lie in [0, 1], got {self.min_finger_valid}"
        elif self.noisy_object_height_m < self.min_object_height_m:
            problem = "noisy_object_height_m must be at least min_object_height_m"
        elif self.view_max_size_m < 10 * self.view_resolution_m:
            problem = "view_max_size_m must span at least 10 view cells"
        elif not 0 < self.min_grip_depth_m <= self.grip_depth_m:
            problem = (f"min_grip_depth_m must be above 0 and at most grip_depth_m "
                       f"({self.grip_depth_m}), got {self.min_grip_depth_m}")
        if problem is not None:
            raise PydanticCustomError("skelgrasp", problem)
        return self

    @property
    def min_image_side_px(self) -> int:
        """The smallest image side that can hold an object: a closed contour of
        ``min_loop_points`` boundary samples ``stride_px`` apart around it (a square of
        ``min_loop_points / 4`` samples a side), and one sample of surround on each side."""
        return self.stride_px * (math.ceil(self.min_loop_points / 4) + 2)

    def replace(self, **changes: Any) -> DetectorConfig:
        """A copy with some fields changed; unknown names are an :class:`InputError`."""
        known = [f.name for f in dataclasses.fields(self)]
        unknown = sorted(set(changes) - set(known))
        if unknown:
            raise InputError(f"config: unknown parameter(s) {', '.join(unknown)}; known: "
                             f"{', '.join(known)}")
        return dataclasses.replace(self, **changes)


PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    "paper": {"view": "camera", "max_objects": 5, "compared_objects": 0},
}
"""Named starting points for :class:`DetectorConfig`. ``default``: this library's detector
(the steps on the support's top-down view, the gripper as it is). ``paper``: the paper as
published, the steps on the camera's own image with its rectangle and constant th; it
reproduces the figures measured before the view existed."""


def preset_config(name: str) -> DetectorConfig:
    """The :class:`DetectorConfig` of a preset in :data:`PRESETS`."""
    if name not in PRESETS:
        raise InputError(f"unknown preset {name!r}; choose from {', '.join(PRESETS)}")
    return DetectorConfig().replace(**PRESETS[name])


TABLES = ("detector", "gripper", "workspace", "support")
"""The tables a config file may have."""


def load_settings(path: str | Path | None = None, *, preset: str | None = None,
                  gripper: GripperSpec = WSG50) -> tuple[DetectorConfig, GripperSpec]:
    """Read detector parameters and the gripper from a TOML file over the paper's defaults.

    Detector parameters go under ``[detector]`` (or at top level), the gripper's under
    ``[gripper]`` (``max_opening_m``, ``finger_thickness_m``, ``finger_length_m``,
    ``grip_force_n``, ...) over ``gripper`` (the WSG-50 unless the caller's cell has
    another); ``preset = "paper"`` under ``[detector]`` starts from that preset
    (:data:`PRESETS`), and ``preset`` given here wins over the file's. No file: the
    defaults and ``gripper``. The cell's ``[workspace]`` and ``[support]`` tables are
    :func:`load_cell`'s.

    Parameters
    ----------
    path : str or Path, optional
        The TOML file; None: no file.
    preset : str, optional
        The preset to start from (:data:`PRESETS`), over the file's.
    gripper : GripperSpec
        The gripper the file's ``[gripper]`` table changes.

    Returns
    -------
    tuple of (DetectorConfig, GripperSpec)
        The detector's configuration and the gripper.
    """
    if path is None:
        return preset_config(preset or "default"), gripper
    path = Path(path)
    data = read_toml(path)
    # A misspelt table name would otherwise read as one unknown detector parameter.
    unknown = sorted(k for k, v in data.items() if isinstance(v, dict) and k not in TABLES)
    if unknown:
        raise InputError(f"config file {path}: unknown table(s) "
                         f"{', '.join(f'[{k}]' for k in unknown)}; known tables: "
                         f"{', '.join(f'[{k}]' for k in TABLES)}")
    gripper_table = data.pop("gripper", {})
    # The cell's tables are read by load_cell.
    data.pop("workspace", None)
    data.pop("support", None)
    table = data.get("detector", data)
    if not isinstance(table, dict) or not isinstance(gripper_table, dict):
        raise InputError(f"config file {path}: [detector] and [gripper] must be tables")
    table = dict(table)
    named = str(table.pop("preset", "default"))
    try:
        config = preset_config(preset or named).replace(**table)
    except InputError as err:  # the file's name, not "config", says where the problem is
        raise InputError(f"config file {path}: {str(err).removeprefix('config: ')}") from None
    try:
        gripper = dataclasses.replace(gripper,
                                      **{k: float(v) for k, v in gripper_table.items()})
    except (TypeError, ValueError) as err:
        raise InputError(f"config file {path}: bad [gripper] table: {err}") from None
    return config, gripper


def read_toml(path: Path, what: str = "config file") -> dict[str, Any]:
    """A TOML file's tables; a missing, unreadable or malformed file is an
    :class:`InputError` naming it as ``what`` (a config file, a sweep file).

    Returns
    -------
    dict
        The file's top-level keys and tables, as :mod:`tomllib` reads them.
    """
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{what} {path} not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{what} {path} cannot be read: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{what} {path} is not valid TOML: {err}") from None


def load_cell(path: str | Path | None = None, camera_pose: Any = None
              ) -> tuple[Workspace | None, SupportPlane | None]:
    """The cell's workspace and calibrated support plane from a TOML file, if it has them.

    ``[workspace]`` takes ``polygon_px``, ``mask`` (a path, relative to the file) and
    ``box_m`` (:mod:`skelgrasp.view.workspace`). ``[support]`` takes either ``plane = [a, b, c,
    d]``, the support as ``a x + b y + c z + d = 0`` in the camera frame (metres), or
    ``height_base_m``, the table's height in the robot's base frame: with ``camera_pose``
    (a :class:`~skelgrasp.robot_frame.CameraPose`, ``T_base_camera``) that is the plane
    ``z_base = height_base_m`` (``source="calibration"``). No file or no table: None (the
    detector then uses the support's own area and fits the plane to every frame).
    """
    if path is None:
        return None, None
    path = Path(path)
    data = read_toml(path)
    workspace = support = None
    table = data.get("workspace")
    if table is not None:
        if not isinstance(table, dict):
            raise InputError(f"config file {path}: [workspace] must be a table")
        workspace = workspace_from_table(table, f"config file {path}", path.parent)
    table = data.get("support")
    if table is not None:
        if not isinstance(table, dict) or len(table) != 1 or not set(table) <= {
                "plane", "height_base_m"}:
            raise InputError(f"config file {path}: [support] takes one key, plane = "
                             "[a, b, c, d] or height_base_m = H")
        if "plane" in table:
            support = parse_plane(table["plane"], f"config file {path}: [support] plane")
        else:
            support = _calibrated_support(table["height_base_m"], camera_pose,
                                          f"config file {path}: [support] height_base_m")
    return workspace, support


def _calibrated_support(height: Any, camera_pose: Any, source: str) -> SupportPlane:
    """The table ``z_base = height`` (metres) in the camera frame of ``camera_pose``
    (``T_base_camera``): with ``p_base = R p + t``, the plane ``R[2] . p + t_z - height =
    0``."""
    if camera_pose is None:
        raise InputError(f"{source} needs the camera's pose in the robot's base frame "
                         "(--camera-pose FILE, or the node's ~camera_pose)")
    if isinstance(height, bool) or not isinstance(height, int | float) or not math.isfinite(
            height):
        raise InputError(f"{source} must be a number of metres, got {height!r}")
    rotation, position = camera_pose.matrix[:3, :3], camera_pose.matrix[:3, 3]
    if not position[2] > height:
        raise InputError(f"{source}: the camera ({position[2]:.3f} m) must stand above the "
                         f"table ({height:.3f} m) in the base frame")
    return SupportPlane.from_coefficients(*rotation[2], float(position[2]) - height,
                                          source="calibration")


def parse_plane(value: Any, source: str) -> SupportPlane:
    """A :class:`SupportPlane` from 4 coefficients (a list, or a string ``"a,b,c,d"``)."""
    if isinstance(value, str):
        value = value.split(",")
    what = (f"{source} must be 4 numbers a, b, c, d of a x + b y + c z + d = 0 (camera "
            f"frame, metres)")
    try:
        coefficients = [float(v) for v in value]
    except (TypeError, ValueError) as err:
        raise InputError(f"{what}: {err}") from None
    if len(coefficients) != 4:
        raise InputError(f"{what}, got {len(coefficients)}")
    try:
        return SupportPlane.from_coefficients(*coefficients)
    except ValueError as err:
        raise InputError(f"{what}: {err}") from None


def parse_overrides(pairs: list[str]) -> dict[str, str | float]:
    """``["radius_m=0.03", "fill=polygon"]`` -> ``{"radius_m": 0.03, "fill": "polygon"}``."""
    out: dict[str, str | float] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise InputError(f"--set expects NAME=VALUE, got {pair!r}")
        try:
            out[key.strip()] = float(value)
        except ValueError:
            out[key.strip()] = value.strip()
    return out


def apply_overrides(config: DetectorConfig, gripper: GripperSpec,
                    overrides: dict[str, Any]) -> tuple[DetectorConfig, GripperSpec]:
    """``config`` and ``gripper`` with ``{"detector.NAME": value, "gripper.NAME": value}``
    applied (a bare ``NAME`` is a detector parameter, as in ``--set radius_m=0.03``).

    Unknown tables and names and values that do not fit are an :class:`InputError`.

    Parameters
    ----------
    config : DetectorConfig
        The detector parameters the overrides start from.
    gripper : GripperSpec
        The gripper they start from.
    overrides : dict of str to value
        ``"detector.NAME"``, ``"gripper.NAME"`` or a bare ``"NAME"`` to its value; a gripper
        value must be a number (metres, newtons: its field's units).

    Returns
    -------
    config : DetectorConfig
        ``config`` with the detector values replaced (and checked by it).
    gripper : GripperSpec
        ``gripper`` with the gripper values replaced.
    """
    detector: dict[str, Any] = {}
    grip: dict[str, Any] = {}
    for key, value in overrides.items():
        table, _, name = key.rpartition(".")
        if table in ("", "detector"):
            detector[name] = value
        elif table == "gripper":
            grip[name] = value
        else:
            raise InputError(f"unknown parameter {key!r}: name detector.NAME or gripper.NAME")
    known = [f.name for f in dataclasses.fields(GripperSpec)]
    unknown = sorted(set(grip) - set(known))
    if unknown:
        raise InputError(f"gripper: unknown parameter(s) {', '.join(unknown)}; known: "
                         f"{', '.join(known)}")
    values = {}
    for name, value in grip.items():
        try:
            values[name] = float(value)
        except (TypeError, ValueError):
            raise InputError(f"gripper: {name} must be a number, got {value!r}") from None
    try:
        gripper = dataclasses.replace(gripper, **values)
    except ValueError as err:
        raise InputError(str(err)) from None
    return config.replace(**detector), gripper


def settings_toml(config: DetectorConfig, gripper: GripperSpec, preset: str = "default") -> str:
    """A TOML file that :func:`load_settings` reads back as ``(config, gripper)``: the preset
    and the detector parameters that differ from it, and the whole gripper.

    Parameters
    ----------
    config : DetectorConfig
        The detector parameters to write.
    gripper : GripperSpec
        The gripper, written whole.
    preset : str
        The preset (:data:`PRESETS`) that ``config`` is written as a difference from.

    Returns
    -------
    str
        The TOML text: a ``[detector]`` table (``preset`` and what differs from it) and a
        ``[gripper]`` table.
    """
    base = preset_config(preset)
    detector: dict[str, Any] = {"preset": preset}
    detector.update({f.name: getattr(config, f.name) for f in dataclasses.fields(config)
                     if getattr(config, f.name) != getattr(base, f.name)})
    grip = {f.name: getattr(gripper, f.name) for f in dataclasses.fields(gripper)}
    return tomli_w.dumps({"detector": detector, "gripper": grip})
