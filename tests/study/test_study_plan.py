"""The paper study's plan: which campaigns it holds in which town, weather and patch."""
import pytest

from adverse_ros.errors import ConfigError
from adverse_ros.study.plan import TABLE3_OBJECTIVES, TABLE3_SCENARIOS, TOWNS, paper_plan
from adverse_ros.world.weather import WEATHERS


def test_every_table3_cell_runs_once_in_each_weather_and_reaches_50_episodes_at_scale_1():
    specs = paper_plan(1.0, ("cil",), ("table3",))
    cells = {}
    for s in specs:
        cells.setdefault((s.config.scenario, s.tag), []).append(s)
    assert set(cells) == {(sc, o) for sc in TABLE3_SCENARIOS for o in TABLE3_OBJECTIVES}
    for ss in cells.values():
        assert sorted(s.config.weather for s in ss) == sorted(WEATHERS)
        assert sum(s.budget for s in ss) >= 50
        assert len({(s.config.objective, s.config.budget, s.config.town) for s in ss}) == 1


def test_a_town_pair_puts_fig4_in_both_and_the_rest_in_the_training_town_one_road_wide():
    specs = paper_plan(0.2, ("cil",), ("fig4", "table3", "fig6", "table4", "fig9"),
                       ("town01", "town02"))
    fig4 = {s.config.town for s in specs if s.section == "fig4"}
    rest = {s.config.town for s in specs if s.section != "fig4"}
    assert fig4 == {"town01", "town02"} and rest == {"town01"}
    assert {s.config.patch_m for s in specs} == {8.0}              # 2 x 4.0 m lanes
    default = paper_plan(0.2, ("cil",), ("fig4", "table3"))
    assert {s.config.town for s in default} == set(TOWNS)
    assert {s.config.patch_m for s in default} == {7.0}            # 2 x 3.5 m lanes


@pytest.mark.parametrize("towns", [("town01",), ("town01", "town01"),
                                   ("town01", "town02", "town_b")])
def test_towns_must_be_two_different_towns(towns):
    with pytest.raises(ConfigError, match="two different towns"):
        paper_plan(0.2, ("cil",), ("table3",), towns)


def test_a_worker_is_started_with_the_studys_towns():
    import argparse

    from cli import study as cli_study
    p = argparse.ArgumentParser()
    cli_study.add_arguments(p)
    args = p.parse_args(["paper", "--towns", "town01,town02", "--out", "runs/x",
                         "--drivers", "cil", "--sections", "table3"])
    cmd = cli_study._worker_command(args, "cil")
    assert cmd[cmd.index("--towns") + 1] == "town01,town02"
    assert args.towns == ("town01", "town02")


def test_fig6_lane_runs_the_papers_three_panels_three_optimizers_three_seeds_100_each():
    specs = paper_plan(1.0, ("cil",), ("fig6_lane",), ("town02", "town01"))
    runs = {(s.config.scenario, s.config.optimizer, s.config.seed) for s in specs}
    assert runs == {(sc, o, k) for sc in ("left_turn", "straight", "right_turn")
                    for o in ("grid", "random", "bo") for k in (1, 2, 3)}
    assert len(specs) == len(runs) == 27
    assert {(s.config.budget, s.config.warmup, s.config.objective, s.config.town)
            for s in specs} == {(100, 40, "abs_steer_diff", "town02")}
    # a grid the budget cannot walk whole is shuffled by the seed: the seeds are three runs
    assert {s.config.grid_resolution for s in specs} == {4}
    # named only: the default study is the one its manifests were written for
    assert not [s for s in paper_plan(0.2, ("cil",)) if s.section == "fig6_lane"]


@pytest.mark.parametrize("drivers", [("cil",), ("cil", "rl")])
def test_every_campaign_of_every_section_has_a_folder_of_its_own(drivers):
    from adverse_ros.study.plan import SECTIONS
    specs = paper_plan(1.0, drivers, SECTIONS)
    names = [s.name for s in specs]
    assert len(names) == len(set(names))
    transfers = [s for s in specs if s.is_transfer]
    # Table III's cells run once per weather: one transfer per (cell, weather) and direction
    assert len(drivers) == 1 or len({s.config.weather for s in transfers}) == len(WEATHERS)


def test_the_paper_study_runs_in_the_papers_setting_and_samplers_in_its_own():
    from adverse_ros.study.plan import Setting, samplers_plan
    paper = paper_plan(0.2, ("cil",), ("table3", "fig6"))
    assert {(s.config.geometry, s.config.objective_window) for s in paper} == \
        {("adversedrive", "first80")}
    samplers = samplers_plan(0.2, ("cil",), ("right_turn",))
    assert {(s.config.geometry, s.config.objective_window) for s in samplers} == \
        {("adversedrive", "in_view")}
    centred = paper_plan(0.2, ("cil",), ("table3",), setting=Setting("centred", "in_view"))
    assert {s.config.geometry for s in centred} == {"centred"}


def test_table3_lane_is_the_three_lane_follow_rows_at_100_bo_attacks_in_clear_noon():
    specs = paper_plan(1.0, ("cil",), ("table3_lane",), ("town02", "town01"))
    cells = {(s.config.scenario, s.tag) for s in specs}
    assert cells == {(sc, o) for sc in ("left_turn", "straight", "right_turn")
                     for o in TABLE3_OBJECTIVES}
    assert len(specs) == 9
    assert {(s.config.budget, s.config.warmup, s.config.weather, s.config.optimizer,
             s.config.town) for s in specs} == {(100, 40, "clear_noon", "bo", "town02")}


def test_placement_sweeps_the_eight_turn_regions_on_both_turns():
    from adverse_ros.world.regions import REGIONS_BY_KIND
    specs = paper_plan(1.0, ("cil",), ("placement",))
    assert {(s.config.scenario, s.config.region) for s in specs} == \
        {(sc, r) for sc in ("right_turn", "left_turn") for r in REGIONS_BY_KIND["turn"]}
    assert len(REGIONS_BY_KIND["turn"]) == 8 and len(specs) == 16
    assert {(s.config.budget, s.config.warmup, s.config.objective) for s in specs} == \
        {(100, 40, "abs_steer_diff")}


def test_named_only_sections_are_not_in_the_default_plan():
    from adverse_ros.study.plan import DEFAULT_SECTIONS, NAMED_ONLY
    assert not set(NAMED_ONLY) & set(DEFAULT_SECTIONS)
    # one driver: no transfer (it re-runs one driver's attacks against the other)
    assert {s.section for s in paper_plan(0.2, ("cil",))} == set(DEFAULT_SECTIONS) - {"transfer"}
