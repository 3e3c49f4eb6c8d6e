"""Tracking on hostile footage (:mod:`coretray_cli.vision.footage`): a lamp from the side,
vignetting, a Bayer sensor, 20 ms exposure, a distorted lens, distractors, a sleeve that
hides the ball and a hand that covers part of it. The renderer samples rays and shades with
models the tracker knows nothing of; the truth carries the visible fractions."""

import numpy as np
import pytest

from coretray_cli.config.base import parse_config
from coretray_cli.config.camera import load_camera
from coretray_cli.config.tilt_profile import TiltProfile, load_tilt_profile
from coretray_cli.vision.synth import run_synth
from coretray_cli.vision.track import FIT_KINDS, run_track

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def hostile(tmp_path_factory, tray_cfg, repo_root):
    """A 4.5 s hostile run: the sleeve hides the ball wholly about t = 2.2-2.5 s, the hand
    covers part of it about t = 3.5-3.7 s (9 rays per pixel to keep the test short)."""
    prof = load_tilt_profile(repo_root / "configs/tilt/hostile_end_to_end.yaml")
    data = prof.model_dump(mode="json")
    video = data["video"]
    video.update(duration=4.5, seed=5)
    foot = video["footage"]
    foot["samples"] = 9
    shift = {0: -1.4, 1: -3.9}                       # move the occluders' keys into the clip
    for i, occ in enumerate(foot["occluders"]):
        for key in occ["keys"]:
            key["t"] += shift[i]
    prof = parse_config(data, TiltProfile)
    cam = load_camera(repo_root / "configs/camera/webcam_hostile.yaml")
    out = run_synth(tray_cfg, cam, prof, tmp_path_factory.mktemp("hostile"))
    return out, prof, cam


def test_hostile_run_truth_has_occlusions(hostile):
    out, _, _ = hostile
    vis = out.truth.visible_fraction
    assert vis.min() == 0.0                          # the sleeve hides the ball wholly
    assert ((vis > 0.2) & (vis < 0.9)).sum() >= 5    # partly hidden frames
    assert np.all(out.truth.visible_area_fraction <= 1.0)


def _stats(res, truth):
    vis = truth.visible_fraction
    err = np.degrees(res.theta - truth.theta)
    f = res.found
    whole = f & (vis >= 0.999)
    pix = (res.pixel - truth.pixel)[whole]
    return err, f, vis, pix


def test_outline_tracker_meets_the_accuracy_on_hostile_footage(hostile, tray_cfg):
    """theta within 0.15 deg rms and 1 deg max; a frame found with less than 60 % of the
    outline truly visible (its measured share was above 0.6) not biased; the pixel centre unbiased to 0.05 px per axis under the side light (measured on the 12 s
    sample run: 0.09 deg rms, 0.3 deg max, (0.04, 0.02) px), and 99 % of the frames with
    >= 90 % of the outline visible found (100 % on the sample run and here). The lamp can
    leave 35-45 % of the arc too dark to measure; its unsharp rays count as seen, and such
    a frame must see more than the 0.6 floor (0.66 and more on the sample run; counted as
    unseen, 0.55-0.65)."""
    out, prof, cam = hostile
    res = run_track(out.video, cam, tray_cfg, out.hall, prof.video.time_offset)
    err, f, vis, pix = _stats(res, out.truth)
    assert np.sqrt(np.mean(err[f] ** 2)) <= 0.15
    assert np.abs(err[f]).max() <= 1.0
    assert f[vis >= 0.9].mean() >= 0.99
    assert res.visible_fraction[vis >= 0.9].min() >= 0.62
    # the rays with a fall too wide to locate are seen, not measured
    assert np.all(res.measured_fraction <= res.visible_fraction)
    assert (res.measured_fraction[f] < res.visible_fraction[f]).mean() > 0.1
    assert np.all(np.abs(err[f & (vis < 0.6)]) < 0.5)
    assert np.all(np.abs(pix.mean(axis=0)) < 0.05)
    # partly hidden frames are accurate, most with theta from the ball of known radius on its path
    part = f & (vis < 0.8)
    assert part.any() and np.mean(res.fit[part] == FIT_KINDS["path"]) >= 0.5
    assert np.abs(err[part]).max() < 0.5
    # where the sleeve hides most of the ball, the measured visible fraction says so
    assert np.all(res.visible_fraction[vis < 0.3] < 0.6) and not f[vis < 0.3].any()


def test_ball_found_again_within_one_frame_of_reappearing(hostile, tray_cfg):
    out, prof, cam = hostile
    res = run_track(out.video, cam, tray_cfg, out.hall, prof.video.time_offset)
    vis = out.truth.visible_fraction
    hidden = np.flatnonzero(vis < 0.6)
    back = hidden[-1] + 1                               # the first frame >= 60 % visible after it
    while back < len(vis) and vis[back] < 0.6:
        back += 1
    assert res.found[back + 1:back + 8].all() and (res.found[back] or res.found[back + 1])


def test_colour_contour_tracker_fails_the_same_footage(hostile, tray_cfg):
    """The tracker before the outline (the colour mask's contour, --centre contour) is biased
    towards the lamp by several tenths of a pixel (measured -0.45 px in u on the 12 s run)."""
    out, prof, cam = hostile
    res = run_track(out.video, cam, tray_cfg, out.hall, prof.video.time_offset, centre="contour")
    err, f, vis, pix = _stats(res, out.truth)
    assert abs(pix.mean(axis=0)[0]) > 0.25
    assert np.sqrt(np.mean(err[f] ** 2)) > 0.2
