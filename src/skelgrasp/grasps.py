"""From one object's ranked candidates to grasps, and the frame's grasps best first: the
``top_k`` distinct valid candidates of an object as grasps (:func:`object_grasps`; none for
a region that holds an object already grasped, :func:`holds_a_grasped_object`), the best
of them over the objects (:func:`best_first`), and a grasp found in the view in the
camera's frame and image (:func:`to_camera`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.spatial.transform import Rotation

from skelgrasp.cloud import depth_at, metres_to_pixels
from skelgrasp.steps.pose import grasp_pose
from skelgrasp.steps.rectangles import fold_angle
from skelgrasp.types import (
    CameraIntrinsics,
    Candidate,
    Grasp,
    GraspPose,
    GraspRect,
    ObjectRegion,
    TopDownView,
)

DISTINCT_M = 0.01
DISTINCT_RAD = math.radians(15)
"""Two grasps of ``top_k`` on one object differ by more than this in position or angle."""


def object_grasps(region: ObjectRegion, index: int, depth: np.ndarray,
                  camera: CameraIntrinsics, *, top_k: int, max_opening_m: float
                  ) -> list[Grasp]:
    """The object's ``top_k`` best valid candidates as grasps, each one :data:`DISTINCT_M`
    or :data:`DISTINCT_RAD` from every better one (the others are the same grasp to a
    gripper).

    Parameters
    ----------
    region
        The object, its candidates ranked (the valid ones first).
    index
        The object's index in the detection.
    depth, camera
        The ``H x W`` image (metres) the candidates are in, and its intrinsics.
    top_k
        How many grasps at most.
    max_opening_m
        The gripper's stroke (metres): the opening of a grasp without fitted jaws.

    Returns
    -------
    list of Grasp
        At most ``top_k``, best first, in the camera frame (metres) and image (pixels).
    """
    chosen: list[Candidate] = []
    # The valid candidates rank first.
    for k in range(region.candidates.valid_count):
        if len(chosen) == top_k:
            break
        candidate = region.candidates[k]
        if all(_distinct(candidate, c, camera) for c in chosen):
            chosen.append(candidate)
    return [_grasp(c, index, depth, camera, max_opening_m) for c in chosen]


def holds_a_grasped_object(region: ObjectRegion, objects: list[ObjectRegion],
                           grasps: list[Grasp]) -> bool:
    """Whether ``region`` holds most of one of the ``objects`` found before it that has
    one of the ``grasps``: it is that object again, or a pile around it, and its grasps
    would close on it and its neighbours together (a walk after the first may wrap touching
    objects the first walk took apart).

    Parameters
    ----------
    region : ObjectRegion
        The object found now.
    objects : list of ObjectRegion
        The objects found before it (``grasps`` index them).
    grasps : list of Grasp
        Their grasps.

    Returns
    -------
    bool
        Whether more than half of a grasped object's cells lie in ``region``.
    """
    grasped = {g.object_index for g in grasps}
    return any(np.count_nonzero(region.mask & objects[k].mask)
               > 0.5 * np.count_nonzero(objects[k].mask) for k in grasped)


def _grasp(chosen: Candidate, index: int, depth: np.ndarray, camera: CameraIntrinsics,
           max_opening_m: float) -> Grasp:
    """The grasp of one candidate (:func:`object_grasps`)."""
    if chosen.finger_depth_m is None:
        z = float(depth_at(depth, np.asarray([chosen.rect.center_px]))[0])
        surface = z if math.isfinite(z) else chosen.reference_depth_m
        pose = grasp_pose(chosen.rect, surface, camera, max_opening_m,
                          chosen.object_width_px)
    else:
        # The fitted jaws: the point is the object's top between them (what the pixel
        # under the centre shows may be a gap), the depth below it.
        pose = dataclasses.replace(
            grasp_pose(chosen.rect, chosen.reference_depth_m, camera, chosen.opening_m,
                       chosen.object_width_px),
            finger_depth_m=chosen.finger_depth_m)
    return Grasp(rect=chosen.rect, pose=pose, object_index=index, score=chosen.score)


def _distinct(a: Candidate, b: Candidate, camera: CameraIntrinsics) -> bool:
    """Whether two candidates of one object are different grasps (:data:`DISTINCT_M`,
    :data:`DISTINCT_RAD`)."""
    apart_px = math.dist(a.rect.center_px, b.rect.center_px)
    turn = abs(a.rect.angle_rad - b.rect.angle_rad) % math.pi
    return (apart_px > metres_to_pixels(DISTINCT_M, a.reference_depth_m, camera)
            or min(turn, math.pi - turn) > DISTINCT_RAD)


def best_first(grasps: list[Grasp], count: int) -> list[Grasp]:
    """The ``count`` best of ``grasps`` by score, best first (ties in their order): the best
    of each object before a second one on any object, so that the list spreads over as many
    objects as it can, and is still in non-increasing score. Returns a new list of at most
    ``count`` of the grasps.

    Returns
    -------
    list of Grasp
        At most ``count``, by score, best first.
    """
    ordered = sorted(grasps, key=lambda g: -g.score)
    seen: set[int] = set()
    firsts: list[Grasp] = []
    for grasp in ordered:
        if grasp.object_index not in seen:
            seen.add(grasp.object_index)
            firsts.append(grasp)
    chosen = firsts[:count]
    taken = {id(g) for g in chosen}
    chosen += [g for g in ordered if id(g) not in taken][:count - len(chosen)]
    return sorted(chosen, key=lambda g: -g.score)


_VIEW_TO_SUPPORT = np.diag([1.0, -1.0, -1.0])
"""The view's axes in the support frame: x, -y, -z."""
_VIEW_TO_SUPPORT.flags.writeable = False


def to_camera(grasp: Grasp, view: TopDownView, camera: CameraIntrinsics) -> Grasp:
    """A grasp found in the view, in the camera's frame and image.

    The pose's position and axes go through the view's frames (:mod:`skelgrasp.types`):
    its approach becomes the support's downward normal. The camera rectangle is the jaws'
    line at the grasp point projected into the image, its breadth the finger's thickness.

    Parameters
    ----------
    grasp
        The grasp in the view (view pixels, the view's frame, metres).
    view
        The view it was found in.
    camera
        The camera's intrinsics.

    Returns
    -------
    The grasp in camera pixels and the camera's frame (metres, quaternion ``xyzw``), the
    view's rectangle kept as ``view_rect``.
    """
    pose = grasp.pose
    position = view.view_to_camera(np.asarray(pose.position_m))
    rotation = view.support_to_camera[:3, :3] @ _VIEW_TO_SUPPORT @ pose.rotation
    # A product of rotations: SciPy's check and re-orthogonalisation cost about 0.2 ms a
    # grasp, against 0.03 without.
    quat = Rotation.from_matrix(rotation, assume_valid=True).as_quat(canonical=True)
    point = tuple(position.tolist())
    camera_pose = GraspPose(position_m=point, orientation_xyzw=tuple(quat.tolist()),
                            opening_m=pose.opening_m, object_width_m=pose.object_width_m,
                            finger_depth_m=pose.finger_depth_m)
    # The rectangle's ends in Python floats, the same IEEE operations as NumPy's on a few
    # points at a tenth of their cost.
    half_length = 0.5 * pose.opening_m
    half_width = 0.5 * grasp.rect.width_px * view.resolution_m  # the finger's thickness
    closing, across = rotation[:, 0].tolist(), rotation[:, 1].tolist()

    def pixel(x: float, y: float, z: float) -> tuple[float, float]:
        return camera.fx * x / z + camera.cx, camera.fy * y / z + camera.cy

    def along(shift: float, axis: list[float]) -> tuple[float, float]:
        """The pixel ``shift`` metres from the grasp point along ``axis`` (``p + (-s) a``
        is ``p - s a`` exactly)."""
        x, y, z = (p + shift * a for p, a in zip(point, axis, strict=True))
        return pixel(x, y, z)

    start, end = along(-half_length, closing), along(half_length, closing)
    side = np.subtract(along(half_width, across), along(-half_width, across))
    axis = np.subtract(end, start)
    rect = GraspRect(center_px=pixel(*point),
                     angle_rad=float(fold_angle(math.atan2(axis[1], axis[0]))),
                     length_px=float(np.linalg.norm(axis)), width_px=float(np.linalg.norm(side)))
    return Grasp(rect=rect, pose=camera_pose, object_index=grasp.object_index,
                 view_rect=grasp.rect, score=grasp.score)
