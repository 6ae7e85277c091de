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


def test_the_lane_level_ablation_charges_the_fractions_every_step_and_keeps_the_rest():
    out = Measurements(50.0, 5.0, 0.0, sidewalk=0.5, opposite_lane=0.25)
    still = carla_reward(out, out, lanes="level")
    assert (still["sidewalk"], still["opposite_lane"]) == (-1.0, -0.5)    # CARLA's: 0 and 0
    assert carla_reward(out, out) == pytest.approx({k: 0.0 for k in still})
    prev = Measurements(50.0, 5.0, 0.0, 0.0, 0.1)
    cur = Measurements(49.4, 6.0, 7500.0, 0.25, 0.0)
    changed, level = carla_reward(prev, cur), carla_reward(prev, cur, lanes="level")
    for k in ("distance", "speed", "collision"):
        assert level[k] == changed[k]
    assert (level["sidewalk"], level["opposite_lane"]) == (-0.5, 0.0)
    with pytest.raises(ValueError, match="lanes='area'; valid: change, level"):
        carla_reward(prev, cur, lanes="area")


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


def test_the_lane_level_env_charges_a_car_out_of_lane_at_every_step():
    """Steered hard off a straight, the level env's charges follow the fractions each step,
    where CARLA's sum to the last fractions (changes telescope)."""
    paid = {}
    for kind in ("carla", "carla_level"):
        e = gymnasium.make(ENV_ID, observation="gray84", actions="carla9", reward_kind=kind)
        try:
            e.reset(seed=3, options={"scenario": "straight", "weather": "clear_noon"})
            rows = []
            for action in [(0.0, 1.0)] * 8 + [(1.0, 0.0)] * 12:
                _, _, terminated, truncated, info = e.step(CARLA_ACTIONS.index(action))
                rows.append((info["reward_terms"]["sidewalk"], info["offroad"]))
                if terminated or truncated:
                    break
            paid[kind] = rows
        finally:
            e.close()
    assert paid["carla"] and [f for _, f in paid["carla"]] == [f for _, f in paid["carla_level"]]
    fractions = [f for _, f in paid["carla"]]
    assert max(fractions) > 0.2                                 # it did leave the road
    assert sum(t for t, _ in paid["carla"]) == pytest.approx(-2.0 * fractions[-1])
    assert [t for t, _ in paid["carla_level"]] == pytest.approx([-2.0 * f for f in fractions])


def test_an_unknown_action_set_or_reward_is_one_line():
    with pytest.raises(ConfigError, match="actions='wheel'; valid: box, carla9"):
        gymnasium.make(ENV_ID, actions="wheel")
    with pytest.raises(ConfigError, match="reward_kind='sparse'; valid: dense, carla, carla_level"):
        gymnasium.make(ENV_ID, reward_kind="sparse")
