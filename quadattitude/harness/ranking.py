"""The score card's ranking: paired comparisons on common random numbers, ties where the data cannot tell.

Every entry of a bench scenario runs from the same starts with the same noise streams (the
rows record them: ``initial`` and ``noise_seed``), so two entries are compared episode by
episode, over every (delay, start) pair both ran:

1. **success**: the exact two-sided sign test (McNemar's) on the discordant pairs, the
   episodes one entry settled and the other did not;
2. if success does not separate them, the **RMS attitude error** over the horizon (a
   diverged episode charged 180 deg after it stopped): the exact sign test on the pairs
   whose errors differ.

Each criterion's p-values are Holm-corrected over the scenario's pairs (those still undecided,
for the second), at a family-wise 5 %. An entry's rank is 1 + the number of entries that
beat it; entries no test separates share ranks and the card marks them tied ("2=").

For the top two by point estimate the card also says how many starts per cell would
separate them, from the observed paired effect, for a two-sided 5 % test with 80 % power:
``n = (z_a sqrt(p_d) + z_b sqrt(p_d - delta^2))^2 / delta^2`` discordant-pair design
(Connor 1987) for success, ``n = (z_a / 2 + z_b sqrt(p (1 - p)))^2 / (p - 1/2)^2`` over the
pairs that differ for the RMS error (``p`` the share one entry wins), divided by the delays.
Both are normal approximations, which can ask for fewer pairs than the exact test can ever
decide on: a two-sided sign test at 5 % needs at least 6 one-sided discordant pairs
(``2 / 2**6 = 0.031``; 5 give 0.0625), so the count is raised to give that many discordant
pairs in expectation (:func:`min_discordant_pairs`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

__all__ = ["Comparison", "Ranking", "sign_test_p", "compare", "rank_entries", "starts_to_separate", "min_discordant_pairs", "ALPHA"]

#: Family-wise error rate of the ranking's tests.
ALPHA: float = 0.05
_Z_ALPHA = 1.959963984540054  # two-sided 5 %
_Z_BETA = 0.8416212335729143  # 80 % power


def sign_test_p(wins: int, losses: int) -> float:
    """Exact two-sided sign-test p-value for ``wins`` against ``losses`` (ties dropped)."""
    n = wins + losses
    if n == 0:
        return 1.0
    k = min(wins, losses)
    tail = sum(math.comb(n, i) for i in range(k + 1))
    return min(1.0, 2.0 * tail / 2**n)


@dataclass(frozen=True)
class Comparison:
    """Entry ``a`` against entry ``b`` over their paired episodes."""

    a: str
    b: str
    pairs: int
    #: episodes a settled and b did not, and the reverse
    success_wins: int
    success_losses: int
    #: paired episodes where a's RMS error is smaller, and larger
    rms_wins: int
    rms_losses: int
    p_success: float
    p_rms: float


Episode = tuple[bool, float]  # (settled, horizon RMS error in deg)


def compare(a: str, b: str, ea: Mapping[tuple[object, ...], Episode], eb: Mapping[tuple[object, ...], Episode]) -> Comparison:
    """The paired counts and sign-test p-values of ``a`` against ``b`` (episodes by key)."""
    keys = sorted(set(ea) & set(eb), key=repr)
    sw = sum(ea[k][0] and not eb[k][0] for k in keys)
    sl = sum(eb[k][0] and not ea[k][0] for k in keys)
    rw = sum(ea[k][1] < eb[k][1] for k in keys)
    rl = sum(ea[k][1] > eb[k][1] for k in keys)
    return Comparison(a, b, len(keys), sw, sl, rw, rl, sign_test_p(sw, sl), sign_test_p(rw, rl))


def _holm(pvalues: Sequence[float], alpha: float = ALPHA) -> list[bool]:
    """Which hypotheses Holm's step-down procedure rejects at family-wise ``alpha``."""
    order = sorted(range(len(pvalues)), key=lambda i: pvalues[i])
    out = [False] * len(pvalues)
    for rank, i in enumerate(order):
        if pvalues[i] > alpha / (len(pvalues) - rank):
            break
        out[i] = True
    return out


@dataclass(frozen=True)
class Ranking:
    """The ranks of one scenario's entries (1 + how many beat it) and the comparisons."""

    ranks: dict[str, int]
    comparisons: list[Comparison]
    #: (winner, loser, criterion) for every pair a test separates
    decided: list[tuple[str, str, str]]

    def tied(self, name: str) -> bool:
        """Whether another entry shares ``name``'s rank."""
        return sum(r == self.ranks[name] for r in self.ranks.values()) > 1


def rank_entries(episodes: Mapping[str, Mapping[tuple[object, ...], Episode]], alpha: float = ALPHA) -> Ranking:
    """Rank the entries of one scenario from their episodes (``{entry: {key: (settled, rms)}}``)."""
    names = list(episodes)
    comps = [compare(a, b, episodes[a], episodes[b]) for i, a in enumerate(names) for b in names[i + 1 :]]
    by_success = _holm([c.p_success for c in comps], alpha)
    decided: list[tuple[str, str, str]] = []
    rest = []
    for c, sep in zip(comps, by_success):
        if sep and c.success_wins != c.success_losses:
            decided.append((c.a, c.b, "success") if c.success_wins > c.success_losses else (c.b, c.a, "success"))
        else:
            rest.append(c)
    for c, sep in zip(rest, _holm([c.p_rms for c in rest], alpha)):
        if sep and c.rms_wins != c.rms_losses:
            decided.append((c.a, c.b, "RMS error") if c.rms_wins > c.rms_losses else (c.b, c.a, "RMS error"))
    ranks = {n: 1 + sum(loser == n for _, loser, _ in decided) for n in names}
    return Ranking(ranks, comps, decided)


def min_discordant_pairs(alpha: float = ALPHA) -> int:
    """The fewest discordant pairs on which the exact two-sided sign test can reject at
    ``alpha`` (all of them one way): 6 at 5 %."""
    m = 1
    while sign_test_p(m, 0) > alpha:
        m += 1
    return m


def starts_to_separate(c: Comparison, n_delays: int) -> tuple[str, int | None]:
    """``(criterion, starts per cell)`` that would separate the two entries of ``c`` with
    80 % power at two-sided 5 %, from the effect observed, and never fewer than give the
    exact test :func:`min_discordant_pairs` discordant pairs in expectation; ``None`` when no
    difference was observed on either criterion."""
    n_delays = max(1, n_delays)
    floor = min_discordant_pairs()
    if c.pairs and c.success_wins != c.success_losses:
        p_d = (c.success_wins + c.success_losses) / c.pairs
        delta = abs(c.success_wins - c.success_losses) / c.pairs
        n = (_Z_ALPHA * math.sqrt(p_d) + _Z_BETA * math.sqrt(max(p_d - delta * delta, 0.0))) ** 2 / (delta * delta)
        return "success", math.ceil(max(n, floor / p_d) / n_delays)
    differ = c.rms_wins + c.rms_losses
    if differ and c.rms_wins != c.rms_losses:
        p = c.rms_wins / differ
        n = (_Z_ALPHA * 0.5 + _Z_BETA * math.sqrt(p * (1 - p))) ** 2 / (p - 0.5) ** 2
        return "RMS error", math.ceil(max(n, floor) * c.pairs / differ / n_delays)
    return "none", None
