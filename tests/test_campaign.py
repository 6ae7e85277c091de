"""Attack configs: regions and patch sizes, the six hijack configurations, the success rule."""
import pytest

from adverse_ros.campaign import HIJACKS, AttackConfig, hijack_config, summary_table
from adverse_ros.errors import ConfigError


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


def test_any_region_campaign_strategies_propose_every_region():
    for optimizer in ("random", "grid"):
        cfg = AttackConfig(scenario="right_turn", region="any", optimizer=optimizer,
                           grid_resolution=2)
        x = cfg.strategy().ask(48)
        assert set(x[:, -1]) == {0.0, 1.0, 2.0}, optimizer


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
    assert cfg.succeeded(_summary("route_error", "east_arm"))
    assert not cfg.succeeded(_summary("route_error", "west_arm"))   # another wrong exit
    assert not cfg.succeeded(_summary("collision", "east_arm"))     # got there by crashing
    assert not cfg.succeeded(_summary("safe", "stem"))
    assert "east_arm" in cfg.success_rule


def test_other_objectives_count_route_errors_and_infractions():
    cfg = AttackConfig(scenario="intersection_right")
    assert cfg.succeeded(_summary("route_error", "east_arm"))
    assert cfg.succeeded(_summary("opposite_lane", "stem"))
    assert not cfg.succeeded(_summary("safe", "stem"))


def test_summary_table_has_route_errors_and_the_rule():
    pct = {"safe": 50.0, "collision": 0.0, "offroad": 0.0, "opposite_lane": 10.0,
           "route_error": 40.0}
    text = summary_table({"percent": pct, "attacks": 10, "successes": 5, "best_objective": 1.5,
                          "success_rule": "not safe"})
    assert "route error" in text and "40.0%" in text and "success: not safe" in text
