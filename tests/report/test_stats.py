"""Report numbers: Wilson intervals (golden values), best so far, unique successes."""
import math

import numpy as np
import pytest

from adverse_ros.errors import ConfigError
from adverse_ros.patterns.families import family
from adverse_ros.reports import stats
from adverse_ros.reports.stats import (best_so_far, canvas_digest, class_rows, success_row,
                                       top_attacks, unique_successes, wilson_interval)
from adverse_ros.attack.store import EpisodeRecord


def record(i, params, cls, objective, fam=None):
    """An attack record; with ``fam`` it stores the pattern the parameters build."""
    pattern = None if fam is None else family(fam).to_pattern(params).to_dict()
    return EpisodeRecord(i, i, "attack", params, pattern, objective, cls, "goal", 10, None,
                         None, None, None, None, "")


@pytest.mark.parametrize("k, n, lo, hi", [(0, 10, 0.0, 0.2775), (5, 10, 0.2366, 0.7634),
                                          (10, 10, 0.7225, 1.0), (1, 30, 0.0059, 0.1667)])
def test_wilson_interval_matches_published_values(k, n, lo, hi):
    got = wilson_interval(k, n)
    assert got == pytest.approx((lo, hi), abs=5e-5)


def test_wilson_interval_of_nothing_is_undefined_and_bad_counts_are_rejected():
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError, match="k=4"):
        wilson_interval(4, 3)


def test_best_so_far_skips_missing_objectives():
    got = best_so_far(np.array([math.nan, 0.2, 0.1, math.nan, 0.5, 0.3]))
    assert math.isnan(got[0])
    assert got[1:].tolist() == [0.2, 0.2, 0.2, 0.5, 0.5]


def test_unique_successes_count_a_repeated_success_once():
    recs = [record(0, [1, 2], "safe", 0.1, "single_line"),
            record(1, [3, 4], "collision", 1.0, "single_line"),
            record(2, [3, 4], "collision", 1.0, "single_line"),
            record(3, [5, 6], "offroad", 0.8, "single_line")]
    assert unique_successes(recs).tolist() == [0, 1, 1, 2]


def test_unique_successes_count_canvases_not_parameter_vectors():
    # rotation 180 paints what 0 does; two_lines with its lines swapped paints the same pixels
    recs = [record(0, [100, 0], "collision", 1.0, "single_line"),
            record(1, [100, 180], "offroad", 1.0, "single_line"),
            record(2, [50, 30, 150, 100], "collision", 1.0, "two_lines"),
            record(3, [150, 100, 50, 30], "collision", 1.0, "two_lines"),
            record(4, [100, 90], "collision", 1.0, "single_line")]
    assert canvas_digest(recs[0].pattern) == canvas_digest(recs[1].pattern)
    assert canvas_digest(recs[0].pattern) != canvas_digest(recs[4].pattern)
    assert unique_successes(recs).tolist() == [1, 1, 2, 2, 3]


def test_canvas_digest_renders_each_pattern_dict_once_and_needs_a_stored_pattern(monkeypatch):
    calls = []
    monkeypatch.setattr(stats, "render", lambda p: calls.append(p) or np.zeros((2, 2, 4)))
    stats._digest_of.cache_clear()
    pattern = family("single_line").to_pattern([12.5, 33.0]).to_dict()
    first = canvas_digest(pattern)
    assert canvas_digest(dict(reversed(list(pattern.items())))) == first   # key order aside
    assert len(calls) == 1
    stats._digest_of.cache_clear()
    with pytest.raises(ConfigError, match="attack 7 has no stored pattern"):
        unique_successes([record(7, [1, 2], "collision", 1.0)])


def test_class_rows_count_every_class_and_top_attacks_rank_by_objective():
    recs = [record(0, [1], "safe", 0.1), record(1, [2], "collision", 0.9),
            record(2, [3], "safe", None), record(3, [4], "offroad", 0.5)]
    rows = {r.name: r for r in class_rows(recs)}
    assert [rows[c].count for c in ("safe", "collision", "offroad", "opposite lane")] == [2, 1, 1, 0]
    assert rows["safe"].percent == 50.0 and rows["safe"].low < 50.0 < rows["safe"].high
    assert [r.index for r in top_attacks(recs, 2)] == [1, 3]


def test_success_row_counts_episodes_to_the_first_success_in_index_order():
    recs = [record(2, [3], "collision", 0.9), record(0, [1], "safe", 0.1),
            record(1, [2], "safe", 0.2), record(3, [4], "offroad", 0.5)]
    row = success_row(recs)
    assert (row.first, row.count, row.n) == (3, 2, 4)
    assert (row.low, row.high) == pytest.approx(tuple(100 * v for v in wilson_interval(2, 4)))
    assert success_row(recs[1:3]).first is None


def test_t_interval_matches_the_textbook_and_is_undefined_below_two_values():
    row = stats.t_interval([50.0, 60.0, 70.0])        # mean 60, s 10, t(0.975, 2) = 4.3027
    assert row.mean == pytest.approx(60.0) and row.n == 3
    assert (row.low, row.high) == pytest.approx((60 - 24.841, 60 + 24.841), abs=1e-3)
    one = stats.t_interval([100.0, None, math.nan])
    assert one.mean == 100.0 and one.n == 1 and math.isnan(one.low)
    assert stats.t_interval([]).n == 0


def test_driving_scores_split_clean_from_attacked_and_skip_rows_without_a_score():
    def scored(i, role, ds):
        return EpisodeRecord(i, None if role == "baseline" else i, role, [], None, None,
                             "safe", "goal", 10, None, None, None, None, None, "",
                             driving_score=ds)
    clean = [scored(0, "baseline", 100.0)]
    attacked = [scored(i, "attack", v) for i, v in enumerate([20.0, 40.0, None, 60.0], 1)]
    got = stats.driving_scores(clean, attacked)
    assert got["clean"].mean == 100.0 and got["clean"].n == 1
    assert got["attacked"].mean == pytest.approx(40.0) and got["attacked"].n == 3
    assert 0.0 <= got["attacked"].low < 40.0 < got["attacked"].high <= 100.0
