"""Bench suite 2: physical ranked scenarios, the suite's tuned files and the command that makes them."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from quadattitude.cli import main
from quadattitude.harness.bench import bench_configs
from quadattitude.harness.suites import SUITES, packaged_tuned, suite_by_id
from quadattitude.harness.tuned import load_tuned
from quadattitude.plant import SCENARIOS
from quadattitude.plant.scenario import defining_fields, fingerprint_of

SUITE2 = SUITES["quadattitude-bench/2"]
ENTRIES = ("lee", "lee-i", "pd", "pd-i", "px4", "predictor", "predictor-omega", "predictor-lag", "predictor-dob")


def test_suite_2_ranks_only_worlds_with_actuator_limits():
    assert SUITE2.controllers == ENTRIES and SUITE2.n_initial == 64
    assert SUITE2.scenarios == ("paper", "rotors", "realistic") and SUITE2.ranked_scenarios() == ("rotors", "realistic")
    assert suite_by_id("2") is SUITE2 and suite_by_id("2", quick=True).suite_id == "quadattitude-bench/2-quick"
    assert suite_by_id("1").controllers == ("lee", "pd", "predictor", "predictor-omega")  # suite 1 by its id
    custom = SUITE2.with_changes(scenarios=("saturated", "gusty"))
    assert custom.ranked_scenarios() == ("saturated",) and custom.suite_id == "quadattitude-bench/2+custom"
    with pytest.raises(ValueError, match="no such suite"):
        suite_by_id("3")


def _tuned(path: Path, scenario: dict, *, fingerprint: str | None = None, controller: str = "lee") -> Path:
    data = {
        "format": "quadattitude-tuned/1", "controller": controller, "scenario": scenario,
        "fingerprint": fingerprint_of(defining_fields(scenario)) if fingerprint is None else fingerprint,
        "suite": "quadattitude-bench/2",
        "delays": [{"delay_s": d, "options": {"k_R": 1.0, "k_Omega": 1.0}, "objective": 1.0, "converged": 1, "evaluations": 2}
                   for d in (0.1, 0.3)],
    }
    path.write_text(json.dumps(data))
    return path


def test_a_tuned_file_for_another_definition_of_the_world_is_refused_in_one_line(tmp_path, capsys):
    scenario = SCENARIOS["realistic"].as_dict()
    other = _tuned(tmp_path / "other.json", {**scenario, "gust_sigma_Nm": 0.03})
    out = tmp_path / "b"
    assert main(["bench", "--quick", "--tuned", str(other), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another definition of 'realistic'" in err[0] and fingerprint_of(defining_fields({**scenario, "gust_sigma_Nm": 0.03})) in err[0]
    assert not out.exists()
    # a fingerprint that is not its own record's: edited by hand
    forged = _tuned(tmp_path / "forged.json", scenario, fingerprint="0" * 16)
    with pytest.raises(ValueError, match="is damaged: its fingerprint"):
        load_tuned(str(forged))
    # the right one replaces the suite's own file for that entry and scenario
    mine = _tuned(tmp_path / "mine.json", scenario)
    sources = bench_configs(suite_by_id("2", quick=True), [str(mine)])["realistic"][1]
    assert sources["lee"] == f"tuned: {mine}"


@pytest.mark.slow
def test_tune_suite_tunes_every_entry_alike_and_resumes_to_the_same_files(tmp_path, capsys):
    out = tmp_path / "ts"
    argv = ["tune-suite", "--controllers", "lee,pd-i", "--budget", "2", "--initial", "random:2", "--jobs", "1", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    files = sorted(p.name for p in out.glob("*.json"))
    assert files == ["lee-realistic.json", "lee-rotors.json", "pd-i-realistic.json", "pd-i-rotors.json", "tune-suite.json"]
    record = json.loads((out / "tune-suite.json").read_text())
    assert record["plan"]["budget"] == 2 and set(record["runs"]) == {"lee-rotors", "pd-i-rotors", "lee-realistic", "pd-i-realistic"}
    for name in files[:-1]:
        data = load_tuned(str(out / name))
        scenario = SCENARIOS[data["scenario"]["name"]]
        assert data["suite"] == "quadattitude-bench/2" and data["fingerprint"] == scenario.fingerprint
        assert data["budget"] == 2 and data["n_initial"] == 2 and len(data["delays"]) == 6
        assert all(e["evaluations"] == 2 for e in data["delays"])
    assert "k_I" in load_tuned(str(out / "pd-i-rotors.json"))["delays"][0]["options"]
    first = {n: (out / n).read_bytes() for n in files[:-1]}
    # a run killed halfway: its tuned.json never written, its log cut short
    run = out / "runs" / "pd-i-realistic"
    (run / "tuned.json").unlink()
    (out / "pd-i-realistic.json").unlink()
    lines = (run / "evaluations.jsonl").read_bytes().split(b"\n")
    (run / "evaluations.jsonl").write_bytes(b"\n".join(lines[:5]) + b"\n" + lines[5][:7])
    rec = json.loads((out / "tune-suite.json").read_text())
    del rec["runs"]["pd-i-realistic"]
    (out / "tune-suite.json").write_text(json.dumps(rec))
    assert main([*argv, "--resume"]) == 0
    assert {n: (out / n).read_bytes() for n in files[:-1]} == first
    # without --resume the directory is refused; another plan in it is refused even with it
    assert main(argv) == 2
    assert "already holds a tune-suite run" in capsys.readouterr().err
    assert main([*argv[:4], "3", *argv[5:], "--resume"]) == 2
    assert "differs in budget" in capsys.readouterr().err
    # the budget per searched option: lee's two options get 2 x 1, pd-i's four 4 x 1, each start kept
    per = tmp_path / "per-option"
    assert main(["tune-suite", "--controllers", "lee,pd-i", "--budget-per-option", "1", "--initial", "random:2", "--jobs", "1",
                 "--quiet", "--out", str(per)]) == 0
    assert json.loads((per / "tune-suite.json").read_text())["plan"]["budget_per_option"] == 1
    assert load_tuned(str(per / "lee-rotors.json"))["budget"] == 2 and load_tuned(str(per / "pd-i-rotors.json"))["budget"] == 4
    with pytest.raises(SystemExit) as exc:
        main(["tune-suite", "--budget", "2", "--budget-per-option", "1", "--out", str(tmp_path / "both")])
    assert exc.value.code == 2 and "--budget-per-option: not allowed with argument --budget" in capsys.readouterr().err
    assert not (tmp_path / "both").exists()
    # and the suite takes the files
    sources = bench_configs(suite_by_id("2", quick=True), [str(out / n) for n in files[:-1]])
    assert sources["rotors"][1]["pd-i"].startswith("tuned: ") and sources["paper"][1]["pd-i"] == "defaults"


@pytest.mark.slow
def test_bench_suite_2_quick_ranks_the_physical_worlds(tmp_path, capsys):
    out = tmp_path / "b2"
    assert main(["bench", "--quick", "--out", str(out), "--jobs", "2"]) == 0
    text = capsys.readouterr().out
    card = json.loads((out / "scorecard.json").read_text())
    assert card["suite"]["suite_id"] == "quadattitude-bench/2-quick"
    assert len(card["cells"]) == 9 * 3 * 2 and all(c["n"] == 8 for c in card["cells"])
    assert card["worlds"]["paper"] == {"ranked": False, "authority_Nm": None}
    assert card["worlds"]["rotors"]["ranked"] and card["worlds"]["rotors"]["authority_Nm"] == pytest.approx(2.992, abs=1e-3)
    for s in card["summary"]:
        if s["scenario"] == "paper":
            assert s["rank"] is None
        else:
            assert s["rank"] >= 1 and s["peak_torque_max_Nm"] <= card["worlds"][s["scenario"]]["authority_Nm"] + 1e-9
    assert "| paper | - |" in text and "Not ranked" in text and "best entry" in text
    # the entries of the ranked scenarios run with the suite's tuned files, shipped in the package
    shipped = packaged_tuned(SUITES["quadattitude-bench/2-quick"])
    for s in card["summary"]:
        if s["scenario"] != "paper" and shipped:
            assert s["options_source"].startswith("tuned: bench-2/"), s
    # the cells' peak torque is the median and the largest of the CSV's
    rows = [r for r in __import__("csv").DictReader(open(out / "paper" / "results.csv")) if r["controller"] == "lee" and float(r["delay"]) == 0.1]
    cell = next(c for c in card["cells"] if (c["controller"], c["scenario"], c["delay_s"]) == ("lee", "paper", 0.1))
    peaks = sorted(float(r["peak_torque"]) for r in rows)
    assert cell["peak_torque_max_Nm"] == peaks[-1] and cell["peak_torque_median_Nm"] == pytest.approx(0.5 * (peaks[3] + peaks[4]))
    assert math.isfinite(cell["peak_torque_median_Nm"])


def test_the_suite_ships_its_tuned_files_every_entry_tuned_alike():
    from quadattitude.harness.tune_suite import SUITE_STARTS, suite_budget

    files = packaged_tuned(SUITE2)
    assert len(files) == len(ENTRIES) * 2  # every entry in rotors and realistic
    seen = set()
    for path in files:
        data = load_tuned(path)
        scenario = SCENARIOS[data["scenario"]["name"]]
        seen.add((data["controller"], scenario.name))
        assert data["suite"] == "quadattitude-bench/2" and data["fingerprint"] == scenario.fingerprint
        # the same budget per searched option (15: 30 evaluations for two, 60 for four), each delay's start kept
        budget = suite_budget(data["controller"])
        assert budget in (30, 45, 60) and data["budget"] == budget and data["keep_start"] is True
        assert data["n_initial"] == SUITE_STARTS and data["seed"] == 0
        assert [e["delay_s"] for e in data["delays"]] == pytest.approx(list(SUITE2.delays_s))
        assert all(e["evaluations"] == budget for e in data["delays"])
    assert seen == {(c, w) for c in ENTRIES for w in ("rotors", "realistic")}
    sources = bench_configs(SUITE2)
    assert all(v.startswith("tuned: bench-2/") for w in ("rotors", "realistic") for v in sources[w][1].values())
    assert set(sources["paper"][1].values()) == {"defaults"}  # the reproduction runs every entry with its defaults


def test_the_suite_files_step_aside_at_delays_they_were_not_tuned_for():
    custom = SUITE2.with_changes(delays_s=(0.12,))
    sources = bench_configs(custom)
    assert set(sources["rotors"][1].values()) == {"defaults"}  # the suite's files cover 0.05..0.3 s in steps of 0.05
    assert all(v.startswith("tuned: bench-2/") for v in bench_configs(SUITE2.with_changes(delays_s=(0.1,)))["rotors"][1].values())
