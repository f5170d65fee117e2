"""quadattitude tune: CMA-ES over a controller's declared tunable options, per delay."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import quadattitude as qa
from quadattitude.harness import tune as tune_mod

pytest.importorskip("cma", reason="the tuner needs the optimiser extra: pip install 'quadattitude[tune]'")


@pytest.mark.slow
def test_tuned_lee_at_the_paper_delay_has_margin_and_converges(monkeypatch):
    seen = []
    evaluate = tune_mod.evaluate_candidates

    def recording(controller, cands, *args, **kw):
        seen.extend(cands)
        return evaluate(controller, cands, *args, **kw)

    monkeypatch.setattr(tune_mod, "evaluate_candidates", recording)
    result = tune_mod.tune("lee", [0.1], n_initial=3, budget=24, horizon_s=8.0, seed=0)
    gains = result.options_for(0.1)
    # the default gains' margin is 0.082 s < 0.1 s; the tuned ones clear the paper's delay
    assert qa.lee_delay_margin(gains["k_R"], gains["k_Omega"], qa.PAPER_INERTIA).min() > 0.1
    assert qa.simulate("lee", 0.1, **gains).metrics().converged
    # the defaults settle none of the 3 starts at 0.1 s, the centre of the box (log midpoints) does:
    # two probes outside the budget, and the search starts at the centre; the centre is the
    # first generation's first member (24 slots, 23 simulated: the probe's value is reused)
    assert seen[0] == {"k_R": 2.0, "k_Omega": 1.5} and seen[1] == pytest.approx({"k_R": math.sqrt(0.05 * 50), "k_Omega": 1.0})
    assert result.per_delay[0.1]["start"] == "centre of the search box"
    assert len(seen) == 2 + 23 and result.per_delay[0.1]["evaluations"] == 24
    spec = qa.controller_spec("lee")
    for cand in seen:  # never outside the declared search ranges
        for name, value in cand.items():
            lo, hi = spec.option(name).search
            assert lo <= value <= hi


def test_each_delay_starts_from_an_evaluated_incumbent_and_never_ends_worse(monkeypatch):
    calls = []
    evaluate = tune_mod.evaluate_candidates

    def recording(controller, cands, fixed, delay, *args, **kw):
        J, k = evaluate(controller, cands, fixed, delay, *args, **kw)
        calls.append((round(delay, 9), [dict(c) for c in cands], J))
        return J, k

    monkeypatch.setattr(tune_mod, "evaluate_candidates", recording)
    # a budget of 3 per delay on 2 starts of 2 s: CMA-ES's samples around a start are mostly worse than it
    result = tune_mod.tune("pd", [0.05, 0.1, 0.15], n_initial=2, budget=3, horizon_s=2.0, seed=3)
    by_delay = {}
    for d, cands, J in calls:
        for c, j in zip(cands, J):
            by_delay.setdefault(d, []).append((c, j))
    for prev, d in ((0.05, 0.1), (0.1, 0.15)):
        start, j_start = by_delay[d][0]  # the first candidate simulated at d: the previous delay's best
        assert start == pytest.approx(result.options_for(prev))
        assert result.per_delay[d]["objective"] <= j_start
        # the best is the smallest objective of everything evaluated at d
        assert result.per_delay[d]["objective"] == min(j for _, j in by_delay[d])
    # at the first delay the probe (the defaults, which settle here) is a candidate as well
    assert by_delay[0.05][0][0] == {"k_R": 2.0, "k_Omega": 1.5}
    assert result.per_delay[0.05]["objective"] == min(j for _, j in by_delay[0.05])
    assert all(e["evaluations"] == 3 for e in result.per_delay.values())


@pytest.mark.slow
def test_objective_and_reproducibility():
    assert tune_mod.objective([1.0, None, 3.0], horizon_s=10.0, penalty_s=10.0) == pytest.approx((1 + 20 + 3) / 3)
    # graded: an unsettled episode costs horizon + penalty x RMS / 180 deg, never less than the horizon
    assert tune_mod.objective([1.0, None, None], 10.0, 10.0, [0.5, 90.0, 180.0]) == pytest.approx((1 + 15 + 20) / 3)
    assert tune_mod.objective([None], 10.0, 10.0, [0.0]) == 10.0
    a = tune_mod.tune("pd", [0.05, 0.1], n_initial=2, budget=6, horizon_s=3.0, seed=5).as_dict()
    b = tune_mod.tune("pd", [0.05, 0.1], n_initial=2, budget=6, horizon_s=3.0, seed=5).as_dict()
    assert a == b and [d["delay_s"] for d in a["delays"]] == [0.05, 0.1]
    with pytest.raises(ValueError, match="has no tunable options"):
        tune_mod.tune("pd", [0.1], fixed_options={"k_R": 1.0, "k_Omega": 1.0}, budget=1)


@pytest.mark.slow
def test_tune_cli_writes_tuned_json_that_episode_reads(tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "quadattitude.cli", *args], cwd=tmp_path, capture_output=True, text=True, timeout=600)

    done = cli("tune", "--controller", "predictor", "--delays", "0.1", "--initial", "random:2", "--budget", "4",
               "--horizon", "3", "--out", "t", "--quiet")
    assert done.returncode == 0, done.stderr
    data = json.loads((tmp_path / "t" / "tuned.json").read_text())
    assert data["format"] == tune_mod.TUNED_FORMAT and data["controller"] == "predictor" and data["scenario"]["name"] == "paper"
    opts = data["delays"][0]["options"]
    ep = cli("episode", "--controller", "predictor", "--delay", "0.1", "--tuned", "t/tuned.json", "--json", "--no-plot", "--horizon", "3")
    assert ep.returncode == 0, ep.stderr
    alone = qa.simulate("predictor", 0.1, 3.0, **opts).metrics()
    assert json.loads(ep.stdout)["final_rate"] == alone.final_rate
    again = cli("tune", "--controller", "predictor", "--delays", "0.1", "--initial", "random:2", "--budget", "4", "--horizon", "3", "--out", "t")
    assert again.returncode == 2 and "tuned.json" in again.stderr and "already exist" in again.stderr and "--force" in again.stderr
    wrong = cli("episode", "--controller", "predictor", "--delay", "0.2", "--tuned", "t/tuned.json", "--no-plot")
    assert wrong.returncode == 2 and "delay 0.2 s was not tuned" in wrong.stderr and len(wrong.stderr.splitlines()) == 1


def test_sweep_runs_the_tuned_options_of_each_delay(tmp_path):
    from quadattitude.harness import SweepConfig, run_sweep

    per_delay = ((0.05, {"k_R": 1.0, "k_Omega": 1.0}), (0.1, {"k_R": 0.8, "k_Omega": 0.5}))  # as tuned.json gives them
    config = SweepConfig(controllers=("pd", "lee"), delays=(0.05, 0.1), inertia_scales=((1.0, 1.0, 1.0), (1.2, 1.2, 1.2)),
                         horizon=3.0, tuned=(("pd", per_delay),))
    rows = run_sweep(config, tmp_path / "s", jobs=1)
    assert len(rows) == 8
    for r in rows:  # each row is its episode run alone with that delay's options
        d, scale = float(r["delay"]), float(r["inertia_scale"])
        opts = dict(per_delay)[d] if r["controller"] == "pd" else {}
        alone = qa.simulate(r["controller"], d, 3.0, inertia=scale * qa.PAPER_INERTIA, **opts).metrics()
        assert repr(alone.final_rate) == r["final_rate"], r
    with pytest.raises(ValueError, match="not tuned at D = 0.2 s"):
        SweepConfig(controllers=("pd",), delays=(0.2,), tuned=(("pd", per_delay),)).validate()


@pytest.mark.slow
def test_tune_resume_after_a_kill_ends_at_the_uninterrupted_result(tmp_path):
    import json
    import shutil
    import subprocess
    import sys

    def tune(*extra, out):
        return subprocess.run([sys.executable, "-m", "quadattitude.cli", "tune", "--controller", "lee", "--delays", "0.1,0.15",
                               "--initial", "random:2", "--budget", "8", "--horizon", "2", "--jobs", "1", "--quiet", "--out", str(out), *extra],
                              capture_output=True, text=True, timeout=300)

    whole = tmp_path / "whole"
    assert tune(out=whole).returncode == 0
    lines = (whole / "evaluations.jsonl").read_text().splitlines(keepends=True)
    # the header, the two start probes (the defaults settle none of the 2 starts at 0.1 s), then every
    # evaluation: 8 per delay, less the first delay's start, which is the centre probe's value
    assert len(lines) == 1 + 2 + 15 and all(json.loads(x).get("probe") for x in lines[1:3])
    killed = tmp_path / "killed"
    killed.mkdir()
    # a kill during the first delay's search: the probes and four evaluations kept, a fifth torn
    (killed / "evaluations.jsonl").write_text("".join(lines[:7]) + lines[7][:25])
    res = tune("--resume", out=killed)
    assert res.returncode == 0, res.stderr
    assert json.loads((killed / "tuned.json").read_text()) == json.loads((whole / "tuned.json").read_text())
    assert (killed / "evaluations.jsonl").read_text() == "".join(lines)  # the torn line was replaced, nothing doubled
    # a resume with other options is refused in one line, and a second fresh run needs --force
    other = tune("--resume", "--seed", "1", out=killed)
    assert other.returncode == 2 and "the log of another tune run (it differs in seed)" in other.stderr
    again = tune(out=whole)
    assert again.returncode == 2 and "already exist(s); use --force" in again.stderr
    shutil.rmtree(killed)


def test_a_log_written_under_another_cma_version_is_refused_on_resume(tmp_path, monkeypatch):
    # a replay matches logged candidates by value; another CMA-ES version draws others from the
    # same seed, so resuming its log would silently re-tune from scratch beside dead lines
    from quadattitude.harness import tune_log

    header = {"controller": "lee", "seed": 0}
    path = tmp_path / "evaluations.jsonl"
    log = tune_log.EvaluationLog.open(path, header, resume=False)
    log.append([{"delay_s": 0.1, "x": [0.0, 0.0], "objective": 1.0, "converged": 2}])
    recorded = json.loads(path.read_text().splitlines()[0])["header"]["cma"]
    assert recorded is not None and recorded == tune_log._cma_version()
    assert tune_log.EvaluationLog.open(path, header, resume=True).known() == {(0.1, (0.0, 0.0)): (1.0, 2)}
    before = path.read_bytes()
    monkeypatch.setattr(tune_log, "_cma_version", lambda: "0.0.1")
    with pytest.raises(ValueError, match=r"the log of another tune run \(it differs in cma\)"):
        tune_log.EvaluationLog.open(path, header, resume=True)
    assert path.read_bytes() == before
