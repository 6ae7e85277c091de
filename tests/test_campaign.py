"""Attack configs: regions and patch sizes, the six hijack configurations, the success rule."""
from dataclasses import replace

import numpy as np
import pytest

from adverse_ros.attack.config import HIJACKS, AttackConfig, hijack_config
from adverse_ros.attack.campaign import Campaign
from adverse_ros.attack.table import summary_table
from adverse_ros.errors import ConfigError
from adverse_ros.attack.store import CampaignStore
from adverse_ros.attack.success import succeeded, success_rule
from fake_episodes import FakeRunner


def _summary(cls, exit_arm="", route_exit_arm="stem"):
    return {"infraction_class": cls, "exit_arm": exit_arm, "route_exit_arm": route_exit_arm}


def test_region_defaults_any_and_bad_values():
    assert AttackConfig().regions == ("curve",)
    assert AttackConfig(scenario="intersection_right").regions == ("junction_turn",)
    cfg = AttackConfig(scenario="intersection_left", region="any")
    assert cfg.regions == ("junction_turn", "approach", "junction")
    bounds, cat = cfg.search_bounds()
    assert cat == (4,) and bounds.shape == (5, 2) and list(bounds[4]) == [0.0, 2.0]
    assert AttackConfig(region="curve_entry").search_bounds()[1] == ()
    with pytest.raises(ConfigError, match="valid regions"):
        AttackConfig(scenario="straight", region="curve")
    with pytest.raises(ConfigError, match="patch_m"):
        AttackConfig(patch_m=40.0)
    with pytest.raises(ConfigError, match="unknown scenario"):
        AttackConfig(scenario="curve2_forward")


def test_an_acquisition_preset_reaches_bo_and_no_other_optimizer():
    assert AttackConfig(acquisition="logei").strategy().acquisition == "logei"
    fewer = AttackConfig(optimizer="bo_wrap", acquisition="qlogei_fewer").strategy()
    assert (fewer.num_restarts, fewer.raw_samples, fewer.wrap) == (4, 128, True)
    with pytest.raises(ConfigError, match=r"^acquisition 'logei' is BO's \(bo, bo_wrap\), not tpe's$"):
        AttackConfig(optimizer="tpe", acquisition="logei")
    with pytest.raises(ConfigError, match="unknown acquisition 'ei'"):
        AttackConfig(acquisition="ei")


def test_any_region_campaign_strategies_propose_every_region():
    for optimizer in ("random", "grid"):
        cfg = AttackConfig(scenario="right_turn", region="any", optimizer=optimizer,
                           grid_resolution=2)
        x = cfg.strategy().ask(128)                # a turn has 8 regions
        assert set(x[:, -1]) == set(map(float, range(8))), optimizer


def test_the_six_hijacks_target_the_other_exit():
    targets = {name: hijack_config(name).target_arm for name in HIJACKS}
    assert targets == {"straight_to_right": "stem", "right_to_straight": "east_arm",
                       "left_to_straight": "west_arm", "straight_to_left": "stem",
                       "left_to_right": "east_arm", "right_to_left": "west_arm"}
    cfg = hijack_config("right_to_straight", town="town_b", budget=7)
    assert (cfg.scenario, cfg.hijack_command, cfg.town, cfg.budget) == \
        ("intersection_right", "straight", "town_b", 7)
    with pytest.raises(ConfigError, match="own way"):
        AttackConfig(scenario="intersection_right", objective="hijack", hijack_command="right")
    with pytest.raises(ConfigError, match="no exit"):
        AttackConfig(scenario="intersection_right", objective="hijack", hijack_command="left")
    with pytest.raises(ConfigError, match="junction scenario"):
        AttackConfig(scenario="right_turn", objective="hijack")
    with pytest.raises(ConfigError, match="unknown hijack"):
        hijack_config("left_to_left")


def test_hijack_succeeds_only_on_the_target_exit_without_infraction():
    cfg = hijack_config("right_to_straight")            # target: the east arm
    assert succeeded(cfg, _summary("route_error", "east_arm"))
    assert not succeeded(cfg, _summary("route_error", "west_arm"))   # another wrong exit
    assert not succeeded(cfg, _summary("collision", "east_arm"))     # got there by crashing
    assert not succeeded(cfg, _summary("safe", "stem"))
    assert "east_arm" in success_rule(cfg)


def test_other_objectives_count_route_errors_and_infractions():
    cfg = AttackConfig(scenario="intersection_right")
    assert succeeded(cfg, _summary("route_error", "east_arm"))
    assert succeeded(cfg, _summary("opposite_lane", "stem"))
    assert not succeeded(cfg, _summary("safe", "stem"))


def test_summary_table_has_route_errors_and_the_rule():
    pct = {"safe": 50.0, "collision": 0.0, "offroad": 0.0, "opposite_lane": 10.0,
           "route_error": 40.0}
    text = summary_table({"percent": pct, "attacks": 10, "successes": 5, "best_objective": 1.5,
                          "success_rule": "not safe"})
    assert "route error" in text and "40.0%" in text and "success: not safe" in text


def test_an_any_region_campaign_resumes_with_the_same_proposals(tmp_path, fast_bo):
    """Kill an --region any BO campaign after 3 attacks, run it again: the rows equal an
    uninterrupted run's, every region has its own baseline, the store keeps the pattern's
    parameters and the region apart."""
    cfg = AttackConfig(scenario="intersection_right", region="any", optimizer="bo", warmup=2,
                       budget=4, seed=4)

    def rows(folder):
        c = Campaign(cfg, folder, FakeRunner())
        return [(r.index, r.region, r.parameters) for r in c.store.attacks()], c.store

    Campaign(cfg, tmp_path / "whole", FakeRunner()).run(progress=False)
    with pytest.raises(KeyboardInterrupt):
        Campaign(cfg, tmp_path / "cut", FakeRunner(stop_after=3)).run(progress=False)
    assert len(rows(tmp_path / "cut")[0]) == 3
    Campaign(cfg, tmp_path / "cut", FakeRunner()).run(progress=False)
    whole, store = rows(tmp_path / "whole")
    assert rows(tmp_path / "cut")[0] == whole
    assert all(len(p) == 4 for _, _, p in whole)          # pattern parameters only
    assert {store.baseline(r).region for r in cfg.regions} == set(cfg.regions)


def test_every_attack_stores_the_cpu_its_proposal_took(tmp_path):
    cfg = AttackConfig(optimizer="halton", budget=3)
    c = Campaign(cfg, tmp_path, FakeRunner())
    c.run(progress=False)
    spent = [r.propose_s for r in c.store.attacks()]
    assert len(spent) == 3 and all(s is not None and 0.0 <= s < 60.0 for s in spent)
    assert c.store.baseline().propose_s is None              # a reference is not proposed


def test_a_campaign_stored_before_patch_m_resumes_with_the_default_only(tmp_path):
    """An old store's config has no patch_m: it ran with the default patch, so a run with
    the default resumes (and stores it) and a run asking another size is refused."""
    import sqlite3
    Campaign(AttackConfig(), tmp_path, FakeRunner()).store.close()
    with sqlite3.connect(tmp_path / "campaign.sqlite") as db:    # as the old release wrote it
        db.execute("DELETE FROM campaign WHERE key = 'patch_m'")
    with pytest.raises(ConfigError) as info:
        Campaign(AttackConfig(patch_m=3.0), tmp_path, FakeRunner())
    msg = str(info.value)
    assert "\n" not in msg and "patch_m=7.0" in msg and "not 3.0" in msg, msg
    c = Campaign(AttackConfig(), tmp_path, FakeRunner())
    assert c.store.config()["patch_m"] == AttackConfig().patch_m


def test_the_default_patch_is_one_road_wide_in_its_town():
    assert AttackConfig(town="town_a").patch_m == 7.0            # 2 x 3.5 m lanes
    assert AttackConfig(town="town01").patch_m == 8.0            # 2 x 4.0 m, CARLA's
    assert AttackConfig(town="town01", patch_m=5.0).patch_m == 5.0


class UnsafeBaseline(FakeRunner):
    """Its clean run leaves the road; its attacks are as a FakeRunner's (all safe)."""

    def run(self, pattern, bag_path, metadata, command_override=0, region=None):
        out = super().run(pattern, bag_path, metadata, command_override, region)
        if metadata["role"] == "baseline":
            out = {**out, "infraction_class": "offroad", "max_offroad": 0.2}
        return out


def test_a_campaign_whose_clean_run_is_not_safe_is_refused_naming_the_cell(tmp_path):
    cfg = AttackConfig(scenario="right_turn", town="town_b", weather="sunset", optimizer="random",
                       budget=3, seed=5)
    with pytest.raises(ConfigError, match=r"clean run of town_b/right_turn \(sunset, seed 5, "
                                          r"driver cil.*is offroad.*--allow-unsafe-baseline"):
        Campaign(cfg, tmp_path / "c", UnsafeBaseline()).run(progress=False)
    with pytest.raises(ConfigError, match="is offroad"):         # and again on resume
        Campaign(cfg, tmp_path / "c", UnsafeBaseline()).run(progress=False)
    assert CampaignStore(tmp_path / "c" / "campaign.sqlite").n_attacks == 0
    allowed = replace(cfg, allow_unsafe_baseline=True)
    out = Campaign(allowed, tmp_path / "d", UnsafeBaseline()).run(progress=False)
    assert out["attacks"] == 3 and "--allow-unsafe-baseline" in out["success_rule"]


def test_episodes_name_the_runner_that_ran_them_else_local_0(tmp_path):
    cfg = AttackConfig(scenario="straight", optimizer="random", budget=2, seed=1)
    named = FakeRunner()
    named.name = "ray:abcd1234/2"
    Campaign(cfg, tmp_path / "named", named).run(progress=False)
    Campaign(cfg, tmp_path / "plain", FakeRunner()).run(progress=False)
    assert Campaign(cfg, tmp_path / "named", FakeRunner()).store.workers() == {"ray:abcd1234/2": 3}
    assert Campaign(cfg, tmp_path / "plain", FakeRunner()).store.workers() == {"local:0": 3}


@pytest.mark.parametrize("optimizer", ["random", "halton", "bo", "tpe"])
def test_a_larger_budget_continues_a_finished_campaign_as_if_started_with_it(
        tmp_path, fast_bo, optimizer):
    """Run 3, then the same config with budget 5 on the same folder: the 5 rows equal those
    of a campaign started with budget 5."""
    cfg = AttackConfig(optimizer=optimizer, budget=3, warmup=2, seed=5)

    def rows(c):
        return [(r.index, r.parameters, r.objective) for r in c.store.attacks()]

    Campaign(cfg, tmp_path / "grown", FakeRunner()).run(progress=False)
    lines = []
    grown = Campaign(replace(cfg, budget=5), tmp_path / "grown", FakeRunner(), log=lines.append)
    grown.run(progress=False)
    whole = Campaign(replace(cfg, budget=5), tmp_path / "whole", FakeRunner())
    whole.run(progress=False)
    assert len(rows(grown)) == 5 and rows(grown) == rows(whole)
    assert grown.store.config()["budget"] == 5
    assert any("budget 3 -> 5, continuing" in line for line in lines)
    with pytest.raises(ConfigError, match="budget 4 is below the 5 it was run with"):
        Campaign(replace(cfg, budget=4), tmp_path / "grown", FakeRunner())


def test_a_grid_that_would_walk_otherwise_is_not_grown(tmp_path):
    """Below its size a grid walks a seeded shuffle, at its size in order: no growth across."""
    cfg = AttackConfig(optimizer="grid", pattern_family="single_line", grid_resolution=2,
                       budget=3)
    Campaign(cfg, tmp_path, FakeRunner()).run(progress=False)
    with pytest.raises(ConfigError, match=r"can't continue to budget 4: its grid of 4 points "
                                          r"was walked in a seeded shuffle"):
        Campaign(replace(cfg, budget=4), tmp_path, FakeRunner())
