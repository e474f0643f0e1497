"""Pictures of a detection: one panel per pipeline step, like the paper's Fig. 3."""

from __future__ import annotations

import cv2
import numpy as np

from skelgrasp.cloud import valid_depth
from skelgrasp.types import Candidate, Detection, GraspRect, TopDownView

# RGB colours of the verdicts: green accepted, warm colours rejected.
VERDICT_COLOURS: dict[str, tuple[int, int, int]] = {
    "valid": (60, 220, 60),
    "centre_off_object": (150, 150, 150),
    "object_too_wide": (255, 170, 0),
    "finger_collision": (230, 40, 40),
    "finger_depth_missing": (200, 0, 200),
    "out_of_image": (90, 90, 90),
    "palm_collision": (160, 30, 30),
    "contact_slope": (255, 110, 180),
    "contact_oblique": (255, 180, 220),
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


def height_image(view: TopDownView) -> np.ndarray:
    """The view's heights as a picture, so that the top-down steps can be drawn on it.

    Parameters
    ----------
    view : TopDownView
        The heights above the support (metres, NaN where unseen) and the view's masks.

    Returns
    -------
    (H, W, 3) uint8 array, RGB, a pixel per view cell
        The support dark grey, higher brighter (up to the tallest object), unseen black,
        filled shadows bluish, and what lies outside the workspace (walls, rims, intruders)
        brown.
    """
    seen = np.isfinite(view.height_m)
    out = np.zeros(view.height_m.shape + (3,), dtype=np.uint8)
    if not seen.any():
        return out
    h = np.where(seen, view.height_m, 0.0)
    top = float(np.percentile(h[view.objects], 99)) if view.objects.any() else 0.1
    scale = np.clip(h / max(top, 0.02), 0, 1)
    grey = (40 + 215 * scale).astype(np.uint8)
    out[...] = grey[..., None]
    outside = seen & ~view.workspace
    out[outside] = (0.6 * out[outside] + (60, 25, 0)).astype(np.uint8)
    shadow = view.filled & seen
    out[shadow] = (0.6 * out[shadow] + (0, 20, 70)).astype(np.uint8)
    out[~seen] = 0
    return out


def _fit(image: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``image`` scaled to fit ``shape`` (rows, cols) whole, centred on black."""
    scale = min(shape[0] / image.shape[0], shape[1] / image.shape[1])
    size = (max(1, int(image.shape[1] * scale)), max(1, int(image.shape[0] * scale)))
    small = cv2.resize(image, size, interpolation=cv2.INTER_AREA if scale < 1
                       else cv2.INTER_NEAREST)
    out = np.zeros(shape + (3,), dtype=np.uint8)
    y0, x0 = (shape[0] - size[1]) // 2, (shape[1] - size[0]) // 2
    out[y0:y0 + size[1], x0:x0 + size[0]] = small
    return out


def draw_rect(image: np.ndarray, rect: GraspRect, colour: tuple[int, int, int],
              thickness: int = 1) -> None:
    """Draw the grasp rectangle in place; the two finger ends thicker than the sides.

    Parameters
    ----------
    image : (H, W, 3) uint8 array, RGB
        Drawn into.
    rect : GraspRect
        The rectangle, in ``image``'s pixels.
    colour : (3,) int tuple, RGB
        The line's colour.
    thickness : int, pixels
        The sides' width; the finger ends are one pixel wider.
    """
    corners = np.rint(rect.corners()).astype(np.int32)
    cv2.polylines(image, [corners.reshape(-1, 1, 2)], True, colour, thickness, cv2.LINE_AA)
    # Corners 0-3 and 1-2 are the breadth edges, where the fingers sit.
    for a, b in ((0, 3), (1, 2)):
        cv2.line(image, tuple(corners[a]), tuple(corners[b]), colour, thickness + 1,
                 cv2.LINE_AA)


FONT, FONT_SCALE = cv2.FONT_HERSHEY_SIMPLEX, 0.6
OUTLINE_PX = 1
"""How far the black outline reaches beyond the white text."""


def text_mask(text: str, shape: tuple[int, int], origin_px: tuple[int, int],
              scale: float = FONT_SCALE) -> np.ndarray:
    """``text`` drawn once, as a coverage mask.

    The outline is grown from this very mask, not drawn again with a thicker pen: from
    OpenCV 5 on, a thicker pen also spaces the letters wider, and the two drawings would not
    line up.

    Parameters
    ----------
    text : str
        What to draw.
    shape : (int, int)
        The mask's ``(H, W)``.
    origin_px : (int, int), pixels
        The ``(x, y)`` of the baseline's start.
    scale : float
        OpenCV's font scale.

    Returns
    -------
    (H, W) uint8 array
        The text's coverage, 0 (none) to 255 (full).
    """
    mask = np.zeros(shape, dtype=np.uint8)
    cv2.putText(mask, text, origin_px, FONT, scale, 255, 1, cv2.LINE_AA)
    return mask


def put_label(image: np.ndarray, text: str, origin_px: tuple[int, int],
              colour: tuple[int, int, int] = (255, 255, 255),
              scale: float = FONT_SCALE) -> None:
    """Draw ``text`` with a black outline into ``image`` in place, legible on any panel.

    Parameters
    ----------
    image : (H, W, 3) uint8 array, RGB
        Drawn into.
    text : str
        What to draw.
    origin_px : (int, int), pixels
        The ``(x, y)`` of the baseline's start.
    colour : (3,) int tuple, RGB
        The letters' colour.
    scale : float
        OpenCV's font scale.
    """
    ink = text_mask(text, image.shape[:2], origin_px, scale)
    size = 2 * OUTLINE_PX + 1
    outline = cv2.dilate(ink, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)))
    image[outline > 0] = 0
    alpha = ink[..., None].astype(np.float32) / 255.0
    image[...] = np.rint(image * (1 - alpha) + np.asarray(colour, np.float32) * alpha
                         ).astype(np.uint8)


def _label(image: np.ndarray, text: str) -> None:
    put_label(image, text, (8, 22))


def draw_legend(image: np.ndarray, entries: list[tuple[str, tuple[int, int, int]]]) -> None:
    """A swatch and a name per entry, bottom left of ``image``, one line each."""
    line_px = 16
    for k, (name, colour) in enumerate(reversed(entries)):
        y = image.shape[0] - 8 - k * line_px
        cv2.rectangle(image, (8, y - 10), (20, y), (0, 0, 0), -1)
        cv2.rectangle(image, (9, y - 9), (19, y - 1), colour, -1)
        put_label(image, name.replace("_", " "), (26, y), colour, scale=0.4)


def legend_entries(detection: Detection) -> list[tuple[str, tuple[int, int, int]]]:
    """Panel 3's legend: the colours drawn there and no others.

    Parameters
    ----------
    detection : Detection
        Whose candidates and chosen grasp panel 3 draws.

    Returns
    -------
    list of (str, (3,) int tuple)
        Each verdict drawn with its RGB colour, in :data:`VERDICT_COLOURS`'s order, then
        ``chosen`` where a grasp was drawn in the view.
    """
    drawn = {c.verdict for c in detection.candidates}
    entries = [(verdict, colour) for verdict, colour in VERDICT_COLOURS.items()
               if verdict in drawn]
    if detection.grasp is not None and detection.grasp.view_rect is not None:
        entries.append(("chosen", CHOSEN))
    return entries


def overlay(detection: Detection, depth: np.ndarray, rgb: np.ndarray | None = None
            ) -> np.ndarray:
    """A 2 x 2 panel picture (``2H x 2W x 3`` uint8, RGB) of every step of a detection.

    1. boundary points (yellow) and the closed contours (magenta) on the depth image;
    2. the object masks (blue), skeletons (white) and centroids (red cross);
    3. every candidate rectangle coloured by its verdict (:data:`VERDICT_COLOURS`);
    4. the chosen grasp on the colour image (or the depth image), with the reason.

    With a top-down view (:attr:`Detection.view`) panels 1 to 3 show the view's heights
    (:func:`height_image`), scaled to the camera's size, and panel 4 the camera's image with
    the grasp mapped back to it.

    Parameters
    ----------
    detection : Detection
        What the pipeline found in the frame.
    depth : (H, W) float array, metres; 0 or NaN where unknown
        The camera's depth image.
    rgb : (H, W, 3) uint8 array, RGB, optional
        The camera's colour image, registered to ``depth``; None: panel 4 shows the depth.

    Returns
    -------
    (2H, 2W, 3) uint8 array, RGB
        The four panels, steps 1 and 2 on top.
    """
    view = detection.view
    photo = rgb.copy() if rgb is not None else depth_image(depth)
    base = depth_image(depth) if view is None else height_image(view)
    steps = base.copy()
    for x, y in detection.boundary_px:
        cv2.circle(steps, (int(x), int(y)), 1, (255, 230, 0), -1)
    for region in detection.objects:
        cv2.polylines(steps, [region.loop_px.reshape(-1, 1, 2).astype(np.int32)], True,
                      (255, 0, 200), 1, cv2.LINE_AA)

    shape = base.copy()
    for region in detection.objects:
        shape[region.mask] = (0.5 * shape[region.mask] + (0, 60, 127)).astype(np.uint8)
        shape[region.skeleton] = (255, 255, 255)
        cx, cy = (int(round(v)) for v in region.centroid_px)
        cv2.drawMarker(shape, (cx, cy), (255, 0, 0), cv2.MARKER_CROSS, 14, 2)

    rects = base.copy()
    candidates: list[Candidate] = list(detection.candidates)
    for candidate in sorted(candidates, key=lambda c: c.valid):
        draw_rect(rects, candidate.rect, VERDICT_COLOURS[candidate.verdict])
    valid = sum(c.valid for c in candidates)

    if detection.grasp is not None:
        draw_rect(photo, detection.grasp.rect, CHOSEN, 2)
        cx, cy = (int(round(v)) for v in detection.grasp.rect.center_px)
        cv2.circle(photo, (cx, cy), 3, CHOSEN, -1)
        if detection.grasp.view_rect is not None:
            draw_rect(rects, detection.grasp.view_rect, CHOSEN, 2)
    if view is not None:
        steps, shape, rects = (_fit(panel, photo.shape[:2]) for panel in (steps, shape, rects))
    _label(steps, f"1 boundary ({len(detection.boundary_px)}) + contour")
    _label(shape, f"2 mask + skeleton ({len(detection.objects)} object(s))")
    _label(rects, f"3 candidates: {valid} valid / {len(candidates)}")
    draw_legend(rects, legend_entries(detection))
    _label(photo, f"4 {detection.strategy}: {detection.reason}")
    top = np.concatenate([steps, shape], axis=1)
    bottom = np.concatenate([rects, photo], axis=1)
    return np.concatenate([top, bottom], axis=0)
