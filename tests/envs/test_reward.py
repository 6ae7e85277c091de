"""Reward terms and the target-speed profile against hand-computed values."""
import math

import numpy as np
import pytest

from adverse_ros.envs.reward import RewardConfig, step_reward, target_speed_profile
from adverse_ros.errors import ConfigError
from adverse_ros.world.geometry import PathBuilder
from adverse_ros.world.metrics import Infractions

DT = 0.1      # [s] one 10 Hz step


def test_target_speed_is_cruise_on_a_straight_and_the_corner_speed_in_a_curve():
    cfg = RewardConfig()
    route = PathBuilder(0, 0, 0).straight(40).arc(10.0, 90).straight(40).build()
    v = target_speed_profile(route, cfg)
    assert v[0] == pytest.approx(cfg.cruise_mps)
    assert v[-1] == pytest.approx(cfg.cruise_mps)
    in_curve = (route.s > 45) & (route.s < 50)
    assert np.allclose(v[in_curve], math.sqrt(cfg.lateral_accel_mps2 * 10.0), rtol=0.02)
    # braking ramp: 2 m before the curve, v^2 = v_corner^2 + 2 a * 2
    i = int(np.searchsorted(route.s, 38.0))
    assert v[i] == pytest.approx(math.sqrt(2.5 * 10.0 + 2 * 2.5 * 2.0), rel=0.02)


def test_step_reward_terms():
    cfg = RewardConfig()
    t = step_reward(cfg, 0.6, 5.0, 7.0, 0.5, Infractions(0.25, 0.5, 3000.0, "pole"), 2.0,
                    "collision", DT)
    assert t == pytest.approx({"progress": 0.6, "speed": -0.2, "lane_offset": -0.05,
                               "opposite_lane": -0.5, "offroad": -1.0, "collision": -2.0,
                               "terminal": -10.0})
    assert step_reward(cfg, 0.0, 7.0, 7.0, 0.0, Infractions(), 0.0, "goal", DT)["terminal"] == 10.0
    # progress is paid up to the target speed's 0.7 m per step; backwards is never capped
    assert step_reward(cfg, 1.0, 10.0, 7.0, 0.0, Infractions(), 0.0, "", DT)["progress"] == \
        pytest.approx(0.7)
    assert step_reward(cfg, -0.3, 3.0, 7.0, 0.0, Infractions(), 0.0, "", DT)["progress"] == \
        pytest.approx(-0.3)


def test_on_a_clean_straight_the_step_reward_peaks_at_the_target_speed():
    cfg, target = RewardConfig(), 7.0

    def reward(v):          # a step at constant speed v covers v * dt of route
        return sum(step_reward(cfg, v * DT, v, target, 0.0, Infractions(), 0.0, "", DT).values())

    speeds = np.linspace(0.0, 14.0, 57)
    rewards = np.array([reward(v) for v in speeds])
    assert speeds[rewards.argmax()] == pytest.approx(target)
    assert reward(target + 3.0) < reward(target) and reward(target - 3.0) < reward(target)


def test_reward_config_names_the_bad_field():
    with pytest.raises(ConfigError, match="offroad=-1"):
        RewardConfig(offroad=-1.0)
    with pytest.raises(ConfigError, match="cruise_mps=0"):
        RewardConfig(cruise_mps=0.0)
    with pytest.raises(ConfigError, match="progress_cap=0"):
        RewardConfig(progress_cap=0.0)
