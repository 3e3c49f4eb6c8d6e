"""Footage as a real camera films it: a renderer written apart from the tracker's assumptions.

:mod:`coretray_cli.vision.render` draws the ball with an analytic anti-aliased outline and
an even, mostly ambient light, which flatters a colour-mask tracker. This renderer does
what a desk lamp, a webcam and a person in the room do instead, each by its own means:

* **rays, not outlines**: every pixel over the ball is sampled by ``samples`` rays jittered
  in position and in time over the exposure (motion blur and anti-aliasing from the same
  samples); the rays come from this module's own Newton inversion of the lens distortion,
  not from OpenCV's;
* **a lamp from one side and above** (``zenith_deg`` from the vertical) with little room
  light: the far limb of the ball stays nearly black; Oren–Nayar diffuse reflection of a
  rough ball, a GGX glossy coat with a Fresnel term (a clipped highlight), a soft terminator
  and a soft shadow of the ball on the plate from the lamp's angular size;
* **the lens and the sensor**: vignetting ``x (1 - v r^2 / (W/2)^2)``, Gaussian optical
  blur, an RGGB Bayer mosaic with the sensor noise added to the raw samples, OpenCV's
  demosaicing, the sRGB tone curve;
* **the room**: occluders (a dark sleeve with a hand, a bare hand) scripted relative to
  the ball, with their own motion blur, and small static distractors of other colours.

It also renders views of a calibration board (:meth:`FootageRenderer.render_board`) through
the same lens and sensor.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from coretray_cli.config.footage import FootageSettings, Occluder, colour_of
from coretray_cli.tray.geometry import rot_x
from coretray_cli.vision.camera import PinholeCamera
from coretray_cli.vision.render import TrayScene

#: Newton steps of the lens-distortion inversion: converges to 1e-12 in normalised
#: coordinates within 6 steps for |k1| < 0.3 over a 640x480 image.
NEWTON_STEPS = 10
#: Sub-frame times at which moving occluders are drawn over the exposure (1).
OCCLUDER_TIME_SAMPLES = 5
#: Points on the ball's true outline tested against the occluders for the truth's
#: visible fraction (1): 0.28 % of the arc each.
OUTLINE_POINTS = 360
#: Points over the ball's image disc for the truth's visible area fraction (1).
AREA_POINTS = 400
#: Rays per pixel over a calibration board (1): a 2 x 2 grid anti-aliases its straight
#: edges; its texture has several texels per pixel.
BOARD_SAMPLES = 4
#: OpenCV's demosaicing code for an RGGB mosaic (R at even rows and columns): OpenCV names
#: Bayer patterns by the second row's second and third pixels, hence "BG".
BAYER_RGGB_TO_BGR = cv2.COLOR_BayerBG2BGR


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """The sRGB tone curve: linear light (0..1) -> encoded value (0..1), float32."""
    x = np.clip(linear, 0.0, 1.0).astype(np.float32)
    low = x <= 0.0031308
    out = 1.055 * cv2.pow(np.maximum(x, np.float32(0.0031308)), 1.0 / 2.4) - 0.055
    out[low] = 12.92 * x[low]
    return out


#: The sRGB curve tabulated on 2^16 linear levels (a step of 0.05 DN where it is steepest).
_SRGB_TABLE = srgb_encode(np.linspace(0.0, 1.0, 65536, dtype=np.float32))


def _tone_srgb(linear: np.ndarray) -> np.ndarray:
    """:func:`srgb_encode` by table look-up (for whole frames)."""
    idx = (np.clip(linear, 0.0, 1.0) * np.float32(65535) + np.float32(0.5)).astype(np.uint16)
    return _SRGB_TABLE[idx]


class LensRays:
    """Undistorted normalised coordinates of every pixel centre and their derivatives.

    The Brown–Conrady distortion (k1, k2, p1, p2, k3) of the camera is inverted by Newton's
    method per pixel (this module's own, independent of ``cv2.undistortPoints``). A ray
    at a sub-pixel offset ``o`` (px) from a pixel centre is ``xn + J o`` (first order; the
    second-order term is below 1e-5 px for offsets within half a pixel).
    """

    def __init__(self, camera: PinholeCamera):
        cfg = camera.cfg
        self.camera = camera
        v, u = np.mgrid[0:cfg.height, 0:cfg.width].astype(float)
        xd = np.stack([(u - cfg.cx) / cfg.fx, (v - cfg.cy) / cfg.fy], axis=-1)
        xn = xd.copy()
        if camera.distorted:
            for _ in range(NEWTON_STEPS):
                f, jac = self._distort(xn, camera.D)
                xn -= _solve2(jac, f - xd)
            _, jac = self._distort(xn, camera.D)
        else:
            jac = np.broadcast_to(np.eye(2), xn.shape[:-1] + (2, 2))
        inv = _inverse2(jac)                              # d xn / d xd
        inv[..., :, 0] /= cfg.fx                          # d xn / d px
        inv[..., :, 1] /= cfg.fy
        self.xn = xn.astype(np.float32)
        self.jacobian = inv.astype(np.float32)

    @staticmethod
    def _distort(xn: np.ndarray, D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distorted coordinates of xn (...,2) and the Jacobian d xd / d xn (...,2,2)."""
        k1, k2, p1, p2, k3 = D
        x, y = xn[..., 0], xn[..., 1]
        r2 = x * x + y * y
        rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        drad = k1 + r2 * (2 * k2 + 3 * k3 * r2)          # d rad / d r2
        xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        jac = np.empty(xn.shape[:-1] + (2, 2))
        jac[..., 0, 0] = rad + 2 * x * x * drad + 2 * p1 * y + 6 * p2 * x
        jac[..., 0, 1] = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y
        jac[..., 1, 0] = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y
        jac[..., 1, 1] = rad + 2 * y * y * drad + 6 * p1 * y + 2 * p2 * x
        return np.stack([xd, yd], axis=-1), jac

    def rays(self, pixels: tuple[np.ndarray, np.ndarray], offsets: np.ndarray) -> tuple[np.ndarray, ...]:
        """World rays of the pixels (rows, columns: index arrays (M,)) at sub-pixel offsets
        (M, S, 2) px, as three float32 component arrays (M, S)."""
        rows, cols = pixels
        xn, J = self.xn[rows, cols], self.jacobian[rows, cols]
        ox, oy = offsets[..., 0], offsets[..., 1]
        x = xn[:, 0:1] + J[:, 0, 0:1] * ox + J[:, 0, 1:2] * oy
        y = xn[:, 1:2] + J[:, 1, 0:1] * ox + J[:, 1, 1:2] * oy
        inv = 1.0 / np.sqrt(x * x + y * y + 1.0)
        x, y = x * inv, y * inv
        R = self.camera.R.astype(np.float32)
        return tuple(R[i, 0] * x + R[i, 1] * y + R[i, 2] * inv for i in range(3))


def _inverse2(m: np.ndarray) -> np.ndarray:
    """Inverses of 2x2 matrices (..., 2, 2)."""
    a, b, c, d = m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1]
    det = a * d - b * c
    out = np.empty(m.shape)
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = d / det, -b / det, -c / det, a / det
    return out


def _solve2(m: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Solutions x of m x = r for 2x2 matrices m (..., 2, 2) and r (..., 2)."""
    inv = _inverse2(m)
    return np.stack([inv[..., 0, 0] * r[..., 0] + inv[..., 0, 1] * r[..., 1],
                     inv[..., 1, 0] * r[..., 0] + inv[..., 1, 1] * r[..., 1]], axis=-1)


@dataclass
class FrameTruth:
    """What one rendered frame shows of the ball: the fractions of its outline's arc and
    of its image area not hidden by an occluder or the image border (1)."""

    visible_fraction: float
    visible_area_fraction: float


class Sensor:
    """Lens and sensor after the scene's linear radiance: vignetting, optical blur, the tone
    curve, the Bayer mosaic with its noise, demosaicing, 8-bit quantisation.

    width, height : the image size (px); vignetting : relative fall-off of the brightness at
    the half-width from the centre (1); optical_blur : std of the Gaussian blur (px); noise :
    std of the Gaussian noise (DN) on the raw mosaic (on each channel without one); bayer :
    sample through an RGGB mosaic and demosaic; tone : the tone curve, ``srgb`` or ``linear``.
    """

    def __init__(self, width: int, height: int, vignetting: float, optical_blur: float,
                 noise: float, bayer: bool, tone: str):
        v, u = np.mgrid[0:height, 0:width].astype(np.float32)
        r2 = (u - (width - 1) / 2) ** 2 + (v - (height - 1) / 2) ** 2
        self.gain = (1.0 - vignetting * r2 / (width / 2) ** 2)[..., None].astype(np.float32)
        self.optical_blur, self.noise, self.bayer, self.tone = optical_blur, noise, bayer, tone

    def capture(self, radiance: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """8-bit BGR frame of a linear radiance image (h, w, 3; 1 = full scale); ``rng``
        draws the noise."""
        img = radiance * self.gain
        if self.optical_blur > 0:
            img = cv2.GaussianBlur(img, (0, 0), self.optical_blur)
        img = _tone_srgb(img) if self.tone == "srgb" else np.clip(img, 0.0, 1.0)
        img *= np.float32(255.0)
        if not self.bayer:
            img += np.float32(self.noise) * rng.standard_normal(img.shape, dtype=np.float32)
            return np.clip(img + 0.5, 0, 255).astype(np.uint8)
        h, w = img.shape[:2]
        raw = np.empty((h, w), np.float32)
        raw[0::2, 0::2] = img[0::2, 0::2, 2]          # R
        raw[0::2, 1::2] = img[0::2, 1::2, 1]          # G
        raw[1::2, 0::2] = img[1::2, 0::2, 1]          # G
        raw[1::2, 1::2] = img[1::2, 1::2, 0]          # B
        raw += np.float32(self.noise) * rng.standard_normal(raw.shape, dtype=np.float32)
        raw8 = np.clip(raw + 0.5, 0, 255).astype(np.uint8)
        return cv2.cvtColor(raw8, BAYER_RGGB_TO_BGR)


def _stratified_offsets(rng: np.random.Generator, m: int, s: int) -> np.ndarray:
    """Sub-pixel offsets (m, s, 2) px in [-0.5, 0.5): s samples per pixel jittered within the
    cells of a k x k grid (k = floor(sqrt(s)); the samples beyond k^2 fall anywhere), so that
    a pixel's coverage of an edge is estimated with little sampling noise."""
    k = max(int(np.sqrt(s)), 1)
    cell = np.arange(s) % (k * k)
    base = np.stack([cell % k, cell // k], axis=-1).astype(np.float32)
    jitter = rng.random((m, s, 2), dtype=np.float32)
    grid = (base[None] + jitter) / np.float32(k)
    free = np.arange(s) >= k * k
    grid[:, free] = jitter[:, free]
    return grid - np.float32(0.5)


def _segment_distance(px: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (px) of points px (..., 2) from the segment a-b."""
    ab = b - a
    t = np.clip(((px - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(px - (a + t[..., None] * ab), axis=-1)


@dataclass(frozen=True)
class OccluderShape:
    """An occluder at one instant, as capsules (a, b, radius) in px with their linear BGR
    colour and a cylinder's across-shading."""

    capsules: tuple[tuple[np.ndarray, np.ndarray, float, tuple[float, float, float]], ...]

    def signed_distance(self, px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (px, < 0 inside) of px (..., 2) to the union, and the index of the
        nearest capsule."""
        d = np.stack([_segment_distance(px, a, b) - r for a, b, r, _ in self.capsules])
        k = np.argmin(d, axis=0)
        return np.take_along_axis(d, k[None], axis=0)[0], k


def occluder_shape(occ: Occluder, tip: np.ndarray, width_px: float) -> OccluderShape:
    """The capsules of a sleeve with a hand, or a bare hand and forearm, whose fingertips
    are at ``tip`` (px), ``width_px`` wide, coming from ``occ.direction_deg``."""
    ang = np.radians(occ.direction_deg)
    back = np.array([np.cos(ang), np.sin(ang)])          # from the tip towards the arm
    side = np.array([-back[1], back[0]])
    w = width_px
    skin = (0.26, 0.41, 0.75)
    sleeve = (0.045, 0.035, 0.03) if occ.kind == "sleeve" else skin
    palm = tip + 0.75 * w * back
    caps = [(palm + 0.55 * w * back, palm + 4000.0 * back, 0.5 * w, sleeve),
            (palm, palm + 0.35 * w * back, 0.42 * w, skin)]
    for k, lateral in enumerate((-0.3, -0.1, 0.1, 0.3)):
        length = (0.55, 0.68, 0.72, 0.62)[k] * w
        root = palm + lateral * w * side - 0.15 * w * back
        caps.append((root, root - length * back + 0.08 * lateral * w * side, 0.09 * w, skin))
    thumb = palm + 0.42 * w * side
    caps.append((thumb, thumb + 0.35 * w * side - 0.3 * w * back, 0.11 * w, skin))
    return OccluderShape(tuple((np.asarray(a, float), np.asarray(b, float), float(r), c)
                               for a, b, r, c in caps))


class FootageRenderer:
    """Frames of the tray and ball (and of calibration boards) through one camera, with
    the hostile effects of a :class:`~coretray_cli.config.footage.FootageSettings`.

    scene : the tray (None: boards only, :meth:`render_board`); settings : the footage
    settings; noise (DN on the raw mosaic), optical_blur (px) come from the profile's video
    section.
    """

    def __init__(self, camera: PinholeCamera, scene: TrayScene | None, settings: FootageSettings,
                 noise: float, optical_blur: float):
        self.camera, self.scene, self.settings = camera, scene, settings
        cfg = camera.cfg
        self.lens = LensRays(camera)
        self.sensor = Sensor(cfg.width, cfg.height, settings.vignetting, optical_blur, noise,
                             settings.bayer, settings.tone)
        lt = settings.light
        z, a = np.radians(lt.zenith_deg), np.radians(lt.azimuth_deg)
        self.light = np.array([np.sin(z) * np.cos(a), np.sin(z) * np.sin(a), np.cos(z)])
        self.light_rgb = lt.intensity * np.asarray(lt.colour, np.float32)
        self.sin_eps = float(np.sin(np.radians(lt.angular_radius_deg)))
        self.f = 0.5 * (cfg.fx + cfg.fy)
        self._background = self._make_background()
        if scene is not None:
            self._rails = scene.rails()
            self._plate_z, self._plate = scene.plate()
        # image direction of the light (for shading the occluders' cylinders)
        p0 = camera.project(np.array([[0.0, 0.3, 0.0]]))[0]
        p1 = camera.project(np.array([[0.0, 0.3, 0.0]]) + 0.05 * self.light)[0]
        dl = p1 - p0
        self._light_img = dl / max(np.linalg.norm(dl), 1e-9)

    # -- irradiance helpers ---------------------------------------------------------------
    def _ambient(self, nz) -> np.ndarray:
        amb = self.settings.ambient
        return amb.sky * 0.5 * (1 + nz) + amb.ground * 0.5 * (1 - nz)

    def _flat(self, albedo, normal) -> np.ndarray:
        """Linear BGR radiance of a matte flat surface of ``albedo`` facing ``normal``."""
        lam = max(float(np.dot(normal, self.light)), 0.0)
        return np.asarray(albedo, np.float32) * (self.light_rgb * lam + self._ambient(normal[2]))

    # -- static background ----------------------------------------------------------------
    def _make_background(self) -> np.ndarray:
        """A concrete floor: grey-blue, mottled at several scales, with tile seams and the
        lamp's fall-off across it (linear BGR radiance)."""
        cfg = self.camera.cfg
        h, w = cfg.height, cfg.width
        rng = np.random.default_rng(self.settings.background_seed)
        tex = np.zeros((h, w), np.float32)
        for scale, amp in ((64, 0.10), (16, 0.06), (4, 0.05), (1, 0.03)):
            small = rng.normal(0.0, 1.0, (h // scale + 2, w // scale + 2)).astype(np.float32)
            tex += amp * cv2.resize(small, (w + 2 * scale, h + 2 * scale),
                                    interpolation=cv2.INTER_CUBIC)[scale:scale + h, scale:scale + w]
        v, u = np.mgrid[0:h, 0:w].astype(np.float32)
        seams = (np.abs(((u + 0.3 * v) % 160) - 80) > 78.5) | (np.abs((v % 150) - 75) > 73.8)
        tex -= 0.25 * seams
        fall = 1.0 + 0.18 * ((u / w - 0.5) * self._light_dir_image()[0] + (v / h - 0.5) * self._light_dir_image()[1])
        albedo = np.array([0.22, 0.19, 0.17], np.float32)
        irr = self.light_rgb * np.cos(np.radians(self.settings.light.zenith_deg)) + self._ambient(1.0)
        return (albedo * irr)[None, None, :] * ((1 + tex) * fall)[..., None]

    def _light_dir_image(self) -> np.ndarray:
        a = np.radians(self.settings.light.azimuth_deg)
        d = self.camera.R.T @ np.array([np.cos(a), np.sin(a), 0.0])
        return d[:2] / max(np.linalg.norm(d[:2]), 1e-9)

    # -- the tray ---------------------------------------------------------------------------
    def _draw_tray(self, img: np.ndarray, phi: float) -> np.ndarray:
        """Plate, shaft, rails (with glints) and end stops over ``img``; returns the plate mask."""
        cam, sc = self.camera, self.scene
        Rx = rot_x(phi)[0]
        normal = Rx @ np.array([0.0, 0.0, 1.0])
        mask = np.zeros(img.shape[:2], np.uint8)
        poly = cam.project(self._plate @ Rx.T)
        if np.all(np.isfinite(poly)):
            pts = [np.round(poly * 16).astype(np.int32)]
            cv2.fillPoly(img, pts, tuple(map(float, self._flat((0.045, 0.045, 0.05), normal))),
                         lineType=cv2.LINE_AA, shift=4)
            cv2.fillPoly(mask, pts, 255, shift=4)
        shaft = cam.project(np.array([[-0.3, 0.0, 0.0], [0.3, 0.0, 0.0]]))
        self._tube(img, shaft, 0.012, (0.10, 0.10, 0.11), None)
        for rail in self._rails:
            pts = rail @ Rx.T
            self._tube(img, cam.project(pts), 2 * sc.rail_radius, (0.30, 0.30, 0.31),
                       cam.to_camera(pts)[:, 2])
        r1, r2 = self._rails
        for i in (0, -1):
            stop = np.array([r1[i], r2[i]]) @ Rx.T
            self._tube(img, cam.project(stop), 0.012, (0.03, 0.03, 0.45), None)
        return mask

    def _tube(self, img, px, width_m, albedo, depth) -> None:
        """A shaded tube along the polyline px: body, and a glint on the lamp's side."""
        if not np.all(np.isfinite(px)):
            return
        d = float(np.median(depth)) if depth is not None else float(np.linalg.norm(self.camera.t))
        width = max(1, int(round(self.f * width_m / d)))
        body = self._flat(albedo, np.array([0.0, 0.0, 1.0])) * 0.8
        cv2.polylines(img, [np.round(px * 16).astype(np.int32)], False, tuple(map(float, body)),
                      thickness=width, lineType=cv2.LINE_AA, shift=4)
        off = 0.25 * width * self._light_img
        glint = np.round((px + off) * 16).astype(np.int32)
        cv2.polylines(img, [glint], False, tuple(map(float, 0.9 * self.light_rgb)),
                      thickness=max(1, width // 4), lineType=cv2.LINE_AA, shift=4)

    # -- the ball ---------------------------------------------------------------------------
    def _ball_box(self, centres: np.ndarray) -> tuple[int, int, int, int] | None:
        cam = self.camera
        px = cam.project(centres)
        if not np.all(np.isfinite(px)):
            return None
        r = cam.sphere_image_radius(centres, self.scene.ball_radius).max() * 1.3 + 3
        (u0, v0), (u1, v1) = px.min(axis=0) - r, px.max(axis=0) + r
        x0, y0 = max(int(u0), 0), max(int(v0), 0)
        x1 = min(int(np.ceil(u1)) + 1, cam.width)
        y1 = min(int(np.ceil(v1)) + 1, cam.height)
        return (x0, y0, x1, y1) if x0 < x1 and y0 < y1 else None

    def _shade_ball(self, n: tuple, v: tuple) -> np.ndarray:
        """Linear BGR radiance (M,3) of the ball at surface normals n seen from directions v
        (towards the camera), each a tuple of three (M,) component arrays."""
        ball = self.settings.ball
        L = self.light.astype(np.float32)
        nx, ny, nz = n
        vx, vy, vz = v
        cos_i = nx * L[0] + ny * L[1] + nz * L[2]
        cos_r = np.clip(nx * vx + ny * vy + nz * vz, 1e-4, 1.0)
        e = np.float32(self.sin_eps)
        # soft terminator of a lamp of angular radius eps
        irr = np.where(cos_i > e, cos_i, np.where(cos_i < -e, 0.0, (cos_i + e) ** 2 / (4 * e)))
        # Oren-Nayar diffuse reflection of a rough surface (roughness sigma)
        s2 = ball.roughness ** 2
        A, B = 1 - 0.5 * s2 / (s2 + 0.33), 0.45 * s2 / (s2 + 0.09)
        ci = np.clip(cos_i, 1e-4, 1.0)
        cos_a, cos_b = np.minimum(ci, cos_r), np.maximum(ci, cos_r)
        sin_a_tan_b = np.sqrt(1 - cos_a ** 2) * np.sqrt(1 - cos_b ** 2) / cos_b
        lpx, lpy, lpz = L[0] - nx * cos_i, L[1] - ny * cos_i, L[2] - nz * cos_i
        vpx, vpy, vpz = vx - nx * cos_r, vy - ny * cos_r, vz - nz * cos_r
        cos_phi = (lpx * vpx + lpy * vpy + lpz * vpz) / (
            np.sqrt((lpx ** 2 + lpy ** 2 + lpz ** 2) * (vpx ** 2 + vpy ** 2 + vpz ** 2)) + 1e-9)
        on = A + B * np.maximum(cos_phi, 0.0) * sin_a_tan_b
        # GGX glossy coat with Schlick's Fresnel term and Smith-Schlick shadowing
        hx, hy, hz = L[0] + vx, L[1] + vy, L[2] + vz
        hn = 1.0 / np.sqrt(hx * hx + hy * hy + hz * hz)
        nh = np.clip((nx * hx + ny * hy + nz * hz) * hn, 0.0, 1.0)
        vh = np.clip((vx * hx + vy * hy + vz * hz) * hn, 0.0, 1.0)
        a2 = ball.gloss_roughness ** 2
        D = a2 / (np.pi * (nh * nh * (a2 - 1) + 1) ** 2)
        k = ball.gloss_roughness / 2
        G = ci / (ci * (1 - k) + k) * cos_r / (cos_r * (1 - k) + k)
        F = ball.f0 + (1 - ball.f0) * (1 - vh) ** 5
        spec = np.where(cos_i > 0, D * G * F / (4 * cos_r), 0.0)
        albedo = np.asarray(ball.albedo, np.float32)
        amb = self._ambient(nz)
        direct = (1 - ball.f0) * irr * on
        return (albedo[None, :] * (direct[:, None] * self.light_rgb[None, :] + amb[:, None])
                + spec[:, None] * self.light_rgb[None, :]).astype(np.float32)

    def _draw_ball(self, img: np.ndarray, centres: np.ndarray, rng: np.random.Generator) -> None:
        """The ball over img, sampled by jittered rays over the exposure (centres (T,3) at
        equally spaced sub-frame times)."""
        box = self._ball_box(centres)
        if box is None:
            return
        cam, R = self.camera, self.scene.ball_radius
        x0, y0, x1, y1 = box
        pr = cam.pixel_rays()[y0:y1, x0:x1]
        oc = centres - cam.t
        b = pr @ oc.T
        miss = np.sqrt(np.maximum(np.einsum("ij,ij->i", oc, oc) - b * b, 0.0))
        footprint = np.linalg.norm(oc, axis=1) / self.f               # m per px at the ball
        rows, cols = np.nonzero((miss < R + 1.5 * footprint).any(axis=2))
        if rows.size == 0:
            return
        rows, cols = rows + y0, cols + x0
        M, S, T = rows.size, self.settings.samples, len(centres)
        offsets = _stratified_offsets(rng, M, S)
        # stratified times: sample s covers [s, s+1)/S of the exposure, in random order per pixel
        order = np.argsort(rng.random((M, S), dtype=np.float32), axis=1)
        tau = (order + rng.random((M, S), dtype=np.float32)) / np.float32(S)
        dx, dy, dz = self.lens.rays((rows, cols), offsets)
        if T > 1:
            pos = tau * np.float32(T - 1)
            i0 = np.minimum(pos.astype(np.intp), T - 2)
            frac = pos - i0
            C = centres.astype(np.float32) - cam.t.astype(np.float32)
            cx, cy, cz = (C[i0, j] + (C[i0 + 1, j] - C[i0, j]) * frac for j in range(3))
        else:
            cx, cy, cz = (np.full((M, S), np.float32(oc[0, j])) for j in range(3))
        bb = dx * cx + dy * cy + dz * cz
        disc = bb * bb - (cx * cx + cy * cy + cz * cz - np.float32(R * R))
        hit = disc > 0
        if not hit.any():
            return
        s = bb[hit] - np.sqrt(disc[hit])
        d = (dx[hit], dy[hit], dz[hit])
        inv_r = np.float32(1.0 / R)
        n = ((s * d[0] - cx[hit]) * inv_r, (s * d[1] - cy[hit]) * inv_r, (s * d[2] - cz[hit]) * inv_r)
        rad = self._shade_ball(n, (-d[0], -d[1], -d[2]))
        pix = np.broadcast_to(np.arange(M)[:, None], (M, S))[hit]
        cover = np.bincount(pix, minlength=M).astype(np.float32) / S
        colour = np.stack([np.bincount(pix, rad[:, c], minlength=M) for c in range(3)], axis=1) / S
        img[rows, cols] = img[rows, cols] * (1.0 - cover)[:, None] + colour.astype(np.float32)

    def _shadow(self, img: np.ndarray, plate_mask: np.ndarray, centre: np.ndarray, phi: float) -> None:
        """Darken the plate where the ball (centre, m, world) hides the lamp, with a penumbra
        from the lamp's angular radius."""
        cam, L = self.camera, self.light
        Rx = rot_x(phi)[0]
        normal = Rx @ np.array([0.0, 0.0, 1.0])
        plane_point = Rx @ np.array([0.0, 0.0, self._plate_z])
        # shadow centre: the ball centre pushed along -L onto the plate plane
        s = (centre - plane_point) @ normal / max(L @ normal, 1e-6)
        shadow_c = centre - s * L
        box = self._ball_box(np.array([centre, shadow_c]))
        if box is None:
            return
        x0, y0, x1, y1 = box
        rays = cam.pixel_rays()[y0:y1, x0:x1]
        denom = rays @ normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((plane_point - cam.t) @ normal) / denom
        q = cam.t + t[..., None] * rays
        cq = centre - q
        along = cq @ L
        perp = np.linalg.norm(cq - along[..., None] * L, axis=-1)
        R = self.scene.ball_radius
        width = np.maximum(self.sin_eps * along, 1e-4)
        x = np.clip((perp - (R - width)) / (2 * width), 0.0, 1.0)
        shade = np.where(along > 0, 1.0 - x * x * (3 - 2 * x), 0.0)
        direct = float(self.light_rgb.mean() * max(L @ normal, 0.0))
        share = direct / (direct + float(self._ambient(normal[2])) + 1e-9)
        factor = 1.0 - share * shade * (plate_mask[y0:y1, x0:x1] > 0)
        img[y0:y1, x0:x1] *= factor[..., None].astype(np.float32)

    # -- occluders and distractors ----------------------------------------------------------
    def occluders_at(self, t: float, ball_px: np.ndarray, ball_r_px: float) -> list[OccluderShape]:
        """The occluders present at hall time t (s), placed relative to the ball's image
        centre ball_px (px) and radius ball_r_px (px) where their frame is the ball."""
        shapes = []
        for occ in self.settings.occluders:
            times = [k.t for k in occ.keys]
            if not times[0] <= t <= times[-1]:
                continue
            at = np.array([np.interp(t, times, [k.at[j] for k in occ.keys]) for j in (0, 1)])
            if occ.frame == "ball":
                tip, width = ball_px + at * ball_r_px, occ.width * ball_r_px
            else:
                tip, width = at, occ.width
            shapes.append(occluder_shape(occ, tip, width))
        return shapes

    def _draw_occluders(self, img: np.ndarray, times: np.ndarray, ball_px: np.ndarray,
                        ball_r: np.ndarray) -> None:
        """Occluders over img, averaged over the exposure (times (K,) s with the ball's image
        centre (K,2) px and radius (K,) px at each)."""
        per_time = [self.occluders_at(t, c, r) for t, c, r in zip(times, ball_px, ball_r)]
        if not any(per_time):
            return
        h, w = img.shape[:2]
        cover = np.zeros((h, w), np.float32)
        colour = np.zeros((h, w, 3), np.float32)
        for shapes in per_time:
            mine = np.zeros((h, w), np.float32)        # this instant's union coverage
            for shape in shapes:
                for a, b, r, albedo in shape.capsules:
                    lo = np.floor(np.minimum(a, b) - r - 1).astype(int)
                    hi = np.ceil(np.maximum(a, b) + r + 2).astype(int)
                    x0, y0 = max(lo[0], 0), max(lo[1], 0)
                    x1, y1 = min(hi[0], w), min(hi[1], h)
                    if x0 >= x1 or y0 >= y1:
                        continue
                    v, u = np.mgrid[y0:y1, x0:x1].astype(np.float32)
                    axis = _segment_distance(np.stack([u, v], axis=-1), a.astype(np.float32),
                                             b.astype(np.float32))
                    c = np.clip(0.5 + r - axis, 0.0, 1.0)
                    # a cylinder's shading across its width: brightest along its axis
                    lit = 0.35 + 0.65 * np.sqrt(np.clip(1 - (axis / r) ** 2, 0.0, 1.0))
                    rad = (np.asarray(albedo, np.float32)
                           * (self.light_rgb * 0.8 * lit[..., None] + self._ambient(1.0)))
                    old = mine[y0:y1, x0:x1]
                    new = np.maximum(old, c)
                    gain = new - old                       # what this capsule adds to the union
                    colour[y0:y1, x0:x1] += gain[..., None] * rad
                    mine[y0:y1, x0:x1] = new
            cover += mine
        n = np.float32(len(times))
        img *= (1.0 - cover / n)[..., None]
        img += colour / n

    def _draw_distractors(self, img: np.ndarray, layer: str) -> None:
        for dis in self.settings.distractors:
            if dis.layer != layer:
                continue
            rad = self._flat(colour_of(dis.colour), np.array([0.0, 0.0, 1.0]))
            u, v = dis.at
            cv2.circle(img, (int(round(u * 16)), int(round(v * 16))), int(round(dis.radius * 16)),
                       tuple(map(float, rad)), -1, lineType=cv2.LINE_AA, shift=4)

    # -- truth ------------------------------------------------------------------------------
    def visibility(self, centre: np.ndarray, t: float) -> FrameTruth:
        """Fractions of the ball's outline arc and image area (1) visible at time t (s) with
        the ball's centre at ``centre`` (m, world): not covered by an occluder or an 'over'
        distractor, and inside the image."""
        cam, R = self.camera, self.scene.ball_radius
        oc = centre - cam.t
        D = float(np.linalg.norm(oc))
        axis = oc / D
        e1 = np.cross(axis, [0.0, 0.0, 1.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        rho = R * np.sqrt(1 - (R / D) ** 2)
        mid = cam.t + oc * (1 - (R / D) ** 2)
        ang = 2 * np.pi * np.arange(OUTLINE_POINTS) / OUTLINE_POINTS
        ring = mid + rho * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
        k = np.arange(AREA_POINTS) + 0.5
        rr, aa = rho * np.sqrt(k / AREA_POINTS), k * np.pi * (3 - np.sqrt(5))
        disc = mid + rr[:, None] * (np.cos(aa)[:, None] * e1 + np.sin(aa)[:, None] * e2)
        ball_px = cam.project(centre[None])[0]
        r_px = float(cam.sphere_image_radius(centre[None], R)[0])
        shapes = self.occluders_at(t, ball_px, r_px)
        out = []
        for pts in (ring, disc):
            px = cam.project(pts)
            ok = (px[:, 0] >= 0) & (px[:, 0] <= cam.width - 1) & (px[:, 1] >= 0) & (px[:, 1] <= cam.height - 1)
            for shape in shapes:
                ok &= shape.signed_distance(px)[0] > 0
            for dis in self.settings.distractors:
                if dis.layer == "over":
                    ok &= np.linalg.norm(px - np.asarray(dis.at), axis=1) > dis.radius
            out.append(float(ok.mean()))
        return FrameTruth(out[0], out[1])

    # -- a frame ----------------------------------------------------------------------------
    def render(self, ball_centres: np.ndarray, phi: float, times: np.ndarray,
               rng: np.random.Generator) -> np.ndarray:
        """One 8-bit BGR frame.

        ball_centres : (T,3) world positions of the ball centre (m) at the equally spaced
            sub-frame times ``times`` (T,) s over the exposure (T = 1: no motion blur).
        phi : tray tilt at the frame's time (rad).
        rng : draws the ball's sub-pixel samples, their sub-frame times and the sensor noise.
        """
        img = self._background.copy()
        plate = self._draw_tray(img, float(phi))
        self._draw_distractors(img, "under")
        centres = np.atleast_2d(np.asarray(ball_centres, float))
        mid = centres[len(centres) // 2]
        self._shadow(img, plate, mid, float(phi))
        self._draw_ball(img, centres, rng)
        if self.settings.occluders:
            k = np.linspace(0, len(centres) - 1, OCCLUDER_TIME_SAMPLES) if len(centres) > 1 else np.zeros(1)
            tk = np.interp(k, np.arange(len(times)), times)
            ck = np.array([np.interp(k, np.arange(len(centres)), centres[:, j]) for j in range(3)]).T
            px = self.camera.project(ck)
            rk = self.camera.sphere_image_radius(ck, self.scene.ball_radius)
            self._draw_occluders(img, tk, px, rk)
        self._draw_distractors(img, "over")
        return self.sensor.capture(img, rng)

    def render_board(self, texture: np.ndarray, extent: tuple[float, float, float, float],
                     world_from_board: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One 8-bit BGR frame of a flat printed board over the floor, lit by the lamp,
        sampled by jittered rays. texture : reflectance (0 ink .. 1 paper, rows along the
        board's y); extent : the board area (x0, y0, x1, y1) m it covers; world_from_board :
        the board's pose (4x4); rng : draws the rays' jitter and the sensor noise."""
        cam = self.camera
        img = self._background.copy()
        R, t = world_from_board[:3, :3], world_from_board[:3, 3]
        normal = R[:, 2]
        bx0, by0, bx1, by1 = extent
        corners = t + np.array([[bx0, by0, 0], [bx1, by0, 0], [bx1, by1, 0], [bx0, by1, 0]]) @ R.T
        px = cam.project(corners)
        if not np.all(np.isfinite(px)):
            return self.sensor.capture(img, rng)
        x0, y0 = np.clip(np.floor(px.min(axis=0)).astype(int) - 2, 0, [cam.width, cam.height])
        x1, y1 = np.clip(np.ceil(px.max(axis=0)).astype(int) + 3, 0, [cam.width, cam.height])
        if x1 <= x0 or y1 <= y0:
            return self.sensor.capture(img, rng)
        rr, cc = np.mgrid[y0:y1, x0:x1]
        rows, cols = rr.ravel(), cc.ravel()
        M, S = rows.size, min(self.settings.samples, BOARD_SAMPLES)
        dx, dy, dz = (c.astype(float) for c in self.lens.rays((rows, cols), _stratified_offsets(rng, M, S)))
        denom = dx * normal[0] + dy * normal[1] + dz * normal[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = ((t - cam.t) @ normal) / denom
        qx, qy, qz = (cam.t[j] + s * d - t[j] for j, d in enumerate((dx, dy, dz)))
        bx = qx * R[0, 0] + qy * R[1, 0] + qz * R[2, 0]
        by = qx * R[0, 1] + qy * R[1, 1] + qz * R[2, 1]
        on = (s > 0) & (bx >= bx0) & (bx < bx1) & (by >= by0) & (by < by1)
        th, tw = texture.shape
        # nearest texel of a texture much finer than a pixel (several texels per pixel)
        ti = np.clip(((by - by0) / (by1 - by0) * th).astype(np.intp), 0, th - 1)
        tj = np.clip(((bx - bx0) / (bx1 - bx0) * tw).astype(np.intp), 0, tw - 1)
        refl = np.where(on, texture[ti, tj], 0.0)
        facing = abs(float(normal @ self.light))
        irr = self.light_rgb * facing + self._ambient(abs(normal[2]))
        cover = on.mean(axis=1)
        paper = (on * (0.04 + 0.84 * refl)).mean(axis=1)       # paper reflects 88 %, ink 4 %
        img[rows, cols] = (img[rows, cols] * (1.0 - cover)[:, None]
                           + (paper[:, None] * irr[None, :]).astype(np.float32))
        return self.sensor.capture(img, rng)
