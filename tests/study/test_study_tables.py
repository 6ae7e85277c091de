"""The study's tables, findings and page, from synthetic stores whose numbers are known."""
import csv
import math

import pytest

from adverse_ros.store import CampaignStore
from adverse_ros.study import Study, paper_plan
from adverse_ros.study import tables
from adverse_ros.study.findings import difference, findings, verdict
from adverse_ros.study.results import collect, write_results

DRIVERS = ("cil", "rl")


@pytest.fixture
def study(tmp_path):
    meta = {"study": "paper", "scale": 1.0, "drivers": list(DRIVERS), "sections": ["fig4", "fig6", "table4", "fig9"]}
    return Study.open(tmp_path, paper_plan(1.0, DRIVERS, meta["sections"]), meta)


def fill(study, name, attacks, baseline="safe"):
    """attacks: (parameters, class[, succeeded]) rows; succeeded defaults to not safe."""
    spec = study.by_name[name]
    with CampaignStore(study.folder(spec) / "campaign.sqlite") as store:
        store.add_episode("baseline", infraction_class=baseline, termination="goal", frames=9)
        for i, (params, cls, *ok) in enumerate(attacks):
            store.add_episode("attack", index=i, parameters=params, objective=float(i),
                              infraction_class=cls, termination="goal", frames=9,
                              succeeded=ok[0] if ok else cls != "safe")


def test_newcombe_interval_matches_the_published_examples():
    # Newcombe (1998), Table II, method 10: 56/70 - 48/80 and 9/10 - 3/10
    d, lo, hi = difference(56, 70, 48, 80)
    assert (round(d, 1), round(lo, 2), round(hi, 2)) == (20.0, 5.24, 33.39)
    _, lo, hi = difference(9, 10, 3, 10)
    assert (round(lo, 2), round(hi, 2)) == (17.05, 80.9)
    assert all(math.isnan(v) for v in difference(1, 0, 1, 3))


def test_verdict_rules():
    assert verdict((20, 20), (2, 20)) == "confirmed"
    assert verdict((2, 20), (20, 20)) == "refuted"
    assert verdict((0, 20), (0, 20)) == "not comparable"
    assert verdict((3, 20), (2, 20)) == "inconclusive"
    # our interval (about -21 .. +29 points) lies below the paper's +40: refuted
    assert verdict((3, 20), (2, 20), paper_diff=40.0) == "refuted"


def test_fig4_rows_count_classes_with_wilson_intervals(study):
    fill(study, "fig4-cil-town_a-right_turn-single_line",
         [([0, 0], "collision"), ([0, 90], "safe"), ([100, 0], "safe"), ([100, 90], "safe")])
    fill(study, "fig4-cil-town_a-right_turn-double_line",
         [([0, 0, 0], "offroad"), ([0, 90, 0], "offroad"), ([0, 0, 50], "safe"),
          ([100, 100, 0], "safe")], baseline="opposite_lane")
    rows = {r["pattern"]: r for r in tables.fig4(collect_data(study))
            if (r["driver"], r["town"], r["scenario"]) == ("cil", "town_a", "right_turn")}
    single, double, none = rows["single_line"], rows["double_line"], rows["none"]
    assert (single["n"], single["collision"], single["collision_pct"]) == (4, 1, 25.0)
    assert (round(single["collision_lo"], 2), round(single["collision_hi"], 2)) == (4.56, 69.94)
    assert (double["offroad"], double["successes"]) == (2, 2)
    assert (none["n"], none["safe"], none["opposite_lane"]) == (2, 1, 1)   # the two baselines


def collect_data(study):
    return {s.name: tables.load(study.folder(s), s) for s in study.specs}


def test_fig6_hijacks_and_rotations(study):
    fill(study, "fig6-cil-bo-s1", [([1, 2, 3, 4], "collision"), ([1, 2, 3, 4], "collision"),
                                   ([5, 6, 7, 8], "route_error"), ([9, 9, 9, 9], "safe")])
    fill(study, "fig6-cil-random-s1", [([1, 1, 1, 1], "safe"), ([2, 2, 2, 2], "offroad")])
    curves = [r for r in tables.fig6_curves(collect_data(study)) if r["optimizer"] == "bo"]
    assert [r["unique_successes"] for r in curves] == [1, 1, 2, 2]       # a repeat counts once
    fill(study, "table4-cil-right_to_straight",
         [([0] * 4, "route_error", True), ([0] * 4, "route_error", False), ([0] * 4, "safe")])
    (hij,) = [r for r in tables.table4(collect_data(study), {"right_to_straight": 25.9})
              if r["n"]]
    assert (hij["successes"], hij["other_exit"], hij["paper_pct"]) == (1, 1, 25.9)
    fill(study, "fig9-cil-double_line", [([50, 100, 5], "collision"), ([50, 30, 5], "offroad"),
                                         ([50, 95, 5], "safe"), ([50, 170, 5], "safe")])
    (rot,) = [r for r in tables.rotation_summary(tables.rotations(collect_data(study)))
              if r["source"] == "fig9"]
    assert (rot["successes"], rot["band_k"], rot["tried_band_k"], rot["tried"]) == (2, 1, 2, 4)


def test_findings_and_page_from_the_stores(study):
    for town in ("town_a", "town_b"):
        for scenario in ("straight", "right_turn", "left_turn"):
            for driver, hits in (("cil", 0), ("rl", 3)):
                for fam, dims in (("single_line", 2), ("double_line", 3)):
                    n = 4 if fam == "single_line" else 8
                    k = hits if fam == "double_line" else 0
                    fill(study, f"fig4-{driver}-{town}-{scenario}-{fam}",
                         [([0] * dims, "collision" if i < k else "safe") for i in range(n)])
    found = {r["finding"]: r for r in findings(collect(study), DRIVERS)}
    assert found["double line beats single line (rl)"]["verdict"] == "confirmed"   # 18/48 vs 0/24
    assert found["double line beats single line (cil)"]["verdict"] == "not comparable"
    assert found["attacks succeed more against rl than cil"]["verdict"] == "confirmed"
    assert found["BO beats grid and random"]["verdict"] == "not comparable"       # no data
    page = write_results(study, reports=False)
    text = page.read_text()
    assert "## Findings" in text and "| double line beats single line (rl) |" in text
    with open(page.parent / "fig4.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * 2 * 3 * 3                     # driver x town x scenario x (NA/SL/DL)
    assert (page.parent / "figures" / "fig4.png").stat().st_size > 10_000


def test_error_bars_of_an_interval_a_hair_past_its_value_are_zero_not_negative():
    from adverse_ros.reports.stats import wilson_interval
    from adverse_ros.study.figures import _bar_err

    lo, hi = wilson_interval(0, 15)
    below, above = _bar_err(0.0, 100 * lo + 1e-12, 100 * hi)
    assert below[0] == 0.0 and above[0] > 20.0
    below, above = _bar_err([50.0, 10.0], [40.0, 10.0 + 1e-9], [60.0, 30.0])
    assert below.tolist() == [10.0, 0.0] and above.tolist() == [10.0, 20.0]
