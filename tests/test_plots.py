"""Figures: every plot function returns a Figure for tiny synthetic data, and with a path
writes a PNG at the dpi it always had; the analysis re-exports its plots lazily."""

import struct
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure

import quadattitude as qa
from quadattitude import analysis as an
from quadattitude import plots
from quadattitude.analysis import Bound, CriticalDelay, MarginTable, MonteCarloCell, MonteCarloResult, RobustnessCell, RobustnessMap

from quadattitude.plots._style import plt


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def trajectories():
    return {"lee": qa.simulate("lee", 0.0, 0.05), "predictor": qa.simulate("predictor", 0.0, 0.05)}


def png_size(path):
    """(width, height) in pixels from the PNG header; fails if it is not a PNG."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000
    return struct.unpack(">II", data[16:24])


def size_at(fig, dpi):
    w, h = fig.get_size_inches()
    return round(w * dpi), round(h * dpi)


def margin_table():
    def row(k_R, k_O, axis, d_star):
        delays = tuple(round(d_star + k * 1e-3, 6) for k in range(-5, 6))
        rates = tuple(100.0 * (d - d_star) for d in delays)
        return CriticalDelay(k_R, k_O, (0.082, 0.0845, 0.1377), axis, d_star, 18.0, d_star - 5e-4, (d_star - 1e-3, d_star),
                             1e-5, (1e-3, 2 * d_star), delays, rates, horizon_s=5.0)

    rows = (row(2.0, 1.5, 0, 0.0817), row(2.0, 1.5, 2, 0.1321), row(4.0, 2.0, 0, 0.0600))
    return MarginTable(rows, (0.082, 0.0845, 0.1377), 5.0, qa.CONTROL_DT)


def robustness_map(kind):
    lo, hi = (0.1, 10.0) if kind == "inertia_scale" else (0.0, 5.0)
    cells = (
        RobustnessCell("predictor", 0.05, True, Bound(0.3, 0.29), Bound(hi, None)),
        RobustnessCell("predictor", 0.1, True, Bound(lo, None), Bound(2.5, 2.6)),
        RobustnessCell("lee", 0.05, True, Bound(0.5, 0.49), Bound(1.5, 1.6)),
        RobustnessCell("lee", 0.1, False, None, None),
    )
    return RobustnessMap(kind, cells, (lo, hi), "test", 10.0, 2.0, 1.5, qa.CONTROL_DT)


def monte_carlo_result():
    times = (1.2, 1.4, 1.5, 1.9)
    cells = (
        MonteCarloCell("predictor", 0.05, 4, 4, 0, 1.0, (0.51, 1.0), times, 1.45, (1.2, 1.9), 0.875, (1.35, 1.6)),
        MonteCarloCell("predictor", 0.1, 4, 3, 0, 0.75, (0.3, 0.95), times[:3], 1.4, (1.2, 1.5), 0.75, (1.3, 1.45)),
        MonteCarloCell("lee", 0.05, 4, 0, 4, 0.0, (0.0, 0.49), (), None, None, None, None),
        MonteCarloCell("lee", 0.1, 4, 0, 4, 0.0, (0.0, 0.49), (), None, None, None, None),
    )
    return MonteCarloResult(cells, 4, 0, 5.0, 0.95, 2.0, 1.5, 1.0)


# one case per plot function: (call with an optional path, number of axes, dpi of the PNG)
CASES = {
    "trajectories": (lambda tr, path: plots.plot_trajectories(tr, path, title="t"), 3, 120),
    "one_trajectory": (lambda tr, path: plots.plot_trajectories({"lee": tr["lee"]}, path), 3, 120),
    # two panels and the colour bar
    "heatmaps": (lambda tr, path: plots.plot_settling_heatmaps(
        {"lee": np.array([[1.0, np.nan], [2.0, 3.0]]), "predictor": np.array([[0.5, 0.7], [np.nan, 1.2]])},
        [0.05, 0.1], ["0.5", "1"], path), 3, 130),
    "growth_rates": (lambda tr, path: plots.plot_growth_rates(margin_table(), path), 2, 120),
    "stability_region_one": (lambda tr, path: plots.plot_stability_region(robustness_map("inertia_scale"), path), 1, 120),
    "stability_region_two": (lambda tr, path: plots.plot_stability_region(
        [robustness_map("inertia_scale"), robustness_map("delay_mismatch")], path), 2, 120),
    "monte_carlo": (lambda tr, path: plots.plot_monte_carlo(monte_carlo_result(), path), 2, 120),
}


@pytest.mark.parametrize("case", list(CASES))
def test_plot_returns_a_figure_and_saves_only_when_asked(case, trajectories, tmp_path):
    draw, n_axes, dpi = CASES[case]
    fig = draw(trajectories, None)
    assert isinstance(fig, Figure) and len(fig.axes) == n_axes
    assert plt.fignum_exists(fig.number)  # not saved, so still open for the caller
    assert not list(tmp_path.iterdir())

    path = tmp_path / f"{case}.png"
    fig = draw(trajectories, path)
    assert isinstance(fig, Figure) and len(fig.axes) == n_axes
    assert png_size(path) == size_at(fig, dpi)
    assert not plt.fignum_exists(fig.number)  # saving closes it


def test_paper_figures(trajectories, tmp_path):
    figs = plots.plot_paper_figures(trajectories, delay=0.1)
    assert [len(f.axes) for f in figs] == [2, 1, 1] and all(isinstance(f, Figure) for f in figs)
    assert figs[0].get_suptitle() == "Fig. 1: attitude, D = 0.1 s"
    # the delay defaults to the trajectories' common one
    assert plots.plot_paper_figures(trajectories)[2].get_suptitle() == "Fig. 3: control input, D = 0 s"
    assert not list(tmp_path.iterdir())

    figs = plots.plot_paper_figures(trajectories, tmp_path, 0.1)  # the CLI's call
    names = ["fig1_attitude.png", "fig2_angular_velocity.png", "fig3_control_input.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == names
    for name, fig in zip(names, figs):
        assert png_size(tmp_path / name) == size_at(fig, 120)


def test_save_figure_writes_a_png_and_closes(tmp_path):
    fig, ax = plt.subplots(figsize=(2, 1))
    ax.plot([0, 1], [0, 1])
    path = plots.save_figure(fig, str(tmp_path / "f.png"))
    assert path == tmp_path / "f.png" and png_size(path) == (240, 120)
    assert not plt.fignum_exists(fig.number)
    plots.warm_up()


def test_the_figures_live_in_plots_alone():
    assert not hasattr(an, "plot_growth_rates")  # the analysis computes; quadattitude.plots draws
    assert {"plot_settling_heatmaps", "plot_trajectories", "plot_paper_figures", "plot_growth_rates", "save_figure", "warm_up"} <= set(plots.__all__)
    assert all(callable(getattr(plots, name)) for name in plots.__all__)


@pytest.mark.slow
def test_importing_the_analysis_does_not_load_matplotlib():
    code = (
        "import sys, quadattitude, quadattitude.analysis as an, quadattitude.plots.video as video, quadattitude.plots as plots\n"
        "assert an.margin_table and an.monte_carlo and an.lee_delay_margin and video.write_video\n"
        "assert 'matplotlib' not in sys.modules, 'matplotlib loaded'\n"
        "assert plots.plot_growth_rates and 'matplotlib' in sys.modules\n"
        "import matplotlib; assert matplotlib.get_backend().lower() == 'agg'\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


def test_a_curve_that_leaves_the_axes_is_marked_where_and_how_far():
    # Lee diverges at D = 0.1 s with the paper's gains; the axes follow the predictor
    trs = {name: qa.simulate(name, 0.1, 6.0) for name in ("lee", "predictor")}
    assert trs["lee"].diverged and not trs["predictor"].diverged
    figs = plots.plot_paper_figures(trs, delay=0.1)
    for fig, field in ((figs[1], "omega"), (figs[2], "torque_applied")):
        ax = fig.axes[0]
        lo, hi = ax.get_ylim()
        v = getattr(trs["lee"], field)
        k = int(np.flatnonzero(((v > hi) | (v < lo)).any(axis=1))[0])
        notes = [t.get_text() for t in ax.texts]
        assert notes == [f"lee: off scale from t = {trs['lee'].t[k]:.2f} s (largest magnitude {np.abs(v).max():.3g}"
                         f"{' rad/s' if field == 'omega' else ' N m'})"]
        markers = [line for line in ax.lines if line.get_marker() in ("^", "v")]
        assert len(markers) == 1 and markers[0].get_xdata()[0] == trs["lee"].t[k]
        # the predictor's curves stay inside: nothing marked for it
        assert np.all((trs["predictor"].__getattribute__(field) >= lo) & (trs["predictor"].__getattribute__(field) <= hi))
    plt.close("all")
