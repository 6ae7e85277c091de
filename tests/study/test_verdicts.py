"""Run-level verdicts (study/verdicts.py) on cases small enough to reason about by hand, and
where they part from the old rule (Newcombe's interval over pooled episodes)."""
import math

import pytest

from adverse_ros.study.findings import MIN_SUCCESSES, difference, optimizer_ranking, settle
from adverse_ros.study.samplers import comparisons
from adverse_ros.study.verdicts import (ALPHA, MIN_RUNS, RESAMPLES, compare, decide, enough,
                                        enough_single, holm, verdict)
from adverse_ros.study.verdicts import settle as settle_tests


def old_rule_confirms(a, b):
    """The rule before: pooled counts, MIN_SUCCESSES, Newcombe's interval above 0."""
    (k1, n1), (k2, n2) = (tuple(map(sum, zip(*side))) for side in (a, b))
    return k1 + k2 >= MIN_SUCCESSES and difference(k1, n1, k2, n2)[1] > 0


def test_identical_runs_resampled_alone_give_a_zero_width_interval_at_the_pooled_difference():
    c = compare([(3, 10)] * 4, [(1, 10)] * 4, within=False)
    # every resample holds four copies of one run a side: always 30 % - 10 %
    assert (c.diff, c.lo, c.hi) == pytest.approx((20.0, 20.0, 20.0))
    assert c.p == pytest.approx(2 / (RESAMPLES + 1))        # none on the far side of 0, +1


def test_all_successes_in_one_run_give_a_wide_interval():
    a, b = [(10, 10), (0, 10), (0, 10)], [(0, 10)] * 3
    for within in (False, True):          # all-or-nothing runs: the binomial stage draws nothing
        c = compare(a, b, within=within)
        # A's pooled rate is j/3, j the picks of the full run ~ Bin(3, 1/3): 0 with
        # probability 8/27 (so the 2.5 % point is 0) and 1 with 1/27 > 2.5 % (the 97.5 % point)
        assert (c.diff, c.lo, c.hi) == pytest.approx((100 / 3, 0.0, 100.0))
        assert c.p == pytest.approx(2 * 8 / 27, abs=0.03)   # twice P(difference <= 0)
    assert verdict(a, b) == "inconclusive"                  # 10 successes, but in 1 run


def test_the_binomial_stage_keeps_alike_runs_from_looking_certain():
    a, b = [(3, 20)] * 3, [(1, 20)] * 3
    alone = compare(a, b, within=False)
    assert (alone.lo, alone.hi) == pytest.approx((10.0, 10.0))     # would confirm at once
    assert decide(alone, alone.p) == "confirmed"
    c = compare(a, b)
    assert c.lo <= 0 < c.hi and c.p > ALPHA
    assert difference(9, 60, 3, 60)[1] < 0          # pooled episodes cannot tell either
    assert verdict(a, b) == "inconclusive"


def test_the_bootstrap_is_deterministic():
    a, b = [(38, 100), (55, 100), (0, 100)], [(10, 100), (12, 100), (9, 100)]
    assert compare(a, b) == compare(a, b)
    assert compare(a, b, seed=1) != compare(a, b)
    assert compare(a + [(0, 0)], b) == compare(a, b)        # a run without episodes adds nothing
    empty = compare(a, [])
    assert math.isnan(empty.diff) and empty.tests == [] and not empty.comparable


def test_holm_on_the_textbook_example():
    # sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1: 0.02, 0.03, 0.06, then max(0.04, 0.06)
    adjusted = holm([0.01, 0.04, 0.03, 0.005])
    assert adjusted == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert [p < 0.05 for p in adjusted] == [True, False, False, True]
    assert holm([0.6, 0.7]) == [1.0, 1.0]                   # capped at 1, never decreasing
    got = holm([math.nan, 0.02, 0.01])                      # no test: not counted in m
    assert math.isnan(got[0]) and got[1:] == pytest.approx([0.02, 0.02])


def test_the_seed_rule():
    assert (MIN_SUCCESSES, MIN_RUNS) == (10, 3)
    assert enough([(8, 20), (1, 20), (1, 20)])
    assert not enough([(10, 20), (0, 20), (0, 20)])        # 10 successes, one run
    assert not enough([(5, 20), (5, 20), (0, 20)])         # two runs
    assert not enough([(4, 20), (4, 20), (1, 20)])         # 9 successes
    # a single rate: every run where fewer than MIN_RUNS exist
    assert enough_single([(12, 20)]) and enough_single([(6, 20), (6, 20)])
    assert not enough_single([(12, 20), (0, 20), (0, 20), (0, 20)])


def test_pooled_episodes_confirm_what_the_runs_do_not():
    # 12 successes, all in one of five runs
    a, b = [(12, 20)] + [(0, 20)] * 4, [(0, 20)] * 5
    assert old_rule_confirms(a, b)
    c = compare(a, b)
    # a resample misses the run with (4/5)^5 = 33 %: the interval reaches 0, p about 0.66
    assert c.lo == 0.0 and c.p == pytest.approx(2 * 0.8 ** 5, abs=0.03)
    assert not enough(c.a + c.b) and verdict(a, b) == "inconclusive"
    # the samplers study's case: successes in 6 runs together (the seed rule holds), but all
    # 5 of B's in one seed; pooling gives about +1.8 [+0.1, +3.7] points
    a, b = [(3, 100), (3, 100), (3, 100), (2, 100), (3, 100)], [(5, 100)] + [(0, 100)] * 4
    assert old_rule_confirms(a, b) and enough(a + b)
    c = compare(a, b)
    assert c.lo < 0 < c.hi and verdict(a, b) == "inconclusive"


def test_holm_over_the_family_can_withdraw_a_confirmation():
    a, b = [(4, 20), (3, 20), (2, 20), (5, 20), (1, 20)], [(1, 20), (0, 20), (1, 20), (0, 20),
                                                           (1, 20)]
    c = compare(a, b)
    assert 0.05 / 3 < c.p < 0.05 and c.lo > 0
    assert verdict(a, b) == "confirmed"                     # a family of one
    null = compare([(1, 20)] * 3, [(1, 20)] * 3)
    first, *_ = settle_tests([c, null, null])               # the same test among three
    assert first.family == 3 and first.p == pytest.approx(3 * c.p)
    assert first.verdict == "inconclusive"


def test_refuted_below_zero_and_below_the_papers_difference():
    hit, miss = [(7, 7), (7, 7), (6, 6)], [(1, 7), (1, 7), (0, 6)]
    assert verdict(miss, hit) == "refuted"
    a, b = [(2, 13), (2, 13), (2, 14)], [(2, 13), (2, 13), (1, 14)]
    c = compare(a, b, paper_diff=40.0)
    assert c.hi < 40 and len(c.tests) == 2                 # the paper's test joins the family
    (s,) = settle_tests([c])
    assert (s.verdict, s.family) == ("refuted", 2)
    assert verdict(a, b) == "inconclusive"


def _opt(optimizer, per_run, n=100, cell="right_turn"):
    """An optimizer_row's fields the verdicts read: distinct successes per run of n."""
    return {"cell": cell, "optimizer": optimizer, "cells": f"town_a/{cell}",
            "unique_k": sum(per_run), "unique_n": n * len(per_run), "run_unique": per_run,
            "run_n": [n] * len(per_run), "unique_final": " ".join(map(str, per_run)),
            "first_success": "-", "runs_left_out": 0}


def test_fig6_shows_each_seed_and_decides_on_the_runs():
    # Fig. 6 right turn: BO found 38, 55 and 0 distinct successes in its three seeds
    rows = [_opt("bo", [38, 55, 0]), _opt("random", [10, 12, 9]), _opt("grid", [9])]
    assert old_rule_confirms([(38, 100), (55, 100), (0, 100)], [(31, 300)])
    row = optimizer_ranking(rows)
    assert "bo 31.0 % [26.0, 36.4] (93/300), by seed 38+55+0" in row["ours"]
    assert "random 10.3 % [7.4, 14.3] (31/300), by seed 10+12+9" in row["ours"]
    assert row["verdict"] == "inconclusive"                 # BO - random reaches below 0
    assert "Holm over 2 tests" in row["ours"] and row["p_holm"].startswith("BO - random ")
    assert "in 6 of 7 runs (minimum 3)" in row["covers"]
    assert "_tests" not in row
    # decided again in a larger family, a row keeps its fields and loses no comparison
    deferred = optimizer_ranking(rows, alone=False)
    (again,) = settle([deferred])
    assert again == row


def test_the_samplers_pairs_are_one_family():
    # gradient above BO: 14 successes against 5, all 5 of BO's in one seed
    rows = [_opt("gradient", [3, 3, 3, 2, 3]), _opt("bo", [5, 0, 0, 0, 0]),
            _opt("random", [0, 0, 1, 0, 0])]
    pairs = {p["finding"]: p for p in comparisons(rows)}
    assert set(pairs) == {"bo beats random", "gradient beats random", "gradient beats bo"}
    assert pairs["gradient beats bo"]["verdict"] == "inconclusive"
    assert "by seed 5+0+0+0+0" in pairs["gradient beats bo"]["ours"]
    assert all("Holm over 3 tests" in p["ours"] for p in pairs.values())
    alone = compare([(3, 100)] * 3 + [(2, 100), (3, 100)], [(0, 100)] * 2 + [(1, 100)]
                    + [(0, 100)] * 2)
    assert decide(alone, alone.p) == "confirmed"            # on its own, against random
    assert pairs["gradient beats random"]["verdict"] == "confirmed"   # and in the family


def test_a_transfer_verdict_needs_successful_attacks_from_several_source_campaigns():
    from adverse_ros.study.findings import transfer_rate

    def rerun(source, ok=1):
        return {"from": "cil", "to": "rl", "source": source, "source_success": ok,
                "success": 0, "scenario": "right_turn", "town": "town_a", "region": "curve"}
    fooled = {"cil": 30, "rl": 12}
    # twelve picks of one BO run, three more campaigns re-run with nothing to transfer
    one = [rerun("s1")] * 12 + [rerun(s, 0) for s in ("s2", "s3", "s4")]
    row = transfer_rate(one, ("cil", "rl"), fooled)
    assert row["verdict"] == "inconclusive"
    assert "12 re-runs of successful attacks (minimum 10) from 1 of 4 source campaigns " \
           "(minimum 3)" in row["covers"]
    spread = [rerun(s) for s in ("s1", "s2", "s3") for _ in range(4)]
    assert transfer_rate(spread, ("cil", "rl"), fooled)["verdict"] == "refuted"


def test_per_run_counts_from_the_stores(tmp_path):
    from adverse_ros.attack.store import CampaignStore
    from adverse_ros.patterns.families import family
    from adverse_ros.study import Study, paper_plan
    from adverse_ros.study.results import collect

    meta = {"study": "paper", "scale": 1.0, "drivers": ["cil"], "sections": ["fig6"]}
    study = Study.open(tmp_path, paper_plan(1.0, ("cil",), ["fig6"]), meta)
    space = family("two_lines")
    for seed, hits in ((1, 2), (2, 0), (3, 1)):
        spec = study.by_name[f"fig6-cil-bo-s{seed}"]
        with CampaignStore(study.folder(spec) / "campaign.sqlite") as store:
            store.add_episode("baseline", infraction_class="safe", termination="goal", frames=9)
            for i in range(4):
                params = [10.0 + 5 * i, 30.0 + seed, 150.0, 100.0]      # a canvas each
                store.add_episode("attack", index=i, parameters=params, objective=float(i),
                                  pattern=space.to_pattern(params).to_dict(),
                                  infraction_class="collision" if i < hits else "safe",
                                  termination="goal", frames=9, succeeded=i < hits)
    t = collect(study)
    (bo,) = [r for r in t["fig6_summary"] if r["optimizer"] == "bo"]
    assert (bo["run_unique"], bo["run_n"], bo["run_successes"]) == ([2, 0, 1], [4] * 3,
                                                                     [2, 0, 1])
    (f,) = [r for r in t["findings"] if r["finding"] == "BO beats grid and random"]
    assert "bo 25.0 % [8.9, 53.2] (3/12), by seed 2+0+1" in f["ours"]
