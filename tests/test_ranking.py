"""Common random numbers, disjoint tuning and evaluation streams, and the paired ranking of the card."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadattitude.harness.ranking import compare, min_discordant_pairs, rank_entries, sign_test_p, starts_to_separate
from quadattitude.sim.initial import initial_conditions
from quadattitude.plant.params import STREAM_TUNE, episode_seed


def test_sign_test_is_the_exact_binomial():
    assert sign_test_p(0, 0) == 1.0
    assert sign_test_p(5, 0) == pytest.approx(2 / 32)
    assert sign_test_p(8, 2) == pytest.approx(2 * (1 + 10 + 45) / 1024)
    assert sign_test_p(3, 3) == 1.0


def _episodes(success, rms):
    return {(0.1, f"random-{i}", f"0:{i}"): (bool(s), float(r)) for i, (s, r) in enumerate(zip(success, rms))}


def test_paired_ranking_of_a_constructed_table_gives_the_documented_ties():
    n = 40
    rng = np.random.default_rng(0)
    base = rng.uniform(1.0, 2.0, n)
    table = {
        "a": _episodes([1] * n, base),  # always settles, smallest error
        "b": _episodes([1] * n, base + 0.5),  # always settles, larger error on every start
        "b-twin": _episodes([1] * n, base + 0.5 + rng.normal(0, 0.01, n)),  # b up to noise: a tie with b
        "c": _episodes([1, 0] * (n // 2), base),  # settles half the time
    }
    ranking = rank_entries(table)
    assert ranking.ranks["a"] == 1 and not ranking.tied("a")
    assert ranking.ranks["b"] == ranking.ranks["b-twin"] == 2 and ranking.tied("b")  # no test separates them
    assert ranking.ranks["c"] == 4  # beaten on success by all three
    assert ("a", "b", "RMS error") in ranking.decided and ("a", "c", "success") in ranking.decided


def test_starts_to_separate_follows_the_paired_design_formula():
    # 12 discordant pairs of 200, 8 to 4: p_d = 0.06, delta = 0.02
    c = compare("x", "y", _episodes([1] * 8 + [0] * 4 + [1] * 188, [1] * 200), _episodes([0] * 8 + [1] * 4 + [1] * 188, [1] * 200))
    what, starts = starts_to_separate(c, n_delays=4)
    n = (1.959963984540054 * math.sqrt(0.06) + 0.8416212335729143 * math.sqrt(0.06 - 0.0004)) ** 2 / 0.0004
    assert what == "success" and starts == math.ceil(n / 4)
    assert starts_to_separate(compare("x", "y", _episodes([1] * 5, [1] * 5), _episodes([1] * 5, [1] * 5)), 1) == ("none", None)


def test_starts_to_separate_never_asks_for_fewer_pairs_than_the_exact_test_can_decide_on():
    assert min_discordant_pairs() == 6  # 2 / 2**6 = 0.031 <= 5 % < 2 / 2**5
    assert sign_test_p(6, 0) <= 0.05 < sign_test_p(5, 0)
    # every pair discordant and one-sided: the normal formula gives 1.96^2 = 3.84 -> 4 pairs,
    # on which the exact test cannot reject (p = 0.125); the floor asks for 6
    c = compare("x", "y", _episodes([1] * 10, [1] * 10), _episodes([0] * 10, [1] * 10))
    assert starts_to_separate(c, n_delays=1) == ("success", 6)
    assert starts_to_separate(c, n_delays=4) == ("success", 2)  # 6 pairs over 4 delays
    # 8 of 10 pairs discordant, one way: the formula's 6.83 pairs hold 5.5 discordant ones in
    # expectation; 6 / 0.8 = 7.5 -> 8
    c = compare("x", "y", _episodes([1] * 10, [1] * 10), _episodes([0] * 8 + [1] * 2, [1] * 10))
    assert (1.959963984540054 * math.sqrt(0.8) + 0.8416212335729143 * math.sqrt(0.8 - 0.64)) ** 2 / 0.64 < 7
    assert starts_to_separate(c, n_delays=1) == ("success", 8)
    # RMS error, every pair differing one way: 6 pairs, not the formula's 4
    c = compare("x", "y", _episodes([1] * 10, [1.0] * 10), _episodes([1] * 10, [2.0] * 10))
    assert starts_to_separate(c, n_delays=1) == ("RMS error", 6)


@settings(max_examples=25, deadline=None)
@given(st.integers(min_value=0, max_value=2**32 - 1))
def test_tune_and_evaluation_streams_are_disjoint_for_any_seed(seed):
    bench = {tuple(np.round(r.ravel(), 12)) for _, r, _ in initial_conditions("random", 64, seed)}
    tune = {tuple(np.round(r.ravel(), 12)) for _, r, _ in initial_conditions("random", 16, seed, STREAM_TUNE)}
    assert not bench & tune
    for i in range(4):
        a = np.random.default_rng(episode_seed(seed, i)).standard_normal(3)
        b = np.random.default_rng(episode_seed(seed, i, STREAM_TUNE)).standard_normal(3)
        assert not np.array_equal(a, b)


def test_every_entry_of_a_sweep_sees_the_same_starts_and_noise(tmp_path):
    from quadattitude.harness import SweepConfig, run_sweep

    config = SweepConfig(controllers=("lee", "pd", "predictor"), delays=(0.1, 0.2), inertia_scales=((1.0, 1.0, 1.0),),
                         initial="random", n_initial=3, horizon=0.5, scenarios=("realistic",))
    rows = run_sweep(config, tmp_path / "crn")
    by_start = {}
    for r in rows:
        by_start.setdefault((r["delay"], r["initial"]), set()).add(r["noise_seed"])
    assert len(by_start) == 6 and all(len(seeds) == 1 for seeds in by_start.values())
    assert {r["noise_seed"] for r in rows} == {"0:0", "0:1", "0:2"}
    # the recorded seed reproduces the row: the same start and noise, whatever the controller
    import quadattitude as qa
    from quadattitude.harness import episodes

    row = next(r for r in rows if r["controller"] == "pd" and r["initial"] == "random-2" and r["delay"] == "0.2")
    ep = next(e for e in episodes(config) if e.key == int(row["episode"]))
    scenario = config.scenarios_by_name()["realistic"]
    res = qa.run_batch([(qa.make_controller("pd", delay=0.2), [0])], 0.2, 0.5, ep.R0[None], ep.omega0[None], [scenario.plant_params()],
                       seeds=[episode_seed(0, int(row["noise_seed"].split(":")[1]))], success_band=(5.0, 0.11),
                       delay_process=scenario.delay_process, success_dwell_s=1.0)
    assert repr(res.metrics(0).rms_angle_deg) == row["rms_angle_deg"]
