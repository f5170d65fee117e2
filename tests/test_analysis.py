"""Stability analysis: Lee's simulated critical delay against the analytic margin, the
batched bisection, robustness brackets re-run with simulate(), Monte Carlo intervals, CLI."""

import argparse
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import quadattitude as qa
from quadattitude import analysis as an
from quadattitude.so3 import exp_so3
from quadattitude.cli.margin import add_margin_parser, cmd_margin
from quadattitude.harness.grid import parse_gain_pair
from quadattitude.sim.initial import initial_conditions

#: Gain pairs whose analytic margins are all >= 57 ms: the 0.5 ms the zero-order hold adds
#: is then < 1 % of the margin, and the 2 % agreement is a statement about the envelope.
GAIN_PAIRS = [(2.0, 1.5), (4.0, 2.0), (8.0, 2.0)]
DT = qa.CONTROL_DT


@pytest.fixture(scope="module")
def table():
    """The margin table of every gain pair (9 bisections: the slow tests)."""
    return an.margin_table(GAIN_PAIRS)


@pytest.fixture(scope="module")
def table_one_pair():
    """The margin table of the first gain pair's three axes (the core tests' bisections)."""
    return an.margin_table(GAIN_PAIRS[:1])


def lee_step_growth_rate(delay, row):
    """Re-run one critical-delay episode with simulate() and judge it the same way."""
    phi = np.zeros(3)
    phi[row.axis] = math.radians(row.amplitude_deg)
    traj = qa.simulate("lee", delay, row.horizon_s, R0=exp_so3(phi), omega0=np.zeros(3), k_R=row.k_R, k_Omega=row.k_Omega)
    e_R = 0.5 * (traj.R - np.swapaxes(traj.R, -1, -2))
    signal = [e_R[:, 2, 1], e_R[:, 0, 2], e_R[:, 1, 0]][row.axis]
    if traj.diverged:
        signal = np.append(signal, np.inf)
    return an.envelope_growth_rate(signal, DT, 2 * math.pi / row.crossover_frequency_rad_s)


# ------------------------------------------------------------------ envelope estimator


@pytest.mark.parametrize("sigma", [-0.4, -0.05, 0.0, 0.05, 0.3])
def test_envelope_growth_rate_sees_the_oscillation_through_a_slow_decay(sigma):
    # an overdamped mode (rate -1.4/s, 10x the oscillation's amplitude) plus the pair at w_c:
    # the peaks of the raw signal would decay at first whatever sigma is
    t = np.arange(0, 6.0, DT)
    w = 18.34
    x = 0.087 * np.exp(-1.4 * t) + 0.0087 * np.exp(sigma * t) * np.cos(w * t + 0.3)
    rate = an.envelope_growth_rate(x, DT, 2 * math.pi / w)
    assert rate == pytest.approx(sigma, abs=0.01)


def test_envelope_growth_rate_infinite_ends():
    t = np.arange(0, 3.0, DT)
    assert an.envelope_growth_rate(np.exp(5 * t) * np.cos(20 * t) * 0.01, DT, 2 * math.pi / 20) == math.inf
    assert an.envelope_growth_rate(np.zeros_like(t), DT, 0.3) == -math.inf


# -------------------------------------------------------- critical delay vs analytic


@pytest.mark.slow
@pytest.mark.parametrize("k_R, k_Omega", GAIN_PAIRS)
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_simulated_critical_delay_within_2_percent_of_analytic_margin(table, k_R, k_Omega, axis):
    row = table.row(k_R, k_Omega, axis)
    analytic = qa.lee_delay_margin(k_R, k_Omega)[axis]
    assert row.analytic_delay_s == analytic
    assert row.critical_delay_s is not None, row.note
    assert abs(row.critical_delay_s - analytic) <= 0.02 * analytic
    assert abs(row.relative_difference) <= 0.02
    # and the offset is the zero-order hold's half period, within 0.1 ms
    assert row.critical_delay_s == pytest.approx(analytic - DT / 2, abs=1e-4)
    assert 0 < row.tolerance_s < 1e-4


def test_bisection_is_monotone_and_brackets_on_the_1ms_grid(table_one_pair):
    for row in table_one_pair.rows:
        d = np.array(row.delays_s)
        g = np.array(row.growth_rate_per_s)
        lo, hi = row.bracket_s
        assert hi - lo == pytest.approx(DT) and lo <= row.critical_delay_s <= hi
        assert np.all(np.diff(d) > 0)
        # every delay evaluated is judged stable below the bracket and unstable above it
        assert np.all(g[d <= lo + 1e-12] < 0) and np.all(g[d >= hi - 1e-12] >= 0)
        # near the margin (where the oscillation decides) the growth rate rises strictly with D
        near = (np.abs(d - row.critical_delay_s) <= 0.2 * row.critical_delay_s) & np.isfinite(g)
        assert near.sum() >= 8
        assert np.all(np.diff(g[near]) > 0)


@pytest.mark.slow
def test_critical_delay_is_reproducible_and_independent_of_the_batch(table):
    a = an.critical_delay(2.0, 1.5, axis="x")
    b = an.critical_delay(2.0, 1.5, axis=0)
    assert a == b
    assert a.critical_delay_s == table.row(2.0, 1.5, 0).critical_delay_s
    assert a.growth_rate_per_s == table.row(2.0, 1.5, 0).growth_rate_per_s


def test_critical_delay_bracket_reproduces_with_simulate(table_one_pair):
    row = table_one_pair.row(2.0, 1.5, "x")
    stable, unstable = row.bracket_s
    assert lee_step_growth_rate(stable, row) < 0 <= lee_step_growth_rate(unstable, row)
    # the same delays in the 1 deg settling sense: the slowly decaying one has not settled in 5 s
    assert not qa.simulate("lee", stable, 5.0, R0=exp_so3([math.radians(5), 0, 0]), omega0=np.zeros(3)).metrics().converged


def test_margin_table_markdown_and_json(table_one_pair):
    text = table_one_pair.markdown()
    assert text.count("\n") == 1 + 3
    assert "| 2 | 1.5 | x | 81.69 |" in text
    record = json.loads(json.dumps(table_one_pair.as_dict()))
    assert len(record["rows"]) == 3 and [r["axis_name"] for r in record["rows"]] == ["x", "y", "z"]


# --------------------------------------------------------------- robustness brackets


@pytest.fixture(scope="module")
def scale_map():
    return an.inertia_scale_map(["predictor", "lee"], [0.1], rel_tol=0.02)


@pytest.fixture(scope="module")
def mismatch_map():
    return an.delay_mismatch_map(["predictor"], [0.05])


def brackets(m):
    for cell in m.cells:
        for bound in (cell.lower, cell.upper):
            if bound is not None and bound.failing is not None:
                yield cell, bound


def converges(m, cell, value):
    kw = m.episode(cell.controller, cell.delay_s, value)
    return qa.simulate(kw.pop("controller"), kw.pop("delay"), kw.pop("horizon"), **kw).metrics().converged


@pytest.mark.slow
@pytest.mark.parametrize("which", ["scale_map", "mismatch_map"])
def test_robustness_bounds_bracket_a_converging_and_a_failing_episode(which, request):
    m = request.getfixturevalue(which)
    found = list(brackets(m))
    assert found, m.markdown()
    for cell, bound in found:
        assert converges(m, cell, bound.tolerated), (cell, bound)
        assert not converges(m, cell, bound.failing), (cell, bound)


@pytest.mark.slow
def test_inertia_scale_bounds(scale_map):
    cell = scale_map.cell("predictor", 0.1)
    assert cell.nominal_converged
    assert 0.1 <= cell.lower.tolerated < 1 < cell.upper.tolerated <= 10
    if cell.lower.failing is not None:
        assert cell.lower.failing < cell.lower.tolerated and cell.lower.tolerated / cell.lower.failing < 1.02 + 1e-3
    if cell.upper.failing is not None:
        assert cell.upper.failing > cell.upper.tolerated and cell.upper.failing / cell.upper.tolerated < 1.02 + 1e-3
    # Lee at D = 0.1 s, past its margin: no interval at all
    lee = scale_map.cell("lee", 0.1)
    assert not lee.nominal_converged and lee.lower is None and lee.upper is None
    assert "nominal episode does not converge" in scale_map.markdown()


def test_delay_mismatch_bounds_are_on_the_1ms_grid(mismatch_map):
    cell = mismatch_map.cell("predictor", 0.05)
    # D = 0.05 s is inside Lee's margin: D_hat = 0 (Lee) still converges, the lower bound is the range edge
    assert cell.lower.tolerated == 0.0 and cell.lower.at_range_edge
    up = cell.upper
    assert up.failing is not None and 1 < up.tolerated < up.failing
    assert round((up.failing - up.tolerated) * 0.05 / DT, 9) == 1.0


# ------------------------------------------------------------------------ Monte Carlo


def test_wilson_interval_known_values():
    assert an.wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert an.wilson_interval(8, 10) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert an.wilson_interval(20, 20)[1] == 1.0


def test_median_interval_order_statistics():
    lo, hi, cov = an.median_interval(np.arange(1.0, 21.0))
    assert (lo, hi) == (6.0, 15.0) and cov == pytest.approx(0.9586, abs=1e-4)
    lo, hi, cov = an.median_interval([3.0, 1.0, 2.0])
    assert (lo, hi) == (1.0, 3.0) and cov == pytest.approx(0.75)


@pytest.mark.slow
def test_monte_carlo_intervals_are_sane_and_reproducible():
    a = an.monte_carlo(["predictor", "lee"], [0.1], n_initial=6, seed=3)
    assert a == an.monte_carlo(["predictor", "lee"], [0.1], n_initial=6, seed=3)
    for c in a.cells:
        lo, hi = c.fraction_ci
        assert 0.0 <= lo <= c.fraction_converged <= hi <= 1.0
        assert c.n == 6 and len(c.settling_times_s) == c.n_converged
        if c.n_converged:
            q1, q3 = c.settling_quartiles_s
            assert c.settling_median_ci_s[0] <= c.settling_median_s <= c.settling_median_ci_s[1]
            assert q1 <= c.settling_median_s <= q3
    assert a.cell("predictor", 0.1).fraction_converged == 1.0
    assert a.cell("lee", 0.1).n_converged == 0 and a.cell("lee", 0.1).settling_median_s is None
    # a cell's episode is the sweep's random initial condition, re-run alone
    _, R0, w0 = initial_conditions("random", 6, 3)[2]
    m = qa.simulate("predictor", 0.1, 10.0, R0=R0, omega0=w0).metrics()
    assert m.settling_time == a.cell("predictor", 0.1).settling_times_s[2]


# ------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: an.critical_delay(-1.0, 1.5), "k_R"),
        (lambda: an.critical_delay(axis=3), "axis must be"),
        (lambda: an.critical_delay(amplitude_deg=45), "small angle"),
        (lambda: an.critical_delay(inertia=[0.1, 0.1, 0.5]), "triangle inequality"),
        (lambda: an.critical_delay(search_range_s=(0.0105, 0.2)), "whole multiple"),
        (lambda: an.margin_table([]), "empty"),
        (lambda: an.margin_table([(2, 1.5), (2, 1.5)]), "repeated"),
        (lambda: an.margin_table([(2,)]), "(k_R, k_Omega)"),
        (lambda: an.inertia_scale_map(scale_range=(2, 10)), "0 < low < 1 < high"),
        (lambda: an.inertia_scale_map(["nope"]), "unknown controller"),
        (lambda: an.delay_mismatch_map(["lee"]), "no model delay"),
        (lambda: an.delay_mismatch_map(delays_s=[0.0, 0.1]), "> 0 s"),
        (lambda: an.monte_carlo(n_initial=0), "n_initial"),
        (lambda: an.monte_carlo(delays_s=[0.1, 0.1]), "repeated"),
        (lambda: an.wilson_interval(5, 3), "successes"),
        (lambda: an.median_interval([]), "one or more"),
        (lambda: parse_gain_pair("2"), "k_R,k_Omega"),
        (lambda: parse_gain_pair("2,x"), "not a number"),
        (lambda: an.critical_delay(axis=True), "axis must be"),
    ],
)
def test_bad_input_raises_a_clear_value_error(call, message):
    with pytest.raises(ValueError, match=None) as info:
        call()
    assert message in str(info.value)


@pytest.mark.parametrize(
    "call, name, value",
    [
        (lambda: an.critical_delay(points_per_pass=0), "points_per_pass", "0"),
        (lambda: an.inertia_scale_map(points_per_pass=2.0), "points_per_pass", "2.0"),
        (lambda: an.monte_carlo(seed=1.5), "seed", "1.5"),
        (lambda: an.monte_carlo(horizon_s=-1.0), "horizon_s", "-1.0"),
        (lambda: an.wilson_interval(1, True), "n", "True"),
        (lambda: an.wilson_interval(1, 2, confidence=1.0), "confidence", "1.0"),
        (lambda: an.median_interval([1.0], confidence=float("nan")), "confidence", "nan"),
    ],
)
def test_scalar_checks_name_the_argument_and_the_value(call, name, value):
    # the wording is quadattitude._validate's; the message starts with the name, ends with the value
    with pytest.raises(ValueError) as info:
        call()
    text = str(info.value)
    assert text.startswith(f"{name} must be") and text.endswith(value), text


# -------------------------------------------------------------------------------- CLI


def margin_args(argv):
    parser = argparse.ArgumentParser(prog="quadattitude")
    sub = parser.add_subparsers(dest="command", required=True)
    add_margin_parser(sub)
    return parser.parse_args(["margin", *argv])


@pytest.mark.slow
def test_cmd_margin_json_files_and_small_robustness_run(tmp_path, capsys):
    out = tmp_path / "m"
    args = margin_args(["--json", "--quiet", "--out", str(out), "--robustness", "scale", "--controllers", "lee",
                        "--delays", "0.1", "--initial", "random:2"])
    assert cmd_margin(args) == 0
    record = json.loads(capsys.readouterr().out)
    assert [(r["k_R"], r["k_Omega"], r["axis_name"]) for r in record["margin_table"]["rows"]] == [(2.0, 1.5, a) for a in "xyz"]
    assert record["robustness"]["inertia_scale"]["cells"][0]["nominal_converged"] is False
    assert record["monte_carlo"]["cells"][0]["n"] == 2
    assert {p.name for p in out.iterdir()} == {"margin.md", "margin.json", "growth_rate.png", "stability_region.png", "monte_carlo.png"}
    assert "## Lee's delay margin" in (out / "margin.md").read_text()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--gains", "2"], "k_R,k_Omega"),
        (["--gains", "0,1"], "k_R"),
        (["--inertia", "0.1,0.1,0.5"], "triangle"),
        (["--inertia", "0.1,0.1"], "three principal moments"),
        (["--initial", "random:0"], "positive integer"),
        (["--robustness", "--delays", "0.0105"], "whole multiple"),
        (["--robustness", "mismatch", "--controllers", "lee"], "model delay"),
    ],
)
def test_cmd_margin_bad_input(tmp_path, argv, message):
    with pytest.raises(ValueError) as info:
        cmd_margin(margin_args([*argv, "--out", str(tmp_path / "x"), "--quiet"]))
    assert message in str(info.value)


def run(*args):
    return subprocess.run([sys.executable, "-m", "quadattitude.cli", *args], check=False, capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_margin_default_gains_subprocess(tmp_path):
    r = run("margin", "--json", "--quiet", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)["margin_table"]["rows"]
    assert [round(1e3 * x["critical_delay_s"], 1) for x in rows] == [81.2, 83.5, 131.6]
    bad = run("margin", "--gains", "2,-1", "--out", str(tmp_path))
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "k_Omega" in bad.stderr


@pytest.mark.slow
def test_margin_through_the_cli(tmp_path):
    r = run("margin", "--gains", "4,2", "--json", "--quiet", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)["margin_table"]["rows"]
    assert len(rows) == 6 and all(abs(x["relative_difference"]) < 0.02 for x in rows)
    bad = run("margin", "--gains", "1", "--out", str(tmp_path))
    assert bad.returncode == 2 and bad.stderr.startswith("quadattitude margin: error:") and bad.stderr.count("\n") == 1
