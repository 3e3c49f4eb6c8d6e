"""Finding the ball in one frame: colour mask, clean-up, largest blob, its enclosing circle.

The blob's minimum enclosing circle is the paper's centre estimate (Sec. II-B, ``mec``);
its contour is what :mod:`coretray_cli.vision.cone` fits the silhouette cone to
(``contour``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from coretray_cli.config.camera import BallColour, Detection as DetectionSettings


@dataclass
class Blob:
    """The largest ball-coloured blob of a frame (pixel coordinates of the full frame)."""

    contour: np.ndarray        # (N,2) boundary pixels (int), px
    area: float                # px^2
    mec_centre: np.ndarray     # (2,) px
    mec_radius: float          # px
    touches_window: bool       # the blob reaches the edge of the searched window


class BallDetector:
    """Colour segmentation of the ball with the camera config's HSV range ``colour`` and
    detection ``settings``."""

    def __init__(self, colour: BallColour, settings: DetectionSettings):
        lo, hi = np.array(colour.hsv_lower, np.uint8), np.array(colour.hsv_upper, np.uint8)
        if lo[0] <= hi[0]:
            self._ranges = [(lo, hi)]
        else:                                   # hue wraps through red
            self._ranges = [(lo, np.array([179, hi[1], hi[2]], np.uint8)),
                            (np.array([0, lo[1], lo[2]], np.uint8), hi)]
        k = settings.morph_kernel_px
        self._kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)) if k > 1 else None
        self.min_area = settings.min_area_px

    def mask(self, bgr: np.ndarray) -> np.ndarray:
        """Binary ball mask (uint8 0/255) of a BGR image ``bgr`` (H,W,3, uint8), opened
        (isolated specks removed).

        Holes (the specular highlight) need no closing: only the outer contour is used.
        """
        hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
        lo, hi = self._ranges[0]
        m = cv2.inRange(hsv, lo, hi)
        for lo, hi in self._ranges[1:]:
            m |= cv2.inRange(hsv, lo, hi)
        if self._kernel is not None:
            m = cv2.morphologyEx(m, cv2.MORPH_OPEN, self._kernel)
        return m

    def find(self, frame: np.ndarray, window: tuple[int, int, int, int] | None = None) -> Blob | None:
        """The largest blob inside ``window`` = (x0, y0, x1, y1) px (whole frame if None)."""
        h, w = frame.shape[:2]
        x0, y0, x1, y1 = window if window is not None else (0, 0, w, h)
        # A window of a frame decoded by another thread is not in this core's cache: a
        # compact copy (a streaming memcpy per row) and the colour conversion of the copy
        # cost less than converting the strided window in place (measured in the tracking
        # loop: ~9 us less on a 130x130 px window, of ~110 us per frame).
        roi = np.ascontiguousarray(frame[y0:y1, x0:x1]) if window is not None else frame
        # contours come back in full-frame pixels (findContours' offset): no per-frame
        # numpy arithmetic on them
        contours, _ = cv2.findContours(self.mask(roi), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE,
                                       offset=(x0, y0))
        if not contours:
            return None
        if len(contours) == 1:
            best, area = contours[0], cv2.contourArea(contours[0])
        else:
            areas = [cv2.contourArea(c) for c in contours]
            k = int(np.argmax(areas))
            best, area = contours[k], areas[k]
        if area < self.min_area:
            return None
        (u, v), r = cv2.minEnclosingCircle(best)
        bx, by, bw, bh = cv2.boundingRect(best)
        touches = ((bx <= x0 and x0 > 0) or (by <= y0 and y0 > 0)
                   or (bx + bw >= x1 and x1 < w) or (by + bh >= y1 and y1 < h))
        return Blob(best.reshape(-1, 2), float(area), np.array([u, v]), float(r), touches)

    def find_downscaled(self, frame: np.ndarray, factor: int) -> Blob | None:
        """The largest blob of the whole frame searched at 1/factor of its resolution (a
        factor^2 cheaper search), its contour and circle mapped back to full-frame px."""
        h, w = frame.shape[:2]
        small = cv2.resize(frame, (w // factor, h // factor), interpolation=cv2.INTER_AREA)
        min_area, self.min_area = self.min_area, max(1, self.min_area // (factor * factor))
        try:
            blob = self.find(small)
        finally:
            self.min_area = min_area
        if blob is None:
            return None
        shift = 0.5 * (factor - 1)                  # pixel centres of the small image
        return Blob((blob.contour * factor + shift).astype(float), blob.area * factor * factor,
                    blob.mec_centre * factor + shift, blob.mec_radius * factor, False)
