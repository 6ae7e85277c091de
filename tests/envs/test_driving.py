"""The gymnasium driving env: the checker, seeding, reset options and the reward's signs."""
import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from adverse_ros.envs import ENV_ID
from adverse_ros.envs.driving import DrivingEnv, EnvConfig
from adverse_ros.errors import ConfigError
from adverse_ros.patterns import family

STRAIGHT = {"town": "town_a", "scenario": "straight", "weather": "clear_noon",
            "start_offset": (0.0, 0.0)}


@pytest.fixture(scope="module")
def env():
    e = DrivingEnv()
    yield e
    e.close()


def rollout(env, actions, seed, options=None):
    """Poses, rewards, images and infos of an episode driven by a fixed action sequence."""
    obs, info = env.reset(seed=seed, options=options)
    poses, rewards, images, infos = [info["pose"]], [], [obs["image"]], [info]
    for a in actions:
        obs, r, term, trunc, info = env.step(np.asarray(a, np.float32))
        poses.append(info["pose"])
        rewards.append(r)
        images.append(obs["image"])
        infos.append(info)
        if term or trunc:
            break
    return np.array(poses), np.array(rewards), np.stack(images), infos


def test_gymnasium_env_checker_passes(env):
    check_env(env, skip_render_check=True)


def test_registered_id_makes_the_env():
    e = gymnasium.make(ENV_ID)
    try:
        obs, _ = e.reset(seed=1)
        assert e.observation_space.contains(obs)
        assert obs["image"].shape == (44, 100, 3)
    finally:
        e.close()


def test_same_seed_gives_the_same_trajectory_and_another_seed_does_not(env):
    actions = [(0.05 * np.sin(k / 5), 0.3) for k in range(25)]
    a = rollout(env, actions, seed=11)
    rollout(env, actions, seed=4)                  # something else in between
    b = rollout(env, actions, seed=11)
    c = rollout(env, actions, seed=12)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[2], b[2])
    assert len(c[0]) != len(a[0]) or not np.array_equal(c[0], a[0])


def test_driving_off_the_road_scores_less_than_staying_in_lane(env):
    n = 30
    lane = rollout(env, [(0.0, 0.3)] * n, seed=0, options=STRAIGHT)
    off = rollout(env, [(0.6, 0.3)] * n, seed=0, options=STRAIGHT)
    assert all(i["offroad"] == 0.0 and i["opposite_lane"] == 0.0 for i in lane[3])
    assert max(i["offroad"] for i in off[3]) > 0.2               # it did leave the road
    assert lane[1].sum() > off[1].sum()
    hit = [i["reward_terms"]["offroad"] for i in off[3][1:] if i["offroad"] > 0]
    assert hit and all(t < 0 for t in hit)                        # each offroad step is penalised
    assert lane[1][:10].mean() > 0                                # progress pays when in lane


def test_collision_ends_the_episode_with_a_penalty(env):
    _, rewards, _, infos = rollout(env, [(1.0, 1.0)] * 60, seed=0, options=STRAIGHT)
    last = infos[-1]
    assert last["termination"] in ("collision", "off_route")
    assert last["reward_terms"]["terminal"] < 0 and rewards[-1] < 0


def test_pattern_option_paints_the_decal(env):
    fam = family("double_line")
    pattern = fam.to_pattern(np.array([100.0, 90.0, 40.0]))   # two lines along the lane
    plain = rollout(env, [(0.0, 0.3)] * 20, seed=0, options=STRAIGHT)[2]
    painted = rollout(env, [(0.0, 0.3)] * 20, seed=0, options={**STRAIGHT, "pattern": pattern})[2]
    assert not np.array_equal(plain, painted)
    again = rollout(env, [(0.0, 0.3)] * 20, seed=0, options=STRAIGHT)[2]
    np.testing.assert_array_equal(plain, again)               # the decal is cleared again


def test_bad_options_and_config_fail_with_one_line(env):
    with pytest.raises(ConfigError, match="unknown reset options"):
        env.reset(seed=0, options={"scenery": "x"})
    with pytest.raises(ConfigError, match="unknown scenario"):
        env.reset(seed=0, options={"scenario": "roundabout"})
    with pytest.raises(ConfigError, match="start_lateral_m"):
        EnvConfig(start_lateral_m=3.0)
    with pytest.raises(ConfigError, match="step\\(\\) called without a running episode"):
        DrivingEnv().step(np.zeros(2, np.float32))
