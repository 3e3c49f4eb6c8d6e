"""Fig. 4c, Fig. 4d and the TL sweep from a solve-gait artifact."""

import h5py
import numpy as np
import pytest

from coretray_cli.errors import InputError
from coretray_cli.report.gait_figures import make_fig4c, make_fig4d, make_tl_sweep, sweep_table
from coretray_cli.report.walker import load_gait

from report_factories import assert_png, write_gait


@pytest.mark.slow
def test_gait_figures_are_written(tmp_path):
    g = write_gait(tmp_path / "gait.h5")
    gait = load_gait(g, 0.3)
    assert_png(make_fig4c(gait, tmp_path / "fig4c.png"), (7.0, 6.4))
    frames = assert_png(make_fig4d(gait, tmp_path / "fig4d.png"))
    assert frames.shape[1] == 900                 # 7.5 in at 120 dpi; height follows the walker
    assert_png(make_tl_sweep(g, tmp_path / "sweep.png"), (7.0, 5.4))
    # piecewise-constant inputs (one per interval) are drawn as steps
    gait.u = gait.u[:-1]
    assert_png(make_fig4c(gait, tmp_path / "fig4c_steps.png"), (7.0, 6.4))


def test_desired_pelvis_path_is_read_from_the_artifact(tmp_path):
    import h5py as _h5
    g = write_gait(tmp_path / "gait.h5", tls=(0.3,), infeasible=())
    coeffs = [0.05, 0.1, -0.1, 0.0, 0.0, 0.0]
    with _h5.File(g, "a") as h5:
        h5.attrs["ps_coefficients"] = coeffs
        h5.attrs["mount_offset"] = 0.2
    gait = load_gait(g, 0.3)
    s = gait.time / gait.t_f
    np.testing.assert_allclose(gait.d_t_des, 0.2 + 0.05 + 0.1 * s - 0.1 * s**2)
    assert_png(make_fig4c(gait, tmp_path / "fig4c.png"), (7.0, 6.4))


def test_sweep_table_is_sorted_by_tl_and_keeps_flags(tmp_path):
    g = write_gait(tmp_path / "gait.h5", tls=(0.3, 0.1, 0.4, 0.2), infeasible=(0.4,))
    tab = sweep_table(g)
    np.testing.assert_allclose(tab["TL"], [0.1, 0.2, 0.3, 0.4])
    assert tab["feasible"].tolist() == [True, True, True, False]
    # the factory marks the first-written gait (TL = 0.3) as failing the strike checks
    assert tab["strikes_valid"].tolist() == [True, True, False, False]
    np.testing.assert_allclose(tab["t_f"], 0.6 + 0.5 * tab["TL"])


def test_sweep_without_summary_is_refused(tmp_path):
    g = write_gait(tmp_path / "gait.h5")
    with h5py.File(g, "a") as h5:
        del h5["summary/min_FN"]
    with pytest.raises(InputError, match="gait.h5: summary/min_FN: required dataset is missing"):
        make_tl_sweep(g, tmp_path / "sweep.png")
    assert not (tmp_path / "sweep.png").exists()


@pytest.mark.parametrize("infeasible", [(0.4,), ()])
def test_tl_sweep_panels_fill_the_figure(tmp_path, infeasible):
    """With or without infeasible step lengths the four panels span the figure (a legend-only
    marker drawn on an axis transform once squeezed them into the corners)."""
    g = write_gait(tmp_path / "gait.h5", infeasible=infeasible)
    rgb = assert_png(make_tl_sweep(g, tmp_path / "sweep.png"), (7.0, 5.4))
    ink = (rgb < 245).any(axis=2)                                # lines, markers and the grid
    h, w = ink.shape
    for rows in (slice(int(0.25 * h), int(0.35 * h)), slice(int(0.6 * h), int(0.7 * h))):
        for cols in (slice(int(0.2 * w), int(0.45 * w)), slice(int(0.65 * w), int(0.9 * w))):
            assert ink[rows, cols].any(), (rows, cols)           # each panel reaches into its quarter
