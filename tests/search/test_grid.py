"""Grid search: exact Cartesian product in order, exhaustion, periodic dimensions, shuffled
order for a budget smaller than the grid."""
import hashlib
import itertools
from collections import defaultdict

import numpy as np
import pytest

from adverse_ros.attack.config import AttackConfig
from adverse_ros.errors import ConfigError
from adverse_ros.patterns.families import family
from adverse_ros.patterns.canvas import render
from adverse_ros.search import STRATEGIES, GridSearch, SearchExhausted, make_strategy


def test_enumerates_product_first_dimension_slowest():
    b = np.array([[0.0, 200.0], [0.0, 180.0], [-1.0, 1.0]])
    g = make_strategy("grid", b, resolution=[3, 2, 1])
    assert g.size == 6 and g.remaining == 6 and g.resolution == (3, 2, 1)
    expected = np.array(list(itertools.product([0.0, 100.0, 200.0], [0.0, 180.0], [0.0])))
    got = []
    while g.remaining:
        x = g.ask(4)
        got.append(x)
        g.tell(x, np.zeros(len(x)))
    np.testing.assert_array_equal(np.concatenate(got), expected)
    assert [len(x) for x in got] == [4, 2]  # the last ask returns the rows left
    with pytest.raises(SearchExhausted):
        g.ask()
    assert issubclass(SearchExhausted, ConfigError)


def test_int_resolution_and_midpoint():
    g = GridSearch(np.array([[0.0, 10.0], [2.0, 4.0]]), resolution=1)
    np.testing.assert_array_equal(g.ask(5), [[5.0, 3.0]])
    g5 = GridSearch(np.array([[0.0, 1.0]]))  # default resolution 5
    np.testing.assert_allclose(g5.ask(10)[:, 0], [0, 0.25, 0.5, 0.75, 1.0])
    assert g5.point(4)[0] == 1.0
    with pytest.raises(ConfigError, match="index"):
        g5.point(5)


@pytest.mark.parametrize("res", [0, -2, [3], [3, 0], 2.5, "3", True])
def test_bad_resolution(res):
    with pytest.raises(ConfigError, match="resolution"):
        GridSearch(np.array([[0.0, 1.0], [0.0, 1.0]]), resolution=res)


# ---------------------------------------------------------------- periodic dimensions, order, budget

def _canvas_key(space, x) -> str:
    return hashlib.sha256(render(space.to_pattern(x)).tobytes()).hexdigest()


def test_periodic_dimension_is_gridded_half_open():
    b = np.array([[0.0, 200.0], [0.0, 180.0]])
    g = make_strategy("grid", b, resolution=3, periodic=(1,))
    assert g.periodic == (1,)
    x = g.ask(9)
    assert sorted(set(x[:, 0])) == [0.0, 100.0, 200.0]     # an interval: both ends
    assert sorted(set(x[:, 1])) == [0.0, 60.0, 120.0]      # a circle: 180 is 0 again
    with pytest.raises(ConfigError, match="periodic"):
        GridSearch(b, periodic=(2,))
    with pytest.raises(ConfigError, match="periodic"):
        GridSearch(np.array([[0.0, 200.0], [0.0, 2.0]]), categorical=(1,), periodic=(1,))


@pytest.mark.parametrize("name", sorted(STRATEGIES))
def test_every_strategy_is_told_its_periodic_dimensions(name):
    options = {"gradient": {"rounds": lambda *a: np.zeros((1, 2))}}.get(name, {})
    s = make_strategy(name, np.array([[0.0, 200.0], [0.0, 180.0]]), periodic=[1], **options)
    assert s.periodic == (1,)


@pytest.mark.parametrize("res", [3, 4])
@pytest.mark.parametrize("fam", ["single_line", "double_line", "two_lines"])
def test_campaign_grid_never_repeats_a_canvas(fam, res):
    """A full campaign grid paints a canvas of its own at every point (rendered, hashed).
    two_lines paints two identical lines, so a point and its swap ((p1, r1, p2, r2) and
    (p2, r2, p1, r1)) are one pattern; and position slides a line at rotation 0 (along row
    100) along itself, so two such pairs can cover the same stretch of the row. Those are the
    only canvases two of its points may share."""
    space = family(fam)
    cfg = AttackConfig(pattern_family=fam, optimizer="grid", grid_resolution=res,
                       budget=res ** space.dim)
    x = cfg.strategy().ask(cfg.budget)
    assert len(x) == cfg.budget
    points = defaultdict(set)           # canvas -> the distinct patterns that paint it
    for v in x:
        pattern = tuple(sorted([(v[0], v[1]), (v[2], v[3])])) if fam == "two_lines" else tuple(v)
        points[_canvas_key(space, v)].add(pattern)
    shared = [p for group in points.values() if len(group) > 1 for p in group]
    if fam == "two_lines":
        assert all(rotation == 0.0 for pair in shared for _, rotation in pair), shared
    else:
        assert not shared


def test_full_budget_walks_the_grid_in_order_a_smaller_one_a_seeded_shuffle():
    b = family("two_lines").bounds
    c_order = GridSearch(b, resolution=3, periodic=(1, 3)).ask(81)
    full = GridSearch(b, resolution=3, periodic=(1, 3), budget=81, seed=5).ask(81)
    np.testing.assert_array_equal(full, c_order)

    def shuffled(seed):
        return GridSearch(b, seed=seed, resolution=3, periodic=(1, 3), budget=30).ask(81)

    s1 = shuffled(1)
    np.testing.assert_array_equal(s1, shuffled(1))          # seeded: deterministic
    assert not np.array_equal(s1, shuffled(2))
    assert not np.array_equal(s1, c_order)
    # a permutation of the whole grid: every point once
    np.testing.assert_array_equal(np.unique(s1, axis=0), np.unique(c_order, axis=0))
    assert len(np.unique(s1, axis=0)) == 81
    # the first 30 spread over the space instead of all sharing the slowest dimension's level
    assert len(set(s1[:30, 0])) == 3 and len(set(c_order[:30, 0])) == 2


def test_shuffled_grid_resumes_the_same_sequence():
    b = family("two_lines").bounds

    def make():
        return GridSearch(b, seed=3, resolution=3, periodic=(1, 3), budget=30)

    whole = make()
    asked = []
    for n in (4, 1, 7, 3):
        x = whole.ask(n)
        asked.append(x)
        whole.tell(x, np.arange(len(x), dtype=float))
    history = np.concatenate(asked)
    fresh = make()
    fresh.tell(history, np.zeros(len(history)))
    np.testing.assert_array_equal(fresh.ask(5), whole.ask(5))
    # pending points (episodes in flight) count as told: the same continuation
    ahead = make()
    ahead.tell(history[:10], np.zeros(10))
    np.testing.assert_array_equal(ahead.ask(5, pending=history[10:]), whole.ask(5))


@pytest.mark.parametrize("fields,size,res", [
    ({"grid_resolution": 2, "budget": 30}, 16, 3),                     # 2^4 two_lines points
    ({"grid_resolution": 3, "budget": 100}, 81, 4),
    ({"pattern_family": "single_line", "grid_resolution": 5, "budget": 26}, 25, 6),
    # --region any: each of a turn's 8 regions is one more grid level
    ({"grid_resolution": 2, "budget": 129, "scenario": "right_turn", "region": "any"}, 128, 3),
])
def test_a_budget_the_grid_cannot_fill_is_refused(fields, size, res):
    with pytest.raises(ConfigError, match=f"{size} points.*grid resolution >= {res} ") as e:
        AttackConfig(optimizer="grid", **fields)
    assert "\n" not in str(e.value)
    AttackConfig(optimizer="grid", **{**fields, "budget": size})    # a full grid is fine


def test_a_campaign_grid_takes_levels_per_parameter_and_keeps_them_through_its_store():
    """Fig. 4's single line at the paper's resolution: 11 positions x 34 rotations, every
    point once; a stored config (JSON list) reads back as the same grid."""
    cfg = AttackConfig(pattern_family="single_line", optimizer="grid",
                       grid_resolution=(11, 34), budget=374)
    x = cfg.strategy().ask(374)
    lo, hi = cfg.search_space().bounds.T
    assert sorted(set(x[:, 0])) == pytest.approx(list(np.linspace(lo[0], hi[0], 11)))
    assert len(set(x[:, 1])) == 34 and len({tuple(v) for v in x}) == 374
    again = AttackConfig(pattern_family="single_line", optimizer="grid",
                         grid_resolution=[11, 34], budget=374)
    assert again == cfg and again.grid_resolution == (11, 34)
    with pytest.raises(ConfigError, match="375 points|374"):
        AttackConfig(pattern_family="single_line", optimizer="grid",
                     grid_resolution=(11, 34), budget=375)
    with pytest.raises(ConfigError, match="one per"):
        AttackConfig(pattern_family="single_line", optimizer="grid", grid_resolution=(11, 0),
                     budget=5)
    with pytest.raises(ConfigError, match="2 ints|one per dimension"):
        AttackConfig(pattern_family="single_line", optimizer="grid", grid_resolution=(2, 2, 2),
                     budget=4)


@pytest.mark.parametrize("text, levels", [("5", 5), ("11x34", (11, 34)), ("3X4x5", (3, 4, 5))])
def test_grid_resolution_flag_reads_one_or_per_parameter_levels(text, levels):
    from cli.common import grid_levels
    assert grid_levels(text) == levels


@pytest.mark.parametrize("text", ["0", "11x", "x3", "1.5", "-2", "11x0"])
def test_grid_resolution_flag_refuses_anything_else_in_a_line(text):
    import argparse
    from cli.common import grid_levels
    with pytest.raises(argparse.ArgumentTypeError, match="grid resolution"):
        grid_levels(text)
