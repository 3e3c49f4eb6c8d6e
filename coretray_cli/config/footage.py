"""Settings of footage as a real camera films it (``video.footage`` of a synth profile).

Opt-in: a profile without a ``footage`` section is rendered as before
(:mod:`coretray_cli.vision.render`); with one, :mod:`coretray_cli.vision.footage` renders
it: a lamp from one side and above, a rough ball with a glossy coat, soft shadows,
vignetting, a Bayer sensor, an sRGB tone curve, occluders and distractors. Noise (DN),
optical blur (px) and exposure (s) are the ``video`` section's own keys. Example::

    video:
      noise: 4.0                 # DN
      optical_blur: 0.7          # px
      exposure: 0.02             # s
      blur_samples: 9
      footage:
        light: {zenith_deg: 30, azimuth_deg: 160}
        vignetting: 0.22
        occluders:
          - {kind: sleeve, keys: [{t: 2.0, at: [4, -3]}, {t: 2.3, at: [0, 0]},
                                  {t: 2.6, at: [0, 0]}, {t: 2.9, at: [4, -3]}]}
        distractors:
          - {at: [120, 300], radius: 7, colour: yellow}

Colours are linear-light BGR reflectances or radiances in 0..1 (before the tone curve).
"""

from __future__ import annotations

from typing import Literal, Union

from pydantic import Field, model_validator

from coretray_cli.config.base import StrictModel

#: Named colours of distractors (linear BGR reflectance): things found near a tray.
NAMED_COLOURS = {
    "yellow": (0.02, 0.62, 0.80),     # a yellow cap
    "red": (0.03, 0.03, 0.65),        # red tape
    "green": (0.05, 0.40, 0.06),      # a green marker
    "skin": (0.26, 0.41, 0.75),       # a fingertip
    "blue": (0.60, 0.15, 0.03),       # a blue clip
    "white": (0.80, 0.80, 0.80),      # a paper label
}


class Light(StrictModel):
    """The lamp: direction towards it (deg from the world vertical, and azimuth about z
    from world +x towards +y), irradiance (1 = a white surface facing it reaches full
    scale), colour (BGR, 1) and angular radius (deg; softens shadows and the terminator)."""

    zenith_deg: float = Field(30.0, ge=0, lt=90)
    azimuth_deg: float = 160.0
    intensity: float = Field(1.05, gt=0, le=10)
    colour: tuple[float, float, float] = (0.86, 0.95, 1.0)
    angular_radius_deg: float = Field(2.5, ge=0, le=20)


class Ambient(StrictModel):
    """Diffuse light from the room: sky (from above) and ground (from below) irradiance (1,
    of the lamp's). The default, a lamp in a room lit otherwise by a seventh of it, leaves
    the ball's far limb dark enough for a colour mask to lose it."""

    sky: float = Field(0.15, ge=0, le=1)
    ground: float = Field(0.05, ge=0, le=1)


class BallSurface(StrictModel):
    """The ball's surface: albedo (linear BGR), Oren–Nayar roughness sigma (rad), and a
    glossy coat (GGX roughness alpha, Fresnel reflectance at normal incidence F0)."""

    albedo: tuple[float, float, float] = (0.012, 0.16, 0.85)
    roughness: float = Field(0.35, ge=0, le=1.5)
    gloss_roughness: float = Field(0.22, gt=0.01, le=1)
    f0: float = Field(0.05, ge=0, le=1)


class OccluderKey(StrictModel):
    """Where an occluder's tip is at hall time ``t`` (s): ``at`` in ball radii from the
    ball's image centre (``frame: ball``) or in px (``frame: image``)."""

    t: float
    at: tuple[float, float]


class Occluder(StrictModel):
    """Something between the camera and the tray: a dark sleeve (an arm with a hand at
    its end) or a bare hand, moving through keyframes (linear between them, absent
    outside them).

    width : the arm's width, in ball radii (frame: ball) or px (frame: image).
    direction_deg : where the arm comes from, as an image angle (deg, 0 = from the right,
        90 = from below).
    """

    kind: Literal["sleeve", "hand"]
    frame: Literal["ball", "image"] = "ball"
    keys: list[OccluderKey] = Field(min_length=2)
    width: float = Field(1.3, gt=0)
    direction_deg: float = -60.0

    @model_validator(mode="after")
    def _times(self) -> "Occluder":
        t = [k.t for k in self.keys]
        if any(b <= a for a, b in zip(t, t[1:])):
            raise ValueError("keys: times t must increase (s)")
        return self


class Distractor(StrictModel):
    """A small static object of another colour: a disc at ``at`` (px) of ``radius`` (px),
    under the ball (on the tray) or over it."""

    at: tuple[float, float]
    radius: float = Field(6.0, gt=0, le=100)
    colour: Union[Literal["yellow", "red", "green", "skin", "blue", "white"],
                  tuple[float, float, float]] = "yellow"
    layer: Literal["under", "over"] = "under"


class FootageSettings(StrictModel):
    """Hostile footage: lamp, room light, ball surface, lens and sensor, occluders, distractors.

    vignetting : relative fall-off v of the image brightness, x (1 - v r^2 / (W/2)^2) at
        r px from the image centre (1). samples : rays per pixel over the ball, jittered in
        position and exposure time (1). bayer : sample through an RGGB mosaic and
        demosaic. tone : the camera's tone curve. background_seed : texture of the floor.
    """

    light: Light = Light()
    ambient: Ambient = Ambient()
    ball: BallSurface = BallSurface()
    vignetting: float = Field(0.22, ge=0, lt=1)
    samples: int = Field(16, ge=1, le=64)
    bayer: bool = True
    tone: Literal["srgb", "linear"] = "srgb"
    occluders: list[Occluder] = Field(default_factory=list)
    distractors: list[Distractor] = Field(default_factory=list)
    background_seed: int = 11


def colour_of(value: Union[str, tuple[float, float, float]]) -> tuple[float, float, float]:
    """Linear BGR reflectance of ``value``, a named colour or a BGR triple."""
    return NAMED_COLOURS[value] if isinstance(value, str) else tuple(float(v) for v in value)
