"""`coretray report` on the command line: files, RMS numbers, skips and refusals."""

import numpy as np
import pytest
import yaml

from coretray_cli.cli import main
from coretray_cli.identify.ps import run_fit_ps
from coretray_cli.io.artifacts import write_artifact
from coretray_cli.report.build import build_report

from report_factories import assert_png, write_gait, write_sim, write_track


def _run(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out = capsys.readouterr()
    return (exc.value.code or 0), out.out, out.err


@pytest.mark.slow
def test_every_figure_from_every_input(sim_track, tmp_path, capsys):
    sim, track, expected_deg, _ = sim_track
    t = np.linspace(0.0, 21.0, 1051)
    e2e = write_sim(tmp_path / "e2e.h5", t, 1.2 * np.cos(2 * np.pi * t / 4.0), 0 * t)
    res = run_fit_ps(e2e)
    ps = write_artifact(tmp_path / "ps.h5", "fit-ps", res, inputs=[e2e], command="coretray fit-ps")
    gait = write_gait(tmp_path / "gait.h5")
    figs = tmp_path / "figs"
    code, out, err = _run(["report", "-o", str(figs), "--designs", str(sim), "--designs", str(e2e),
                           "--compare", str(sim), "--track", str(track), "--ps", str(ps),
                           "--ps-source", str(e2e), "--gait", str(gait), "--tl", "0.3",
                           "--steps", "2", "--max-rms-deg", "1.0"], capsys)
    assert code == 0, err
    names = ["fig3b_tray_designs.png", "fig3c_end_to_end_sim_vs_measured.png",
             "fig4a_ball_x_round_trips.png", "fig4b_ps_fit.png", "tl_sweep.png",
             "fig4c_gait_TL0.300.png", "fig4d_frames_TL0.300.png", "walker_TL0.300.gif"]
    for name in names:
        assert (figs / name).is_file() and str(figs / name) in out
        if name.endswith(".png"):
            assert_png(figs / name)
    summary = yaml.safe_load((figs / "report.yaml").read_text())
    assert summary["files"] == names and summary["skipped"] == []
    assert summary["rms_sim_vs_measured_deg"]["end_to_end"] == pytest.approx(expected_deg, abs=1e-6)
    assert f"{expected_deg:.3f} deg" in out


def test_missing_inputs_skip_their_figures(sim_track, tmp_path, capsys):
    sim, _, _, _ = sim_track
    res = build_report(tmp_path / "lib", designs=[sim])
    assert [p.name for p in res.files] == ["fig3b_tray_designs.png"]
    assert len(res.skipped) == 3 and res.rms_deg == {}
    code, out, err = _run(["report", "-o", str(tmp_path / "figs"), "--designs", str(sim)], capsys)
    assert code == 0, err
    assert "skipped Figs. 3c/3d" in out and "no --ps given" in out and "no --gait given" in out
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["fig3b_tray_designs.png",
                                                                     "report.yaml"]


def test_runs_are_named_by_their_kind(sim_track, tmp_path):
    sim, track, _, _ = sim_track
    t = np.linspace(0.0, 10.0, 51)
    rev_dir = tmp_path / "reversing" / "out"
    rev_dir.mkdir(parents=True)
    reversing = write_track(rev_dir / "track.h5", t, 0.1 * t + 0.02, 0 * t, kind="reversing")
    res = build_report(tmp_path / "figs", compares=[(sim, reversing), (sim, track)])
    # the reversing run is Fig. 3d even when given first; the other run takes 3c
    assert [p.name for p in res.files] == ["fig3d_reversing_sim_vs_measured.png",
                                           "fig3c_end_to_end_sim_vs_measured.png"]
    assert res.rms_deg["reversing"] == pytest.approx(0.0, abs=1e-12)


def test_refusals(sim_track, tmp_path, capsys):
    sim, track, expected_deg, _ = sim_track
    figs = str(tmp_path / "figs")
    code, _, err = _run(["report", "-o", figs, "--designs", str(track)], capsys)
    assert code == 2 and "track.h5: stage: this is a 'track' artifact; expected simulate-tray" in err
    assert "Traceback" not in err
    code, _, err = _run(["report", "-o", figs], capsys)
    assert code == 2 and "nothing to draw" in err
    code, _, err = _run(["report", "-o", figs, "--compare", str(sim)], capsys)
    assert code == 2 and "--track: 1 --compare but 0 --track" in err
    code, _, err = _run(["report", "-o", figs, "--gait", str(sim)], capsys)
    assert code == 2 and "expected solve-gait" in err
    # the RMS gate: the figures are written, then the run fails
    code, out, err = _run(["report", "-o", figs, "--compare", str(sim), "--track", str(track),
                           "--max-rms-deg", f"{expected_deg / 2:.6f}"], capsys)
    assert code == 1 and "RMS above" in err and "end_to_end" in err


@pytest.mark.slow
def test_gait_compare_and_the_elastic_answer_on_the_command_line(tmp_path, capsys):
    from report_factories import write_gait_run
    default = write_gait_run(tmp_path / "default.h5", K=2, tls=(0.3,), no_gait=(0.3,))
    paper = write_gait_run(tmp_path / "paper.h5", pelvis="level", step_time="free", tls=(0.2, 0.3))
    figs = tmp_path / "figs"
    code, out, err = _run(["report", "-o", str(figs), "--gait", str(default), "--gait-compare", str(paper),
                           "--tl", "0.3", "--steps", "2", "--fps", "10"], capsys)
    assert code == 0, err
    summary = yaml.safe_load((figs / "report.yaml").read_text())
    assert summary["files"] == ["tl_sweep.png", "fig4c_gait_TL0.300_elastic.png",
                                "fig4d_frames_TL0.300_elastic.png", "walker_TL0.300_elastic.gif"]
    assert any("elastic answer at TL = 0.3 m (ps_deviation_needed = 40 mm)" in n for n in summary["notes"])
    # a TL with only an elastic answer beside real gaits: the nearest gait, and the elastic one too
    mixed = write_gait_run(tmp_path / "mixed.h5", tls=(0.2, 0.3), no_gait=(0.3,))
    res = build_report(tmp_path / "mixed", gait=mixed, tl=0.3, n_steps=1, fps=10.0)
    assert [p.name for p in res.files] == ["tl_sweep.png", "fig4c_gait_TL0.200.png", "fig4d_frames_TL0.200.png",
                                           "walker_TL0.200.gif", "fig4c_gait_TL0.300_elastic.png",
                                           "fig4d_frames_TL0.300_elastic.png"]
    # refusals: a --gait-compare of another stage; --gait-compare alone draws nothing
    sim = write_sim(tmp_path / "sim.h5", [0.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    code, _, err = _run(["report", "-o", str(tmp_path / "bad"), "--gait", str(default),
                         "--gait-compare", str(sim)], capsys)
    assert code == 2 and "sim.h5: stage: this is a 'simulate-tray' artifact; expected solve-gait" in err
    assert "Traceback" not in err and not (tmp_path / "bad" / "tl_sweep.png").exists()
    code, _, err = _run(["report", "-o", str(tmp_path / "bad"), "--designs", str(sim),
                         "--gait-compare", str(paper)], capsys)
    assert code == 2 and "--gait-compare: draws beside --gait in the TL sweep: give --gait too" in err
    assert not (tmp_path / "bad").exists()
