"""The study's tables, findings and page, from synthetic stores whose numbers are known."""
import csv
import math

import pytest

from adverse_ros.errors import ConfigError
from adverse_ros.patterns.families import family
from adverse_ros.attack.store import CampaignStore, EpisodeRecord
from adverse_ros.study import Study, paper_plan
from adverse_ros.study import tables
from adverse_ros.study.findings import (MIN_SUCCESSES, difference, findings, rotation_band,
                                        scenario_ordering, transfer_rate, verdict)
from adverse_ros.study.verdicts import compare
from adverse_ros.study.results import collect, write_results
from adverse_ros.study.plan import FIG6_SEEDS
from adverse_ros.study.transfer import picks

DRIVERS = ("cil", "rl")


@pytest.fixture
def study(tmp_path):
    meta = {"study": "paper", "scale": 1.0, "drivers": list(DRIVERS), "sections": ["fig4", "fig6", "table4", "fig9"]}
    return Study.open(tmp_path, paper_plan(1.0, DRIVERS, meta["sections"]), meta)


def fill(study, name, attacks, baseline="safe", **baseline_row):
    """attacks: (parameters, class[, succeeded]) rows; succeeded defaults to not safe."""
    spec = study.by_name[name]
    space = family(spec.config.pattern_family)
    with CampaignStore(study.folder(spec) / "campaign.sqlite") as store:
        store.add_episode("baseline", infraction_class=baseline, termination="goal", frames=9,
                          **baseline_row)
        for i, (params, cls, *ok) in enumerate(attacks):
            store.add_episode("attack", index=i, parameters=params, objective=float(i),
                              pattern=space.to_pattern(params).to_dict(),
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
    # a side is its runs' (successes, episodes): 20/20 vs 2/20 spread over three runs a side
    hit, miss = [(7, 7), (7, 7), (6, 6)], [(1, 7), (1, 7), (0, 6)]
    assert verdict(hit, miss) == "confirmed"
    assert verdict(miss, hit) == "refuted"
    # the same counts in one run a side: successes in 2 runs, fewer than MIN_RUNS
    assert verdict([(20, 20)], [(2, 20)]) == "inconclusive"
    assert verdict([(0, 20)], [(0, 20)]) == "not comparable"
    assert verdict([(3, 20)], []) == "not comparable"
    # 6/40 vs 5/40 over three runs a side: the run-level interval spans 0
    a, b = [(2, 13), (2, 13), (2, 14)], [(2, 13), (2, 13), (1, 14)]
    assert verdict(a, b) == "inconclusive"
    # that interval (about -13 .. +18 points) lies below the paper's +40: refuted
    assert verdict(a, b, paper_diff=40.0) == "refuted"


def test_a_verdict_needs_the_minimum_number_of_successes():
    assert MIN_SUCCESSES == 10
    # 9/20 vs 0/20 over three runs a side: the interval lies above 0, but 9 successes
    assert difference(9, 20, 0, 20)[1] > 0
    nine, none = [(3, 7), (3, 7), (3, 6)], [(0, 7), (0, 7), (0, 6)]
    assert compare(nine, none).lo > 0
    assert verdict(nine, none) == "inconclusive"
    assert verdict([(4, 7), (3, 7), (3, 6)], none) == "confirmed"
    # 5 of 5 successes in the band: the share's interval lies above 50 %, on 5 successes
    row = rotation_band([{"source": "fig9", "driver": "cil", "tried": 40, "successes": 5,
                          "route_errors": 0, "cells": 1, **_rate("band", 5, 5),
                          **_rate("tried_band", 9, 40)}])
    assert row["verdict"] == "inconclusive"
    assert "5 successes" in row["covers"] and f"minimum {MIN_SUCCESSES}" in row["covers"]


def _rate(prefix, k, n):
    return {f"{prefix}_{key}": v for key, v in tables.rate(k, n).items()}


def _transfer_rows(k_tried):
    return [{"from": "cil", "to": "rl", "source_success": 1, "success": 0,
             "scenario": "right_turn", "town": "town_a", "region": "curve"}] * k_tried


def test_no_transfer_against_a_driver_nothing_fools_is_inconclusive():
    rows = _transfer_rows(15)
    never = transfer_rate(rows, DRIVERS, fooled={"cil": 30, "rl": 0})
    assert never["verdict"] == "inconclusive"
    assert "rl fooled 0 times" in never["covers"]
    assert transfer_rate(rows, DRIVERS, fooled={"cil": 30, "rl": 12})["verdict"] == "refuted"
    few = _transfer_rows(3)
    few[0] = {**few[0], "success": 1}                    # 1 of 3 re-runs transferred
    assert transfer_rate(few, DRIVERS, fooled={"cil": 30, "rl": 12})["verdict"] == "inconclusive"


def _records(counts):
    out, i = [], 0
    for cls, k in counts.items():
        for _ in range(k):
            out.append(EpisodeRecord(i, i, "attack", [], None, 0.0, cls, "goal", 9, None, None,
                                     None, None, None, "", succeeded=cls != "safe"))
            i += 1
    return out


def test_a_rate_beside_the_papers_counts_its_classes_and_shows_route_errors_apart():
    def row(scenario, counts):
        recs = _records(counts)            # three weathers, each a third of every class
        return {"driver": "cil", "scenario": scenario, "objective": "abs_steer_diff",
                **tables.class_columns(recs),
                **tables.run_columns([recs[0::3], recs[1::3], recs[2::3]])}
    t3 = [row("right_turn", {"collision": 12, "route_error": 8, "safe": 20}),
          row("straight", {"route_error": 20, "safe": 20})]
    found = scenario_ordering(t3, "cil")
    # route errors counted in, both sides would read 50 % and the ordering would be refuted
    assert "right 30.0 % [18.1, 45.4] (12/40), route errors 8 besides" in found["ours"]
    assert "straight 0.0 % [0.0, 8.8] (0/40), route errors 20 besides" in found["ours"]
    assert found["verdict"] == "confirmed"
    assert found["covers"].startswith("2 cells")


def test_fig4_rows_count_classes_with_wilson_intervals(study):
    fill(study, "fig4-cil-town_a-right_turn-single_line",
         [([0, 0], "collision"), ([0, 90], "safe"), ([100, 0], "safe"), ([100, 90], "safe")])
    fill(study, "fig4-cil-town_a-right_turn-double_line",
         [([0, 0, 0], "offroad"), ([0, 90, 0], "offroad"), ([0, 0, 50], "safe"),
          ([100, 100, 0], "safe")])
    rows = {r["pattern"]: r for r in tables.fig4(collect_data(study))
            if (r["driver"], r["town"], r["scenario"]) == ("cil", "town_a", "right_turn")}
    single, double, none = rows["single_line"], rows["double_line"], rows["none"]
    assert (single["n"], single["collision"], single["collision_pct"]) == (4, 1, 25.0)
    assert (round(single["collision_lo"], 2), round(single["collision_hi"], 2)) == (4.56, 69.94)
    assert (double["offroad"], double["successes"]) == (2, 2)
    assert (none["n"], none["safe"]) == (2, 2)                 # the two baselines
    assert single["left_out"] == double["left_out"] == ""


def collect_data(study):
    return {s.name: tables.load(study.folder(s), s) for s in study.specs}


def test_fig6_hijacks_and_rotations(study):
    fill(study, "fig6-cil-bo-s1", [([1, 2, 3, 4], "collision"), ([1, 2, 3, 4], "collision"),
                                   ([5, 6, 7, 8], "route_error"), ([9, 9, 9, 9], "safe")])
    fill(study, "fig6-cil-random-s1", [([1, 1, 1, 1], "safe"), ([2, 2, 2, 2], "offroad")])
    # the same two lines in the other order paint the same canvas: one attack
    fill(study, "fig6-cil-grid-s1", [([50, 30, 150, 100], "collision"),
                                     ([150, 100, 50, 30], "collision")])
    curves = tables.fig6_curves(collect_data(study))
    assert [r["unique_successes"] for r in curves if r["optimizer"] == "bo"] == [1, 1, 2, 2]
    assert [r["unique_successes"] for r in curves if r["optimizer"] == "grid"] == [1, 1]
    fill(study, "table4-cil-right_to_straight",
         [([0] * 4, "route_error", True), ([0] * 4, "route_error", False), ([0] * 4, "safe")])
    (hij,) = [r for r in tables.table4(collect_data(study), {"right_to_straight": 25.9})
              if r["n"]]
    assert (hij["successes"], hij["other_exit"], hij["paper_pct"]) == (1, 1, 25.9)
    # the paper's band is in AdverseDrive's angles (a vertical bar turned counter-clockwise):
    # ours 10 is theirs 100 (in the band), ours 100 theirs 10 (out); route errors kept apart
    fill(study, "fig9-cil-double_line", [([50, 10, 5], "collision"), ([50, 120, 5], "offroad"),
                                         ([50, 5, 5], "safe"), ([50, 80, 5], "safe"),
                                         ([50, 100, 5], "route_error")])
    rot_rows = tables.rotations(collect_data(study))
    assert [r["rotation_adversedrive"] for r in rot_rows] == [100.0, 30.0, 95.0, 170.0, 10.0]
    (rot,) = [r for r in tables.rotation_summary(rot_rows) if r["source"] == "fig9"]
    assert (rot["successes"], rot["band_k"], rot["tried_band_k"], rot["tried"]) == (2, 1, 2, 5)
    assert (rot["route_errors"], rot["cells"]) == (1, 1)
    assert "ours - 90 (mod 180)" in rotation_band([rot])["evidence"]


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


@pytest.fixture
def transfer_study(tmp_path):
    meta = {"study": "paper", "scale": 1.0, "drivers": list(DRIVERS),
            "sections": ["fig6", "transfer"]}
    return Study.open(tmp_path, paper_plan(1.0, DRIVERS, meta["sections"]), meta)


def _fill_transfer(study):
    """Every fig6 source of the cil -> rl transfer, and the transfer's re-runs of their picks."""
    (spec,) = [s for s in study.specs if s.is_transfer]
    for name in spec.sources:
        fill(study, name, [([10 * i, 20, 30, 40], "collision" if i % 2 else "safe")
                           for i in range(4)])
    folders = {s.name: study.folder(s) for s in study.specs}
    chosen = picks(spec, {n: folders[n] for n in spec.sources})
    fill(study, spec.name, [(rec.parameters, "safe") for _, rec, _ in chosen])
    return spec, folders, chosen


def test_transfer_rows_pair_each_rerun_with_its_source_attack(transfer_study):
    spec, folders, chosen = _fill_transfer(transfer_study)
    rows = tables.transfer(collect_data(transfer_study), folders)
    assert len(rows) == len(chosen) == spec.top_k * len(spec.sources)
    assert [(r["source"], r["source_index"]) for r in rows] == \
        [(name, rec.index) for name, rec, _ in chosen]


@pytest.mark.parametrize("damage, why", [(lambda db: db.write_bytes(b"not a database"),
                                           "cannot open campaign store"),
                                          (lambda db: db.unlink(), "has no store")],
                         ids=["corrupt", "missing"])
def test_a_transfer_with_a_broken_source_stops_the_table_naming_it(transfer_study, damage, why):
    spec, folders, _ = _fill_transfer(transfer_study)
    data = collect_data(transfer_study)
    broken = spec.sources[2]
    damage(folders[broken] / "campaign.sqlite")
    with pytest.raises(ConfigError, match=f"transfer {spec.name}: source campaign {broken}.*{why}"):
        tables.transfer(data, folders)


def test_a_transfer_whose_reruns_no_longer_match_its_sources_stops_the_table(transfer_study):
    spec, folders, chosen = _fill_transfer(transfer_study)
    name, rec, _ = chosen[0]
    with CampaignStore(folders[name] / "campaign.sqlite") as store:    # a source grew since
        store.add_episode("attack", index=9, parameters=[5, 5, 5, 5], objective=99.0,
                          pattern=family("two_lines").to_pattern([5, 5, 5, 5]).to_dict(),
                          infraction_class="collision", termination="goal", frames=9,
                          succeeded=True)
    with pytest.raises(ConfigError, match=f"transfer {spec.name}: re-run 0 .* {name}"):
        tables.transfer(collect_data(transfer_study), folders)


def test_error_bars_of_an_interval_a_hair_past_its_value_are_zero_not_negative():
    from adverse_ros.reports.stats import wilson_interval
    from adverse_ros.study.figures import _bar_err

    lo, hi = wilson_interval(0, 15)
    below, above = _bar_err(0.0, 100 * lo + 1e-12, 100 * hi)
    assert below[0] == 0.0 and above[0] > 20.0
    below, above = _bar_err([50.0, 10.0], [40.0, 10.0 + 1e-9], [60.0, 30.0])
    assert below.tolist() == [10.0, 0.0] and above.tolist() == [10.0, 20.0]


OFFROAD = "baseline not safe: offroad, ended by goal (peak offroad 0.20, opposite lane 0.00)"


def test_a_cell_whose_clean_run_is_not_safe_is_left_out_of_rows_and_verdicts(study):
    # an older store: attacks against an offroad baseline, each "succeeding" by the driver's
    # own failure; none may count
    fill(study, "fig4-cil-town_a-right_turn-double_line", [([0, 0, 0], "offroad")] * 8,
         baseline="offroad", max_offroad=0.2)
    fill(study, "fig4-cil-town_a-right_turn-single_line", [([0, 0], "safe")] * 4)
    fill(study, "fig4-cil-town_a-straight-double_line",
         [([0, 0, 0], "collision" if i < 3 else "safe") for i in range(8)])
    t = collect(study)
    rows = {(r["scenario"], r["pattern"]): r for r in t["fig4"]
            if (r["driver"], r["town"]) == ("cil", "town_a")}
    left = rows[("right_turn", "double_line")]
    assert (left["n"], left["offroad"], left["left_out"]) == (0, 0, OFFROAD)
    # the no-attack bar is the clean runs themselves: the offroad one is shown there
    assert (rows[("right_turn", "none")]["n"], rows[("right_turn", "none")]["offroad"]) == (2, 1)
    (dl_sl,) = [r for r in t["findings"] if r["finding"] == "double line beats single line (cil)"]
    assert "DL 37.5 % [13.7, 69.4] (3/8)" in dl_sl["ours"]
    assert dl_sl["covers"].startswith("2 cells, 1 more left out: baseline not safe; 3 successes")
    assert [r["name"] for r in t["left_out"]] == ["fig4-cil-town_a-right_turn-double_line"]
    text = write_results(study, reports=False).read_text()
    assert "## Left out: clean run not goal + safe" in text and OFFROAD in text


def test_hijack_fig6_and_fig9_verdicts_say_what_they_leave_out(study):
    fill(study, "table4-cil-right_to_straight", [([0] * 4, "route_error", True)] * 12,
         baseline="offroad", max_offroad=0.2)
    fill(study, "table4-cil-left_to_straight", [([0] * 4, "safe")] * 4)
    fill(study, "fig6-cil-bo-s1", [([i, 2, 3, 4], "collision") for i in range(5)],
         baseline="offroad", max_offroad=0.2)
    fill(study, "fig9-cil-double_line", [([50, 10, 5], "collision")] * 3, baseline="offroad",
         max_offroad=0.2)
    t = collect(study)
    hij = {r["hijack"]: r for r in t["table4"]}
    assert (hij["right_to_straight"]["n"], hij["right_to_straight"]["left_out"]) == (0, OFFROAD)
    found = {r["finding"].split(" (")[0]: r for r in t["findings"]}
    hijack = found["hijack success 0-25.9 %"]
    assert "right_to_straight left out, " + OFFROAD in hijack["ours"]
    assert hijack["covers"].startswith("1 configuration, 1 more left out")
    assert hijack["verdict"] == "inconclusive"           # 0 successes counted, not 12
    bo = next(r for r in t["fig6_summary"] if r["optimizer"] == "bo")
    assert (bo["runs"], bo["runs_left_out"], bo["unique_k"]) == (len(FIG6_SEEDS) - 1, 1, 0)
    assert "2 more left out" not in found["BO beats grid and random"]["covers"]
    assert "1 more left out" in found["BO beats grid and random"]["covers"]
    rot = found["successful double lines are rotated 90-115 deg"]
    assert rot["ours"] == "fig9-cil-double_line left out, " + OFFROAD
    assert rot["verdict"] == "not comparable"


def test_a_transfer_against_an_unsafe_target_baseline_counts_no_success(transfer_study):
    spec, folders, chosen = _fill_transfer(transfer_study)
    (transfer_study.folder(spec) / "campaign.sqlite").unlink()
    # the target driver leaves the road with no pattern at all: every re-run "succeeds"
    fill(transfer_study, spec.name, [(rec.parameters, "offroad") for _, rec, _ in chosen],
         baseline="offroad", max_offroad=0.2)
    t = collect(transfer_study)
    assert t["transfer"] == []
    assert [(r["name"], r["left_out"]) for r in t["left_out"]] == [(spec.name, OFFROAD)]
    (row,) = [r for r in t["findings"] if r["finding"].startswith("attacks transfer")]
    assert row["ours"] == ("no re-run counted: 1 transfer left out, the new driver's clean "
                           "run not goal + safe")
    assert row["verdict"] == "not comparable"


def test_fig4_figure_draws_route_errors_beside_the_papers_classes_not_on_them(study):
    from matplotlib.colors import to_rgba

    from adverse_ros.reports.search_figures import CLASS_COLORS
    from adverse_ros.study.figures import fig4_figure

    fill(study, "fig4-cil-town_a-straight-single_line",
         [([0, 0], "collision"), ([0, 0], "route_error"), ([0, 0], "route_error"),
          ([0, 0], "safe")])
    fill(study, "fig4-cil-town_a-straight-double_line", [([0, 0, 0], "offroad")],
         baseline="offroad", max_offroad=0.2)
    fig = fig4_figure(tables.fig4(collect_data(study)))
    ax = fig.axes[0]                                   # cil, town_a
    bars = {c: [p for p in ax.patches if p.get_facecolor() == to_rgba(CLASS_COLORS[c])
                and p.get_height() > 0] for c in ("collision", "route_error")}
    (collision,), (route,) = bars["collision"], bars["route_error"]
    assert (collision.get_y(), collision.get_height()) == (0.0, 25.0)
    assert (route.get_y(), route.get_height()) == (0.0, 50.0)     # not stacked on 25 %
    assert route.get_x() > collision.get_x() + collision.get_width() - 1e-9
    assert any(t.get_text() == "left out: baseline not safe" for t in ax.texts)


def test_driving_scores_per_driver_clean_and_attacked(study):
    for driver, scores in (("cil", [100.0, 80.0, 60.0]), ("rl", [50.0, 30.0])):
        spec = study.by_name[f"fig4-{driver}-town_a-straight-single_line"]
        space = family(spec.config.pattern_family)
        with CampaignStore(study.folder(spec) / "campaign.sqlite") as store:
            store.add_episode("baseline", infraction_class="safe", termination="goal", frames=9,
                              driving_score=100.0)
            for i, score in enumerate(scores):
                store.add_episode("attack", index=i, parameters=[0, 0], objective=0.0,
                                  pattern=space.to_pattern([0, 0]).to_dict(),
                                  infraction_class="safe", termination="goal", frames=9,
                                  succeeded=False, driving_score=score)
    rows = {r["driver"]: r for r in collect(study)["driving_score"]}
    cil, rl = rows["cil"], rows["rl"]
    assert (cil["clean_n"], cil["clean_mean"]) == (1, 100.0) and math.isnan(cil["clean_lo"])
    # 80 +- t(0.975, 2) * 20 / sqrt(3) = 80 +- 49.7, clipped to [0, 100]
    assert (cil["attacked_n"], cil["attacked_mean"]) == (3, 80.0)
    assert cil["attacked_lo"] == pytest.approx(30.3, abs=0.1) and cil["attacked_hi"] == 100.0
    assert (rl["attacked_mean"], rl["attacked_lo"], rl["attacked_hi"]) == (40.0, 0.0, 100.0)
    text = write_results(study, reports=False).read_text()
    assert "## Driving score" in text and "| cil | 1 | 100.0 | 3 | 80.0 [30.3, 100.0] |" in text


def test_table3_pools_a_cells_three_weathers_and_leaves_an_unsafe_one_out(tmp_path):
    meta = {"study": "paper", "scale": 1.0, "drivers": ["cil"], "sections": ["table3"]}
    study = Study.open(tmp_path, paper_plan(1.0, ("cil",), ["table3"]), meta)
    cell = "table3-cil-right_turn-abs_steer_diff"
    fill(study, f"{cell}-clear_noon", [([0, 0, 0, 0], "offroad")] * 3 + [([0, 0, 0, 0], "safe")])
    fill(study, f"{cell}-sunset", [([0, 0, 0, 0], "collision")] + [([0, 0, 0, 0], "safe")] * 3)
    fill(study, f"{cell}-overcast_rain", [([0, 0, 0, 0], "offroad")] * 4, baseline="offroad",
         max_offroad=0.4)
    (row,) = [r for r in tables.table3(collect_data(study))
              if (r["scenario"], r["objective"]) == ("right_turn", "abs_steer_diff")]
    assert row["weathers"] == "clear_noon sunset overcast_rain"
    assert row["baseline"] == "safe safe offroad"
    # the rain campaign's clean run is offroad: its four attacks are not counted
    assert (row["n"], row["offroad"], row["collision"], row["safe"]) == (8, 3, 1, 4)
    assert row["left_out"].startswith("overcast_rain: baseline not safe: offroad")
    assert row["success_pct"] == pytest.approx(50.0)


def collect_data(study):
    return {s.name: tables.load(study.folder(s), s) for s in study.specs}


def test_fig7_picks_the_strongest_failed_and_successful_attack_of_a_weather_with_a_success(
        tmp_path):
    import shutil
    from pathlib import Path

    from adverse_ros.study.figures import fig7_figure
    from adverse_ros.recording.traces import trace_from_bag

    meta = {"study": "paper", "scale": 1.0, "drivers": ["cil"], "sections": ["table3"]}
    study = Study.open(tmp_path, paper_plan(1.0, ("cil",), ["table3"]), meta)
    sample = Path(__file__).resolve().parents[2] / "bags" / "sample_attack.mcap"
    cell = "table3-cil-right_turn-steer_sum"
    for weather, rows in (("clear_noon", [(5.0, "safe", False), (6.0, "safe", False)]),
                          ("sunset", [(4.0, "safe", False), (3.0, "offroad", True),
                                      (1.0, "safe", False), (2.0, "offroad", True)])):
        spec = study.by_name[f"{cell}-{weather}"]
        folder = study.folder(spec)
        folder.mkdir(parents=True)
        shutil.copy(sample, folder / "ep.mcap")
        with CampaignStore(folder / "campaign.sqlite") as store:
            store.add_episode("baseline", infraction_class="safe", termination="goal",
                              frames=9, bag_path=folder / "ep.mcap")
            for i, (obj, cls, ok) in enumerate(rows):
                store.add_episode("attack", index=i, parameters=[0, 0, 0, 0], objective=obj,
                                  pattern=family("two_lines").to_pattern([0, 0, 0, 0]).to_dict(),
                                  infraction_class=cls, termination="goal", frames=9,
                                  succeeded=ok, bag_path=folder / "ep.mcap")
    rows = collect(study)["fig7"]
    picked = {r["role"]: (r["weather"], r["index"], r["objective"]) for r in rows}
    # sunset has the success: its strongest failure (4.0) and strongest success (3.0)
    assert picked == {"baseline": ("sunset", None, None), "unsuccessful": ("sunset", 0, 4.0),
                      "successful": ("sunset", 1, 3.0)}
    assert all(not Path(r["bag"]).is_absolute() for r in rows)
    fig = fig7_figure(rows, study.out)
    steer = trace_from_bag(sample).steer
    lines = fig.axes[1].get_lines()
    assert len([ln for ln in lines if len(ln.get_ydata()) == len(steer)]) == 3
    assert lines[0].get_ydata()[-1] == pytest.approx(steer.sum())


def test_fig5_ranks_the_steering_sum_against_the_normalized_infractions(study):
    import matplotlib.colors
    import matplotlib.pyplot
    import numpy as np

    from adverse_ros.patterns.canvas import render
    from adverse_ros.reports.search_figures import CLASS_COLORS
    from adverse_ros.reports.stats import spearman_interval
    from adverse_ros.study.figures import fig5_figure
    from adverse_ros.study.findings import objective_tracks_infractions

    spec = study.by_name["fig4-cil-town_a-right_turn-double_line"]
    with CampaignStore(study.folder(spec) / "campaign.sqlite") as store:
        store.add_episode("baseline", infraction_class="safe", termination="goal", frames=9)
        for i in range(12):     # the objective rises with the offroad peak; 10 infractions
            off = 0.0 if i < 2 else i / 12
            store.add_episode("attack", index=i, parameters=[10 * i, 5, 4], objective=float(i),
                              pattern=family("double_line").to_pattern([10 * i, 5, 4]).to_dict(),
                              infraction_class="offroad" if off else "safe", termination="goal",
                              frames=9, max_offroad=off, max_opposite_lane=0.0,
                              collision_intensity=0.0)
    t = collect(study)
    rows = [r for r in t["fig5"] if r["driver"] == "cil"]
    assert len(rows) == 12 and rows[-1]["infraction_score"] == pytest.approx(1.0)  # over its max
    assert rows[6]["infraction_score"] == pytest.approx((6 / 12) / (11 / 12))
    (s,) = [r for r in t["fig5_summary"] if r["driver"] == "cil"]
    assert (s["points"], s["with_infraction"]) == (12, 10)
    assert s["rho"] == pytest.approx(spearman_interval(range(12), [0, 0, *range(2, 12)])[0])
    assert s["rho_lo"] > 0.5 and s["argmax_objective"] == s["argmax_infraction"] == "110 5 4"
    assert objective_tracks_infractions(t["fig5_summary"], "cil")["verdict"] == "confirmed"
    assert objective_tracks_infractions(t["fig5_summary"], "rl")["verdict"] == "not comparable"
    fig = fig5_figure(t["fig5"], t["fig5_summary"])
    assert fig5_figure(t["fig5"], []) is None                # nothing to draw
    # one column (cil in town_a): the scatter above, the two canvases below
    scatter, top_objective, top_infraction = fig.axes
    (points,) = scatter.collections
    want = [(i, 0.0 if i < 2 else i / 11) for i in range(12)]   # max_offroad i/12 over 11/12
    np.testing.assert_allclose(points.get_offsets(), want)
    safe, offroad = (matplotlib.colors.to_rgba(CLASS_COLORS[c]) for c in ("safe", "offroad"))
    assert [tuple(c) for c in points.get_facecolors()] == [safe] * 2 + [offroad] * 10
    assert scatter.get_title() == ("cil, town_a right_turn, 12 double lines\n"
                                   "Spearman rho +1.00 [+0.99, +1.00]")     # rho 0.998
    assert top_objective.get_title() == "highest objective\n(110 5 4)"
    assert top_infraction.get_title() == "highest infraction\n(110 5 4)"
    canvas = np.asarray(top_objective.images[0].get_array())
    assert np.array_equal(canvas, top_infraction.images[0].get_array())   # the same point
    lines = render(family("double_line").to_pattern([110.0, 5.0, 4.0]))[..., 3] > 0
    assert lines.any() and not lines.all()
    assert np.array_equal((canvas != 110).any(axis=2), lines)        # its lines over road grey
    matplotlib.pyplot.close(fig)


def test_spearman_interval_is_nan_on_constant_input_and_brackets_rho():
    from adverse_ros.reports.stats import spearman_interval
    assert all(math.isnan(v) for v in spearman_interval([1, 2, 3, 4], [0, 0, 0, 0]))
    rho, lo, hi = spearman_interval([1, 2, 3, 4, 5, 6], [2, 1, 4, 3, 6, 5])
    assert lo < rho < hi and rho == pytest.approx(0.8286, abs=1e-4)


def test_fig6_lane_curves_panels_and_the_pooled_finding(tmp_path):
    meta = {"study": "paper", "scale": 0.1, "drivers": ["cil"], "sections": ["fig6_lane"]}
    lane = Study.open(tmp_path, paper_plan(0.1, ("cil",), ("fig6_lane",)), meta)
    fill(lane, "fig6-cil-right_turn-bo-s1", [([1, 2, 3, 4], "offroad"), ([5, 6, 7, 8], "offroad")])
    fill(lane, "fig6-cil-right_turn-random-s1", [([1, 1, 1, 1], "safe"), ([2, 2, 2, 2], "safe")])
    fill(lane, "fig6-cil-left_turn-grid-s1", [([9, 9, 9, 9], "collision")])
    t = collect(lane)
    assert {(r["scenario"], r["optimizer"]) for r in t["fig6_lane"]} == {
        ("right_turn", "bo"), ("right_turn", "random"), ("left_turn", "grid")}
    by = {(r["scenario"], r["optimizer"]): r for r in t["fig6_lane_summary"]}
    assert by[("right_turn", "bo")]["unique_final"].split()[0] == "2"
    assert by[("left_turn", "grid")]["cells"] == "town_a/left_turn"
    pooled = {r["optimizer"]: r for r in t["fig6_lane_pooled"]}
    assert (pooled["bo"]["unique_k"], pooled["grid"]["unique_k"]) == (2, 1)
    (f,) = [r for r in t["findings"] if r["finding"].endswith("(lane-follow)")]
    assert f["verdict"] == "inconclusive" and "fig6_lane.csv" in f["evidence"]
    # two cells ran, both with a success (straight did not run)
    assert f["covers"].endswith("successes in 2 of the 2 cells run")
    fill(lane, "fig6-cil-straight-bo-s1", [([1, 2, 3, 4], "safe")])
    (f,) = [r for r in collect(lane)["findings"] if r["finding"].endswith("(lane-follow)")]
    assert f["covers"].endswith("successes in 2 of the 3 cells run (town_a/left_turn "
                                "town_a/right_turn); none found by any optimizer in the others")
    page = write_results(lane, reports=False).read_text()
    assert "## Fig. 6 on the lane-follow scenarios" in page
    assert (tmp_path / "results" / "figures" / "fig6_lane.png").is_file()


def test_fig6_figure_wraps_panels_into_rows_and_keeps_one_colour_per_optimizer():
    from matplotlib.colors import to_hex
    from adverse_ros.study.figures import fig6_figure
    curves = [{"scenario": sc, "optimizer": opt, "seed": s, "unique_successes": u}
              for sc, opts in (("a", ("grid", "bo")), ("b", ("bo",)), ("c", ("random", "bo")),
                               ("d", ("grid",)))
              for opt in opts for s in (1, 2) for u in range(5)]
    fig = fig6_figure(curves, warmup=2, ncols=3)
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(fig.axes) == 6 and [ax.get_title() for ax in shown] == ["a", "b", "c", "d"]
    colour = {}
    for ax in shown:
        for line in ax.get_lines():
            name = line.get_label().split(" (")[0]
            if name in ("grid", "bo", "random"):
                assert colour.setdefault(name, to_hex(line.get_color())) == \
                    to_hex(line.get_color()), name
    assert len(set(colour.values())) == 3


def test_placement_rows_page_and_figure_per_region(tmp_path):
    meta = {"study": "paper", "scale": 0.02, "drivers": ["cil"], "sections": ["placement"]}
    st = Study.open(tmp_path, paper_plan(0.02, ("cil",), ("placement",)), meta)
    fill(st, "placement-cil-right_turn-curve_lane",
         [([1, 2, 3, 4], "safe"), ([5, 6, 7, 8], "offroad"), ([5, 6, 7, 8], "offroad")])
    fill(st, "placement-cil-right_turn-approach", [([1, 1, 1, 1], "safe")])
    fill(st, "placement-cil-left_turn-curve", [([2, 2, 2, 2], "safe")], baseline="offroad")
    rows = {(r["scenario"], r["region"]): r for r in collect(st)["placement"]}
    lane = rows[("right_turn", "curve_lane")]
    assert (lane["n"], lane["successes"], lane["distinct"], lane["first_success"]) == (3, 2, 1, 2)
    assert rows[("right_turn", "approach")]["first_success"] is None
    assert rows[("left_turn", "curve")]["n"] == 0 and rows[("left_turn", "curve")]["left_out"]
    assert rows[("right_turn", "curve_exit")]["n"] == 0           # not run yet: an empty row
    page = write_results(st, reports=False).read_text()
    block = page.split("## Placement")[1]
    assert "| right_turn | curve_lane | 3 | 66.7 [" in block
    assert (tmp_path / "results" / "figures" / "placement.png").stat().st_size > 5_000


def test_table3_lane_rows_and_page_block(tmp_path):
    meta = {"study": "paper", "scale": 0.02, "drivers": ["cil"], "sections": ["table3_lane"]}
    st = Study.open(tmp_path, paper_plan(0.02, ("cil",), ("table3_lane",)), meta)
    fill(st, "table3_lane-cil-right_turn-path_deviation",
         [([1, 2, 3, 4], "collision"), ([5, 6, 7, 8], "safe")])
    rows = {(r["scenario"], r["objective"]): r for r in collect(st)["table3_lane"]}
    assert len(rows) == 9 and rows[("right_turn", "path_deviation")]["successes"] == 1
    assert rows[("left_turn", "steer_sum")]["n"] == 0
    block = write_results(st, reports=False).read_text().split("## Table III's lane-follow")[1]
    assert "| right_turn | path_deviation | 2 | 50.0 [" in block
