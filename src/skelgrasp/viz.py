"""Pictures of a detection: one panel per pipeline step, like the paper's Fig. 3."""

from __future__ import annotations

import cv2
import numpy as np

from skelgrasp.cloud import valid_depth
from skelgrasp.types import Candidate, Detection, GraspRect

# RGB colours of the verdicts: green accepted, warm colours rejected.
VERDICT_COLOURS: dict[str, tuple[int, int, int]] = {
    "valid": (60, 220, 60),
    "centre_off_object": (150, 150, 150),
    "object_too_wide": (255, 170, 0),
    "finger_collision": (230, 40, 40),
    "finger_depth_missing": (200, 0, 200),
    "out_of_image": (90, 90, 90),
}
CHOSEN = (0, 230, 255)


def depth_image(depth: np.ndarray) -> np.ndarray:
    """Depth as an ``H x W x 3`` uint8 picture: near is bright, missing is black.

    A 5 x 5 median takes the sensor's speckle out of the picture (not out of the data).
    """
    ok = valid_depth(depth)
    out = np.zeros(depth.shape + (3,), dtype=np.uint8)
    if ok.any():
        z = cv2.medianBlur(np.where(ok, depth, 0).astype(np.float32), 5)
        near, far = np.percentile(depth[ok], [0.5, 99.5])
        far += 0.01
        scale = np.clip((far - np.where(ok, z, far)) / max(far - near, 1e-6), 0, 1)
        grey = (30 + 225 * scale).astype(np.uint8)
        out[...] = np.where(ok[..., None], grey[..., None], 0)
    return out


def draw_rect(image: np.ndarray, rect: GraspRect, colour: tuple[int, int, int],
              thickness: int = 1) -> None:
    """Draw the grasp rectangle in place; the two finger ends thicker than the sides."""
    corners = np.rint(rect.corners()).astype(np.int32)
    cv2.polylines(image, [corners.reshape(-1, 1, 2)], True, colour, thickness, cv2.LINE_AA)
    # Corners 0-3 and 1-2 are the breadth edges, where the fingers sit.
    for a, b in ((0, 3), (1, 2)):
        cv2.line(image, tuple(corners[a]), tuple(corners[b]), colour, thickness + 1,
                 cv2.LINE_AA)


def _label(image: np.ndarray, text: str) -> None:
    cv2.putText(image, text, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 3,
                cv2.LINE_AA)
    cv2.putText(image, text, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1,
                cv2.LINE_AA)


def overlay(detection: Detection, depth: np.ndarray, rgb: np.ndarray | None = None
            ) -> np.ndarray:
    """A 2 x 2 panel picture (``2H x 2W x 3`` uint8, RGB) of every step of a detection.

    1. boundary points (yellow) and the closed contours (magenta) on the depth image;
    2. the object masks (blue), skeletons (white) and centroids (red cross);
    3. every candidate rectangle coloured by its verdict (:data:`VERDICT_COLOURS`);
    4. the chosen grasp on the colour image (or the depth image), with the reason.
    """
    base = depth_image(depth)
    photo = rgb.copy() if rgb is not None else base.copy()
    steps = base.copy()
    for x, y in detection.boundary_px:
        cv2.circle(steps, (int(x), int(y)), 1, (255, 230, 0), -1)
    for region in detection.objects:
        cv2.polylines(steps, [region.loop_px.reshape(-1, 1, 2).astype(np.int32)], True,
                      (255, 0, 200), 1, cv2.LINE_AA)
    _label(steps, f"1 boundary ({len(detection.boundary_px)}) + contour")

    shape = base.copy()
    for region in detection.objects:
        shape[region.mask] = (0.5 * shape[region.mask] + (0, 60, 127)).astype(np.uint8)
        shape[region.skeleton] = (255, 255, 255)
        cx, cy = (int(round(v)) for v in region.centroid_px)
        cv2.drawMarker(shape, (cx, cy), (255, 0, 0), cv2.MARKER_CROSS, 14, 2)
    _label(shape, f"2 mask + skeleton ({len(detection.objects)} object(s))")

    rects = base.copy()
    candidates: list[Candidate] = list(detection.candidates)
    for candidate in sorted(candidates, key=lambda c: c.valid):
        draw_rect(rects, candidate.rect, VERDICT_COLOURS[candidate.verdict])
    valid = sum(c.valid for c in candidates)
    _label(rects, f"3 candidates: {valid} valid / {len(candidates)}")

    if detection.grasp is not None:
        draw_rect(photo, detection.grasp.rect, CHOSEN, 2)
        cx, cy = (int(round(v)) for v in detection.grasp.rect.center_px)
        cv2.circle(photo, (cx, cy), 3, CHOSEN, -1)
    _label(photo, f"4 {detection.strategy}: {detection.reason}")
    top = np.concatenate([steps, shape], axis=1)
    bottom = np.concatenate([rects, photo], axis=1)
    return np.concatenate([top, bottom], axis=0)
