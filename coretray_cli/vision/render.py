"""Synthetic camera pictures of the ball in the tilting tray.

The ball is rendered exactly: each pixel's viewing ray (lens distortion included) is
intersected with the sphere, shaded (ambient + Lambert + Blinn–Phong highlight) and
anti-aliased by the ray's distance to the sphere's limb in units of the pixel footprint.
The tray (plate, two rails at the ball's contact points, end stops, tilt shaft) is drawn
behind it from projected 3-D polylines, over a static textured background. Then, in
order: exposure (motion blur as the average of sub-frame renders of the ball), uneven
illumination, a small ball-coloured distractor, optical blur and Gaussian sensor noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from coretray_cli.tray.geometry import rot_x
from coretray_cli.vision.camera import PinholeCamera


@dataclass(frozen=True)
class TrayScene:
    """The static geometry of the tray in tray coordinates (m), sampled along theta.

    centres : (N,3) ball-centre path p(theta) over the tray's theta range.
    normals : (N,3) unit in-plane normals n = z x t of the path.
    alpha : (N,) rail contact half-angle alpha(theta) (rad).
    ball_radius : R_B (m).
    """

    centres: np.ndarray
    normals: np.ndarray
    alpha: np.ndarray
    ball_radius: float
    rail_radius: float = 0.004

    @classmethod
    def from_path(cls, centres: np.ndarray, alpha: np.ndarray, ball_radius: float) -> "TrayScene":
        """Build from sampled path points ``centres`` (N,3, tray frame, m), alpha (N,) (rad)
        and the ball's radius ``ball_radius`` (m)."""
        c = np.asarray(centres, dtype=float)
        t = np.gradient(c, axis=0)
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        n = np.cross([0.0, 0.0, 1.0], t)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return cls(c, n, np.broadcast_to(np.asarray(alpha, dtype=float), (len(c),)).copy(),
                   float(ball_radius))

    @classmethod
    def from_geometry(cls, geometry, samples: int = 161) -> "TrayScene":
        """Sample ``geometry`` (a :class:`~coretray_cli.tray.geometry.TrayGeometry`) at
        ``samples`` thetas evenly between its theta limits."""
        theta = np.linspace(*geometry.theta_limits, samples)
        return cls.from_path(geometry.ball_center_tray(theta), geometry.alpha(theta),
                             geometry.cfg.ball.radius)

    def rails(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre lines (N,3) of the two rail tubes, touching the ball at angle alpha."""
        z = np.array([0.0, 0.0, 1.0])
        out = []
        for side in (1.0, -1.0):
            d = side * np.sin(self.alpha)[:, None] * self.normals - np.cos(self.alpha)[:, None] * z
            out.append(self.centres + (self.ball_radius + self.rail_radius) * d)
        return out[0], out[1]

    def plate(self) -> tuple[float, np.ndarray]:
        """Height z_tray of the plate under the rails (m) and its outline polygon (M,3)."""
        r1, r2 = self.rails()
        z = min(r1[:, 2].min(), r2[:, 2].min()) - 0.015
        margin = self.ball_radius * 0.9
        outer = self.centres[:, :2] + margin * self.normals[:, :2]
        inner = self.centres[:, :2] - margin * self.normals[:, :2]
        poly = np.concatenate([outer, inner[::-1]])
        return z, np.column_stack([poly, np.full(len(poly), z)])


@dataclass(frozen=True)
class RenderOptions:
    """What makes the picture look like a webcam's.

    noise : std of the Gaussian sensor noise (DN, 8-bit).
    optical_blur : std of the lens/sensor Gaussian blur (px).
    uneven_lighting : depth of a smooth illumination gradient and vignette (0 = even, 0.5 = the
        darkest corner at half the brightest's).
    distractor : a small ball-coloured blob ``(u, v, radius)`` in px, or None.
    ball_bgr : ball albedo (BGR, 0..1). The default is orange (H ~ 14 in OpenCV HSV).
    light : direction towards the light, world frame (normalised internally).
    ambient, diffuse, specular : shading weights (1).
    """

    noise: float = 3.0
    optical_blur: float = 0.5
    uneven_lighting: float = 0.0
    distractor: tuple[float, float, float] | None = None
    ball_bgr: tuple[float, float, float] = (0.08, 0.42, 0.95)
    light: tuple[float, float, float] = (0.25, -0.35, 1.0)
    ambient: float = 0.42
    diffuse: float = 0.58
    specular: float = 0.35
    shininess: float = 30.0
    background_seed: int = 7


@dataclass
class Renderer:
    """Render frames of one camera looking at one tray; static layers are cached."""

    camera: PinholeCamera
    scene: TrayScene
    options: RenderOptions = field(default_factory=RenderOptions)

    def __post_init__(self) -> None:
        L = np.asarray(self.options.light, dtype=float)
        self._light = L / np.linalg.norm(L)
        self._background = self._make_background()
        self._gain = self._make_gain()
        self._f = 0.5 * (self.camera.cfg.fx + self.camera.cfg.fy)
        self._rails = self.scene.rails()
        self._plate = self.scene.plate()

    # -- static layers --------------------------------------------------------------------
    def _make_background(self) -> np.ndarray:
        """A bluish-grey floor with soft blotches (float32 BGR, 0..255)."""
        h, w = self.camera.height, self.camera.width
        rng = np.random.default_rng(self.options.background_seed)
        small = rng.normal(0.0, 1.0, (max(h // 16, 2), max(w // 16, 2))).astype(np.float32)
        blot = cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
        v = np.linspace(0.0, 1.0, h, dtype=np.float32)[:, None]
        base = np.stack([150 + 0 * v, 135 + 0 * v, 120 + 0 * v], axis=2)
        bg = base + 12.0 * blot[..., None] - 25.0 * v[..., None]
        return np.broadcast_to(bg, (h, w, 3)).astype(np.float32)

    def _make_gain(self) -> np.ndarray | None:
        s = self.options.uneven_lighting
        if s <= 0:
            return None
        h, w = self.camera.height, self.camera.width
        v, u = np.mgrid[0:h, 0:w].astype(np.float32)
        un, vn = u / (w - 1), v / (h - 1)
        gradient = 0.6 * un + 0.4 * vn                    # darker towards the bottom right
        vignette = ((un - 0.35) ** 2 + (vn - 0.3) ** 2) / 0.6
        g = 1.0 - s * np.clip(0.7 * gradient + 0.5 * vignette, 0.0, 1.0)
        return g[..., None].astype(np.float32)

    # -- tray -----------------------------------------------------------------------------
    def _draw_tray(self, img: np.ndarray, phi: float) -> None:
        cam, sc = self.camera, self.scene
        Rx = rot_x(phi)[0]
        n_world = Rx @ np.array([0.0, 0.0, 1.0])
        lam = float(np.clip(n_world @ self._light, 0.0, 1.0))
        _, outline = self._plate
        poly = cam.project(outline @ Rx.T)
        if np.all(np.isfinite(poly)):
            shade = 0.45 + 0.55 * lam
            colour = tuple(float(c) * shade for c in (58, 55, 52))
            cv2.fillPoly(img, [np.round(poly * 16).astype(np.int32)], colour,
                         lineType=cv2.LINE_AA, shift=4)
        # tilt shaft along the world x axis
        shaft = cam.project(np.array([[-0.3, 0.0, 0.0], [0.3, 0.0, 0.0]]))
        self._polyline(img, shaft, 0.012, (70, 70, 75))
        # rails and end stops
        for rail in self._rails:
            pts = rail @ Rx.T
            self._polyline(img, cam.project(pts), 2 * sc.rail_radius, (95, 92, 90),
                           depth=cam.to_camera(pts)[:, 2])
        r1, r2 = self._rails
        for i in (0, -1):
            stop = np.array([r1[i], r2[i]]) @ Rx.T
            self._polyline(img, cam.project(stop), 0.012, (40, 40, 140))

    def _polyline(self, img, px, width_m, colour, depth=None) -> None:
        if not np.all(np.isfinite(px)):
            return
        if depth is None:
            depth = np.full(len(px), np.linalg.norm(self.camera.t))
        width = max(1, int(round(self._f * width_m / float(np.median(depth)))))
        cv2.polylines(img, [np.round(px * 16).astype(np.int32)], False, colour,
                      thickness=width, lineType=cv2.LINE_AA, shift=4)

    # -- ball -----------------------------------------------------------------------------
    def ball_layer(self, centre: np.ndarray, box: tuple[int, int, int, int]):
        """Coverage (h,w; 0..1) and premultiplied colour (h,w,3) of a ball centred at ``centre``
        (world, m) over the pixel box (x0, y0, x1, y1)."""
        x0, y0, x1, y1 = box
        d = self.camera.pixel_rays()[y0:y1, x0:x1]
        o = self.camera.t
        oc = centre - o
        RB = self.scene.ball_radius
        b = d @ oc                                      # distance along the ray to the closest point
        dist2 = max(float(oc @ oc), 0.0) - b * b
        dist = np.sqrt(np.clip(dist2, 0.0, None))      # ray's distance from the sphere's centre
        cover = np.clip(0.5 + (RB - dist) * self._f / np.maximum(b, 1e-6), 0.0, 1.0)
        s = b - np.sqrt(np.clip(RB * RB - dist2, 0.0, None))
        p = o + s[..., None] * d
        n = (p - centre) / RB
        n /= np.linalg.norm(n, axis=2, keepdims=True)
        opt = self.options
        lam = np.clip(n @ self._light, 0.0, 1.0)
        half = self._light - d
        half /= np.linalg.norm(half, axis=2, keepdims=True)
        spec = opt.specular * np.clip(np.einsum("ijk,ijk->ij", n, half), 0.0, 1.0) ** opt.shininess
        albedo = np.asarray(opt.ball_bgr, dtype=np.float32) * 255.0
        colour = albedo * (opt.ambient + opt.diffuse * lam)[..., None] + 255.0 * spec[..., None]
        return cover.astype(np.float32), (colour * cover[..., None]).astype(np.float32)

    def _ball_box(self, centres: np.ndarray) -> tuple[int, int, int, int] | None:
        px = self.camera.project(centres)
        if not np.all(np.isfinite(px)):
            return None
        r = self.camera.sphere_image_radius(centres, self.scene.ball_radius).max() * 1.4 + 4
        (u0, v0), (u1, v1) = px.min(axis=0) - r, px.max(axis=0) + r
        x0, y0 = max(int(u0), 0), max(int(v0), 0)
        x1, y1 = min(int(np.ceil(u1)) + 1, self.camera.width), min(int(np.ceil(v1)) + 1, self.camera.height)
        if x0 >= x1 or y0 >= y1:
            return None
        return x0, y0, x1, y1

    # -- a frame --------------------------------------------------------------------------
    def render(self, ball_centres: np.ndarray, phi: float, rng: np.random.Generator | None = None
               ) -> np.ndarray:
        """One BGR uint8 frame.

        ball_centres : (3,) or (S,3) world positions of the ball centre (m); several rows are
            sub-frame positions over the exposure, averaged into motion blur.
        phi : tray tilt at the frame time (rad).
        rng : generator of the sensor noise (a fixed default if None).
        """
        opt = self.options
        img = self._background.copy()
        self._draw_tray(img, float(phi))
        centres = np.atleast_2d(np.asarray(ball_centres, dtype=float))
        box = self._ball_box(centres)
        if box is not None:
            x0, y0, x1, y1 = box
            cover = np.zeros((y1 - y0, x1 - x0), np.float32)
            colour = np.zeros((y1 - y0, x1 - x0, 3), np.float32)
            for c in centres:
                cv, col = self.ball_layer(c, box)
                cover += cv
                colour += col
            cover /= len(centres)
            colour /= len(centres)
            roi = img[y0:y1, x0:x1]
            roi *= (1.0 - cover)[..., None]
            roi += colour
        if self._gain is not None:
            img *= self._gain
        if opt.distractor is not None:
            u, v, r = opt.distractor
            hue_shift = np.array([0.05, 0.40, 0.90], np.float32) * 255.0 * 0.8
            cv2.circle(img, (int(round(u * 16)), int(round(v * 16))), int(round(r * 16)),
                       tuple(float(x) for x in hue_shift), -1, lineType=cv2.LINE_AA, shift=4)
        if opt.optical_blur > 0:
            img = cv2.GaussianBlur(img, (0, 0), opt.optical_blur)
        if opt.noise > 0:
            rng = rng if rng is not None else np.random.default_rng(0)
            img += rng.normal(0.0, opt.noise, img.shape).astype(np.float32)
        return np.clip(img + 0.5, 0, 255).astype(np.uint8)
