"""The benchmark score card (estimators against hand computations) and ``quadattitude bench``."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from quadattitude import simulate
from quadattitude.cli import main
from quadattitude.harness.bench import SUITES, BenchSuite
from quadattitude.harness.scorecard import (
    cvar,
    horizon_rms_deg,
    score_card,
    score_cell,
    summarise,
)
from quadattitude.sim.initial import initial_conditions
from quadattitude.plant import SCENARIOS


def _row(i: int, *, converged: bool, settling: float | None = None, diverged: bool = False, rms: float = 1.0,
         end: float = 10.0, effort: float = 1.0, sat: float = 0.0, controller: str = "lee", delay: float = 0.1) -> dict[str, str]:
    return {
        "episode": str(i), "controller": controller, "scenario": "paper", "delay": repr(delay),
        "converged": "true" if converged else "false", "settling_time": "" if settling is None else repr(settling),
        "diverged": "true" if diverged else "false", "end_time": repr(end), "rms_angle_deg": repr(rms),
        "effort": repr(effort), "saturation_fraction": repr(sat), "success_angle_deg": "1.0", "success_rate": "0.01",
    }


def _table() -> list[dict[str, str]]:
    """Ten episodes: seven settled (1..7 s), one unsettled, two diverged (at 2.5 s and 5 s)."""
    rows = [_row(i, converged=True, settling=float(t), rms=4.0 + t, effort=float(t), sat=0.1 * (i % 2))
            for i, t in enumerate([3, 1, 7, 2, 5, 4, 6])]
    rows.append(_row(7, converged=False, rms=30.0, effort=8.0, sat=0.5))
    rows.append(_row(8, converged=False, diverged=True, rms=20.0, end=2.5, effort=100.0))
    rows.append(_row(9, converged=False, diverged=True, rms=40.0, end=5.0, effort=100.0))
    return rows


def test_cvar_is_the_mean_of_the_worst_half():
    assert cvar([1, 2, 3, 4], 0.5) == pytest.approx(3.5)
    # odd n: the median enters with half its mass
    assert cvar([1, 2, 3, 4, 5], 0.5) == pytest.approx((5 + 4 + 0.5 * 3) / 2.5)
    assert cvar([2.0], 0.5) == 2.0
    assert cvar([1, 2, 3], 0.0) == pytest.approx(2.0)  # alpha = 0: the mean


def test_diverged_episode_is_charged_the_largest_error_for_the_rest_of_the_horizon():
    row = _row(0, converged=False, diverged=True, rms=20.0, end=2.5)
    assert horizon_rms_deg(row, 10.0) == pytest.approx(math.sqrt((20.0**2 * 2.5 + 180.0**2 * 7.5) / 10.0))
    assert horizon_rms_deg(_row(1, converged=False, rms=30.0), 10.0) == 30.0


def test_score_cell_matches_a_hand_computation():
    cell = score_cell(_table(), horizon_s=10.0)
    assert (cell.n, cell.successes, cell.diverged, cell.success_rate) == (10, 7, 2, 0.7)
    # Wilson, z = 1.959964: centre (0.7 + z^2/20) / (1 + z^2/10), half z sqrt(0.021 + z^2/400) / (1 + z^2/10)
    assert cell.success_ci == pytest.approx((0.396778, 0.892209), abs=1e-6)
    # settling sorted: 1..7, inf, inf, inf -> median (5 + 6) / 2; j = 2: [x_(2), x_(9)],
    # coverage 1 - 2 P(B(10, 1/2) <= 1) = 1 - 22/1024 ([x_(3), x_(8)] has only 0.891)
    assert cell.settling_median_s == 5.5
    assert cell.settling_ci_s == (2.0, math.inf)
    assert cell.settling_ci_coverage == pytest.approx(1 - 22 / 1024)
    diverged = [math.sqrt(24400.0), math.sqrt(17000.0)]  # (20^2 2.5 + 180^2 7.5)/10, (40^2 5 + 180^2 5)/10
    rms = [5, 6, 7, 8, 9, 10, 11, 30, *diverged]
    assert cell.rms_mean_deg == pytest.approx(np.mean(rms))
    assert cell.rms_cvar50_deg == pytest.approx((diverged[0] + diverged[1] + 30 + 11 + 10) / 5)
    assert cell.effort_mean == pytest.approx((1 + 2 + 3 + 4 + 5 + 6 + 7 + 8) / 8)  # the two diverged left out
    assert cell.saturation_mean == pytest.approx((0.1 * 3 + 0.5) / 10)


def test_median_is_not_settled_when_half_do_not_settle():
    rows = [_row(i, converged=i < 4, settling=1.0 if i < 4 else None) for i in range(8)]
    cell = score_cell(rows, horizon_s=10.0)
    assert math.isinf(cell.settling_median_s)
    assert cell.settling_ci_s[0] == 1.0 and math.isinf(cell.settling_ci_s[1])


def test_summary_row_reliable_delay_and_ranking():
    def cells(name: str, rates: list[int]) -> list:
        out = []
        for d, k in zip((0.1, 0.2, 0.3), rates):
            rows = [_row(i, converged=i < k, settling=1.0 if i < k else None, controller=name, delay=d) for i in range(32)]
            out.append(score_cell(rows, 10.0))
        return out

    summary = {s.controller: s for s in summarise(cells("a", [32, 31, 20]) + cells("b", [30, 32, 32]) + cells("c", [32, 16, 32]))}
    assert summary["a"].reliable_up_to_s == 0.2  # 31/32 = 96.9 % >= 95 %
    assert summary["a"].mean_success == pytest.approx((32 + 31 + 20) / 96)
    assert summary["b"].reliable_up_to_s is None  # 30/32 = 93.8 % fails at the smallest delay
    assert summary["c"].reliable_up_to_s == 0.1  # success must hold at every delay up to it
    card = score_card(
        [r for name, rates in (("a", [32, 31, 20]), ("b", [30, 32, 32])) for d, k in zip((0.1, 0.2, 0.3), rates)
         for r in [_row(i, converged=i < k, settling=1.0 if i < k else None, controller=name, delay=d) for i in range(32)]],
        {"suite_id": "t", "n_initial": 32, "seed": 0, "horizon_s": 10.0},
    )
    assert [s.controller for s in card.ranked("paper")] == ["b", "a"]  # 97.9 % mean success beats 86.5 %
    assert summary["a"].rms_cvar50_mean_deg == pytest.approx(1.0)  # every row's RMS error is 1 deg
    json.dumps(card.as_dict(), allow_nan=False)  # inf and nan become null
    assert "| paper | 1 | b |" in card.markdown()


def test_suite_changes_are_marked_custom():
    quick = SUITES["quadattitude-bench/1-quick"]
    assert quick.with_changes(seed=None) == quick
    assert quick.with_changes(n_initial=8) == quick
    assert quick.with_changes(seed=3).suite_id == "quadattitude-bench/1-quick+custom"
    assert BenchSuite().n_episodes == 4 * 2 * 6 * 32


def _read(path: Path) -> list[dict[str, str]]:
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_bench_quick_runs_scores_and_resumes(tmp_path, capsys):
    """Suite 1 stays reproducible by its id."""
    out = tmp_path / "bench"
    assert main(["bench", "--suite", "1", "--quick", "--out", str(out), "--jobs", "2"]) == 0
    printed = capsys.readouterr().out
    assert "# Score card: quadattitude-bench/1-quick" in printed
    card = json.loads((out / "scorecard.json").read_text())
    assert card["suite"]["suite_id"] == "quadattitude-bench/1-quick"
    assert len(card["cells"]) == 4 * 2 * 3 and all(c["n"] == 8 for c in card["cells"])
    assert (out / "scorecard.png").stat().st_size > 10_000
    # the card counts what the CSV holds
    paper = _read(out / "paper" / "results.csv")
    cell = next(c for c in card["cells"] if (c["controller"], c["scenario"], c["delay_s"]) == ("predictor", "paper", 0.3))
    mine = [r for r in paper if r["controller"] == "predictor" and float(r["delay"]) == 0.3]
    assert cell["successes"] == sum(r["converged"] == "true" for r in mine) and len(mine) == 8
    # the paper's claim on the predictor holds from every random start at D = 0.3 s (within 10 s)
    assert cell["successes"] == 8
    # one physics path: a bench episode is simulate() from the same start
    ic_id, R0, w0 = initial_conditions("random", 8, 0)[0]
    first = next(r for r in mine if r["initial"] == ic_id)
    ep = simulate("predictor", 0.3, R0=R0, omega0=w0, horizon=10.0)
    assert float(first["settling_time"]) == pytest.approx(ep.metrics().settling_time, abs=1e-9)
    # a second run on the same --out is refused, and nothing changes
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert main(["bench", "--suite", "1", "--quick", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "already holds a bench run" in err[0] and "--resume" in err[0]
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    # a run killed halfway: drop the realistic sweep's last rows, resume, same card
    real = out / "realistic" / "results.csv"
    lines = real.read_text().splitlines(keepends=True)
    real.write_text("".join(lines[: 1 + len(lines) // 3]))
    assert main(["bench", "--suite", "1", "--quick", "--out", str(out), "--resume", "--quiet"]) == 0
    again = json.loads((out / "scorecard.json").read_text())
    assert again["cells"] == card["cells"]


def _tuned_file(path: Path, delays: list[float], options: dict) -> Path:
    data = {
        "format": "quadattitude-tuned/1", "controller": "lee", "scenario": SCENARIOS["paper"].as_dict(),
        "delays": [{"delay_s": d, "options": options, "objective": 1.0, "converged": 2, "evaluations": 4} for d in delays],
    }
    path.write_text(json.dumps(data))
    return path


def test_bench_tuned_gives_the_controller_its_options_in_its_scenario(tmp_path, capsys):
    tuned = _tuned_file(tmp_path / "tuned.json", [0.1], {"k_R": 1.0, "k_Omega": 1.0})
    out = tmp_path / "b"
    argv = ["bench", "--controllers", "lee", "--scenarios", "paper", "--delays", "0.1", "--initial", "random:2", "--out", str(out), "--quiet", "--jobs", "1"]
    assert main([*argv, "--tuned", str(tuned)]) == 0
    card = json.loads((out / "scorecard.json").read_text())
    assert card["suite"]["suite_id"] == "quadattitude-bench/2+custom"
    (cell,) = card["cells"]
    assert cell["options"] == {"k_R": 1.0, "k_Omega": 1.0} and cell["options_source"] == f"tuned: {tuned}"
    config = json.loads((out / "paper" / "config.json").read_text())
    assert config["config"]["tuned"]["lee"][0]["options"] == {"k_R": 1.0, "k_Omega": 1.0}
    # k_R = k_Omega = 1 has a linearised margin of 0.122 s > D: Lee settles from these starts
    assert cell["successes"] == 2
    capsys.readouterr()
    # a tuned file that does not cover a suite delay is refused before anything is written
    assert main([*argv[:-5], "--delays", "0.1,0.2", "--out", str(tmp_path / "c"), "--tuned", str(tuned)]) == 2
    err = capsys.readouterr().err.strip()
    assert "was not tuned at D = 0.2 s" in err and str(tuned) in err and not (tmp_path / "c").exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--initial", "paper"], "--initial paper"),
        (["--initial", "random:0"], "--initial"),
        (["--seed", "-1"], "--seed"),
        (["--controllers", "lee,lee"], "--controllers has repeated"),
        (["--controllers", "nope"], "nope"),
        (["--delays", "0.0005"], "--delays"),
        (["--resume"], "--resume needs --out"),
    ],
)
def test_bench_refuses_bad_input_in_one_line(tmp_path, capsys, args, needle):
    out = tmp_path / "x"
    argv = ["bench", *args] if "--resume" in args else ["bench", "--out", str(out), *args]
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's own refusals
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not out.exists()


SHIPPED = Path(__file__).resolve().parent.parent / "benchmarks" / "tuned"


@pytest.mark.parametrize("name", ["lee-paper", "pd-paper"])
def test_shipped_tuned_baselines_are_linearly_stable_at_their_delays(name):
    """The tuned gains README's score card uses, tuned with the robust objective (the true
    delay up to 1.1 D): each delay's gains have an analytic Lee margin (the same
    linearisation holds for pd: the gyroscopic term is second order) above 1.1 D."""
    from quadattitude import lee_delay_margin
    from quadattitude.harness.tuned import load_tuned

    data = load_tuned(str(SHIPPED / f"{name}.json"))
    assert [e["delay_s"] for e in data["delays"]] == pytest.approx([0.05, 0.1, 0.15, 0.2, 0.25, 0.3])
    for e in data["delays"]:
        margin = lee_delay_margin(e["options"]["k_R"], e["options"]["k_Omega"])
        assert margin.min() > 1.1 * e["delay_s"], (e["delay_s"], margin)
    assert data["stream"] == "tune" and data["robust"] == {"delay": 0.1, "inertia": 0.1, "conditions": [[1.0, 0.9], [1.0, 1.1], [1.1, 0.9], [1.1, 1.1]]}
    # and the standard suite accepts them
    from quadattitude.harness.bench import SUITES, bench_configs

    configs = bench_configs(SUITES["quadattitude-bench/1"], [str(SHIPPED / f"{name}.json")])
    assert configs["paper"][1][data["controller"]].startswith("tuned: ")


def test_the_shipped_tuned_files_together_configure_the_standard_suite():
    from quadattitude.harness.bench import SUITES, bench_configs

    files = sorted(str(p) for p in SHIPPED.glob("*.json"))
    assert len(files) == 8  # every entry of the suite in both its scenarios, with the same budget
    configs = bench_configs(SUITES["quadattitude-bench/1"], files)
    sources = {w: cfg[1] for w, cfg in configs.items()}
    assert all(v.startswith("tuned: ") for w in ("paper", "realistic") for v in sources[w].values())
    from quadattitude.harness.tuned import load_tuned

    assert {load_tuned(f)["budget"] for f in files} == {60} and {load_tuned(f)["n_initial"] for f in files} == {16}


def test_a_tuned_file_matches_its_world_by_what_defines_it(tmp_path):
    from quadattitude.harness.bench import SUITES, bench_configs

    data = json.loads((SHIPPED / "lee-realistic.json").read_text())
    data["scenario"]["band_reason"] = "reworded"  # prose: the scenario is the same
    same = tmp_path / "same.json"
    same.write_text(json.dumps(data))
    assert bench_configs(SUITES["quadattitude-bench/1"], [str(same)])["realistic"][1]["lee"] == f"tuned: {same}"
    data["scenario"]["gust_sigma_Nm"] = 0.03  # physics: another scenario
    other = tmp_path / "other.json"
    other.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="was tuned in a different 'realistic' scenario"):
        bench_configs(SUITES["quadattitude-bench/1"], [str(other)])
