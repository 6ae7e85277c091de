"""CARLA's baseline reward on hand-made transitions, its 9 actions, and the env that pays it."""
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from adverse_ros.envs import ENV_ID
from adverse_ros.drivers.a2c import CARLA_ACTIONS
from adverse_ros.envs.carla_reward import Measurements, carla_reward
from adverse_ros.errors import ConfigError


def test_each_term_is_the_papers_weight_times_the_change():
    prev = Measurements(distance_to_goal_m=50.0, speed_mps=5.0, collision_damage=0.0,
                        sidewalk=0.0, opposite_lane=0.1)
    cur = Measurements(distance_to_goal_m=49.4, speed_mps=6.0, collision_damage=7500.0,
                       sidewalk=0.25, opposite_lane=0.0)
    t = carla_reward(prev, cur)
    assert t == pytest.approx({
        "distance": 1000 * 0.0006,            # 0.6 m nearer the goal: 1000 x km
        "speed": 0.05 * 3.6,                  # +1 m/s = +3.6 km/h
        "collision": -0.00002 * 7500.0,
        "sidewalk": -2 * 0.25,
        "opposite_lane": -2 * -0.1,           # leaving the opposite lane pays back
    })
    # standing still pays nothing; driving away from the goal costs what coming nearer pays
    assert sum(carla_reward(prev, prev).values()) == 0.0
    back = carla_reward(cur, Measurements(50.0, 6.0, 7500.0, 0.25, 0.0))
    assert back["distance"] == pytest.approx(-0.6)


def test_the_nine_actions_steer_or_accelerate_never_both():
    assert len(CARLA_ACTIONS) == len(set(CARLA_ACTIONS)) == 9
    assert all(s == 0.0 or a == 0.0 for s, a in CARLA_ACTIONS)
    assert {s for s, _ in CARLA_ACTIONS} == {-1.0, -0.5, 0.0, 0.5, 1.0}
    assert {a for _, a in CARLA_ACTIONS} == {-1.0, -0.5, 0.0, 0.5, 1.0}


def test_the_carla_env_passes_check_env_and_pays_the_carla_terms():
    e = gymnasium.make(ENV_ID, observation="gray84", actions="carla9", reward_kind="carla")
    try:
        assert e.action_space == gymnasium.spaces.Discrete(9)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            check_env(e)
        obs, info = e.reset(seed=3, options={"scenario": "straight", "weather": "clear_noon"})
        d0 = info["distance_to_goal_m"]
        for _ in range(10):                                   # full throttle, wheel straight
            obs, reward, terminated, truncated, info = e.step(CARLA_ACTIONS.index((0.0, 1.0)))
        terms = info["reward_terms"]
        assert set(terms) == {"distance", "speed", "collision", "sidewalk", "opposite_lane"}
        assert reward == pytest.approx(sum(terms.values()))
        assert info["control"] == (0.0, 1.0, 0.0)
        assert info["distance_to_goal_m"] < d0 and terms["distance"] > 0
        assert obs["image"].shape == (2, 84, 84)
    finally:
        e.close()


def test_an_unknown_action_set_or_reward_is_one_line():
    with pytest.raises(ConfigError, match="actions='wheel'; valid: box, carla9"):
        gymnasium.make(ENV_ID, actions="wheel")
    with pytest.raises(ConfigError, match="reward_kind='sparse'; valid: dense, carla"):
        gymnasium.make(ENV_ID, reward_kind="sparse")
