"""The debug video's drawing: what the detector saw in a frame."""

from __future__ import annotations

import cv2
import numpy as np

from coretray_cli.vision.camera import PinholeCamera
from coretray_cli.vision.cone import fit_cones
from coretray_cli.vision.detect import Blob

#: Sub-pixel bits of OpenCV's drawing calls: coordinates are given in 1/16 px.
_SHIFT = 4


def draw_detection(frame: np.ndarray, blob: Blob | None, camera: PinholeCamera) -> np.ndarray:
    """The BGR frame with the blob's contour (yellow), enclosing circle (green) and the
    refined centre (cyan cross; the contour's cone through ``camera``), or "no ball"."""
    out = frame.copy()
    cone = fit_cones(camera, [blob.contour], (camera.width, camera.height))[0] if blob else None
    scale = 1 << _SHIFT
    if blob is not None:
        cv2.polylines(out, [blob.contour.reshape(-1, 1, 2).astype(np.int32)], True, (0, 255, 255), 1)
        c = (int(round(blob.mec_centre[0] * scale)), int(round(blob.mec_centre[1] * scale)))
        cv2.circle(out, c, int(round(blob.mec_radius * scale)), (0, 255, 0), 1, cv2.LINE_AA, _SHIFT)
    if cone is not None:
        ref = camera.project(camera.t + camera.R @ cone.axis)[0]
        p = (int(round(ref[0])), int(round(ref[1])))
        cv2.drawMarker(out, p, (255, 255, 0), cv2.MARKER_CROSS, 9, 1, cv2.LINE_AA)
    else:
        cv2.putText(out, "no ball", (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 255), 1, cv2.LINE_AA)
    return out


def draw_outline(frame: np.ndarray, fit) -> np.ndarray:
    """The BGR frame with an outline fit's edge points (magenta on the circle, red off it)
    and its circle (green), or "no ball"."""
    out = frame.copy()
    scale = 1 << _SHIFT
    if fit is None:
        cv2.putText(out, "no ball", (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 255), 1, cv2.LINE_AA)
        return out
    c = fit.circle
    cv2.circle(out, (int(round(c.centre[0] * scale)), int(round(c.centre[1] * scale))),
               int(round(c.radius * scale)), (0, 255, 0), 1, cv2.LINE_AA, _SHIFT)
    for p, on in zip(fit.edges.points, c.inliers):
        if np.isfinite(p[0]):
            cv2.circle(out, (int(round(p[0] * scale)), int(round(p[1] * scale))), scale,
                       (255, 0, 255) if on else (0, 0, 255), -1, cv2.LINE_AA, _SHIFT)
    return out
