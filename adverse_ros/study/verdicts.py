"""Verdicts with the run (one campaign: a seed, a weather, a cell) as the unit, not the episode.

A search's successes cluster within a run (BO that finds one weak spot repeats it), so the
episodes of a run are not independent draws and a pooled Newcombe or Wilson interval is too
narrow. Here a side of a comparison is its runs, each (successes, episodes):

- ``compare``: the pooled difference of two success rates (sum of successes over sum of
  episodes, per side) with a cluster bootstrap: the runs of each side resampled with
  replacement, RESAMPLES times from a fixed seed, the 95 % percentile interval, and a
  two-sided bootstrap p-value (twice the share of resampled differences on the far side of
  0, or of the paper's difference, with the usual +1 so that none is 0). By default each
  resampled run's successes are drawn again, binomially from its own rate (a two-stage
  bootstrap): resampling runs alone sees no spread among runs that happen to agree (3+3+3
  of 20 against 1+1+1 of 20 would give +10 points [+10, +10], where even pooled episodes
  give [-1, +21]). It counts a run's own noise twice, so it errs wide; runs of all or no
  successes draw nothing new, so there the two agree;
- ``holm``: Holm's step-down adjustment of the p-values of one study's family of tests;
- ``decide``: the verdict rule, in order:

  ``not comparable``  a side has no episodes, or neither side a success;
  ``inconclusive``    fewer than MIN_SUCCESSES successes on the two sides together, or
                      successes in fewer than MIN_RUNS distinct runs of the two sides
                      together (ten successes of one run may be one weak spot found ten
                      times);
  ``confirmed``       the run-level interval lies above 0 and the Holm-adjusted p of "no
                      difference" is below ALPHA;
  ``refuted``         the interval lies below 0 and that adjusted p is below ALPHA, or (where
                      the paper gives its difference) the interval lies below the paper's
                      difference and the Holm-adjusted p of "the paper's difference" is below
                      ALPHA;
  ``inconclusive``    otherwise.

A study's family is every test of its comparisons with episodes on both sides: "no
difference" for each, and "the paper's difference" where one is given. Limits: with one run
a side shows only its episodes' binomial spread (right for a grid walked whole, which no
seed changes), and with few runs the percentile interval may still be narrower than the
truth; MIN_RUNS guards the worst of it. ROS-free: numpy only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

# Fixed before the run: "confirmed" or "refuted" needs at least this many successes in the
# data the verdict rests on. Below 10 events a proportion's interval is not to be trusted
# (the usual n p >= 10 rule) and one episode moves a share by 10 points or more: fewer
# successes give "inconclusive", with the counts.
MIN_SUCCESSES = 10
# ... and successes in at least this many distinct runs: fewer cannot show how much the
# rate varies from run to run (Fig. 6 right turn: BO's three seeds found 38, 55 and 0).
MIN_RUNS = 3
ALPHA = 0.05
RESAMPLES = 10_000
SEED = 0

Runs = Sequence[tuple[int, int]]        # (successes, episodes) per run


def successes(runs: Runs) -> int:
    return sum(k for k, _ in runs)


def episodes(runs: Runs) -> int:
    return sum(n for _, n in runs)


def runs_with_success(runs: Runs) -> int:
    return sum(k > 0 for k, _ in runs)


def enough(runs: Runs, min_runs: int = MIN_RUNS) -> bool:
    """The seed rule over the runs a verdict rests on: at least MIN_SUCCESSES successes in
    all and successes in at least ``min_runs`` distinct runs."""
    return successes(runs) >= MIN_SUCCESSES and runs_with_success(runs) >= min_runs


def enough_single(runs: Runs) -> bool:
    """The seed rule for a single rate: as ``enough``, but where fewer than MIN_RUNS runs
    exist, successes in every one of them (a rate of one campaign keeps its old rule)."""
    return enough(runs, min(MIN_RUNS, sum(n > 0 for _, n in runs)))


@dataclass(frozen=True)
class Comparison:
    """"A beats B" over runs: the pooled difference and its run-level 95 % interval
    [percentage points], the bootstrap p of no difference and, where the paper gives its
    difference, of that one (NaN where not tested)."""

    a: tuple[tuple[int, int], ...]
    b: tuple[tuple[int, int], ...]
    diff: float
    lo: float
    hi: float
    p: float
    paper_diff: float | None = None
    p_paper: float = math.nan

    @property
    def comparable(self) -> bool:
        return bool(episodes(self.a) and episodes(self.b)
                    and successes(self.a) + successes(self.b))

    @property
    def tests(self) -> list[float]:
        """Its p-values in the family: no difference, then the paper's (where given)."""
        if math.isnan(self.p):
            return []
        return [self.p] + ([] if self.paper_diff is None else [self.p_paper])


def _kept(runs: Runs) -> tuple[tuple[int, int], ...]:
    # a run without episodes is no observation: dropped
    out = tuple((int(k), int(n)) for k, n in runs if n > 0)
    if any(not 0 <= k <= n for k, n in out):
        raise ValueError(f"successes must lie in [0, episodes]: {out}")
    return out


def _pooled(runs: tuple[tuple[int, int], ...], rng: np.random.Generator, resamples: int,
            within: bool) -> np.ndarray:
    """The pooled rate of ``resamples`` resamples of the runs, with replacement (within:
    each picked run's successes drawn again from its own rate)."""
    k, n = (np.array(x, np.int64) for x in zip(*runs))
    pick = rng.integers(0, len(runs), size=(resamples, len(runs)))
    got = rng.binomial(n[pick], (k / n)[pick]) if within else k[pick]
    return got.sum(axis=1) / n[pick].sum(axis=1)


def _p(d: np.ndarray, at: float) -> float:
    """Two-sided bootstrap p of "the difference is ``at``": twice the smaller share of
    resamples on either side (ties on both), +1 over +1 so that it is never 0."""
    far = min(int((d <= at).sum()), int((d >= at).sum()))
    return min(1.0, 2 * (far + 1) / (len(d) + 1))


def compare(a: Runs, b: Runs, paper_diff: float | None = None, within: bool = True,
            resamples: int = RESAMPLES, seed: int = SEED) -> Comparison:
    """The cluster bootstrap of "A beats B" (paper_diff: the paper's A - B [points], if
    known; within: the second, binomial stage, see above); NaNs where a side has no
    episodes. Deterministic: one fixed seed per call."""
    a, b = _kept(a), _kept(b)
    if not a or not b:
        return Comparison(a, b, math.nan, math.nan, math.nan, math.nan, paper_diff)
    rng = np.random.default_rng(seed)
    d = 100.0 * (_pooled(a, rng, resamples, within) - _pooled(b, rng, resamples, within))
    lo, hi = np.percentile(d, [2.5, 97.5])
    diff = 100.0 * (successes(a) / episodes(a) - successes(b) / episodes(b))
    return Comparison(a, b, diff, float(lo), float(hi), _p(d, 0.0), paper_diff,
                      math.nan if paper_diff is None else _p(d, paper_diff))


def holm(p: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given: the i-th smallest of m times
    (m - i + 1), made non-decreasing, at most 1. NaNs (no test) stay NaN and do not count
    in m."""
    idx = sorted((i for i, x in enumerate(p) if not math.isnan(x)), key=lambda i: p[i])
    out, top = [math.nan] * len(p), 0.0
    for rank, i in enumerate(idx):
        top = max(top, min(1.0, (len(idx) - rank) * p[i]))
        out[i] = top
    return out


def decide(c: Comparison, p_adj: float, p_paper_adj: float = math.nan,
           alpha: float = ALPHA) -> str:
    """The rule of the module's docstring, given the Holm-adjusted p-values of ``c``."""
    if not c.comparable:
        return "not comparable"
    if not enough(c.a + c.b):
        return "inconclusive"
    if c.lo > 0 and p_adj < alpha:
        return "confirmed"
    if c.hi < 0 and p_adj < alpha:
        return "refuted"
    if c.paper_diff is not None and c.hi < c.paper_diff and p_paper_adj < alpha:
        return "refuted"
    return "inconclusive"


@dataclass(frozen=True)
class Settled:
    """A comparison's verdict in its family, its adjusted p-values and the family's size."""

    verdict: str
    p: float
    p_paper: float
    family: int


def settle(comparisons: Sequence[Comparison]) -> list[Settled]:
    """Holm over every test of ``comparisons`` (one family), then each one's verdict."""
    flat = [p for c in comparisons for p in c.tests]
    adj, out, i = holm(flat), [], 0
    for c in comparisons:
        mine = adj[i:i + len(c.tests)] + [math.nan] * (2 - len(c.tests))
        i += len(c.tests)
        out.append(Settled(decide(c, mine[0], mine[1]), mine[0], mine[1], len(flat)))
    return out


def verdict(a: Runs, b: Runs, paper_diff: float | None = None) -> str:
    """The verdict of "A beats B" alone (a family of its own tests)."""
    return settle([compare(a, b, paper_diff)])[0].verdict
