"""The gymnasium driving env: the checker, the registered id and its render modes, the
gray84 observation path, seeding, reset options and the reward's signs."""
import warnings
from dataclasses import replace

import cv2
import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import RenderCollection

from adverse_ros.envs import ENV_ID
from adverse_ros.drivers.a2c import gray84, grayscale
from adverse_ros.drivers.rl import downsample
from adverse_ros.envs.driving import DrivingEnv, EnvConfig
from adverse_ros.errors import ConfigError
from adverse_ros.world.towns import TOWN_DIR
from adverse_ros.patterns.families import family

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


@pytest.mark.parametrize("render_mode, observation, frame_shape", [
    (None, "driver", None), ("rgb_array", "driver", (88, 200, 3)),
    ("rgb_array", "gray84", (84, 84, 3))])
def test_registered_id_in_each_render_mode_passes_check_env(render_mode, observation, frame_shape):
    e = gymnasium.make(ENV_ID, render_mode=render_mode, observation=observation)
    try:
        assert e.spec.id == ENV_ID and e.render_mode == render_mode
        assert e.metadata["render_modes"] == ["rgb_array"] and e.metadata["render_fps"] == 10
        check_env(e.unwrapped)
        with warnings.catch_warnings():      # "different from the unwrapped version": expected
            warnings.simplefilter("ignore", UserWarning)
            check_env(e)
        obs, _ = e.reset(seed=1)
        assert e.observation_space.contains(obs)
        e.step(e.action_space.sample())
        frame = e.render()
        if frame_shape is None:
            assert frame is None
        else:
            assert frame.shape == frame_shape and frame.dtype == np.uint8 and frame.any()
    finally:
        e.close()


def test_human_render_mode_is_refused_with_one_line():
    with pytest.raises(ConfigError, match="render_mode='human' is not supported"):
        gymnasium.make(ENV_ID, render_mode="human")
    with pytest.raises(ConfigError, match="render_mode='ansi'; valid"):
        DrivingEnv(render_mode="ansi")


def test_render_collection_keeps_one_frame_per_reset_and_step():
    # What a video recorder is fed (gymnasium's RecordVideo renders after reset and every
    # step; it needs moviepy, which pins pillow < 12): each frame the full camera image of its
    # own step (the observation is it downsampled 2x), a copy a later step does not overwrite.
    e = RenderCollection(gymnasium.make(ENV_ID, render_mode="rgb_array"))
    try:
        assert e.render_mode == "rgb_array_list"
        obs, _ = e.reset(seed=0, options=STRAIGHT)
        images = [obs["image"]]
        for _ in range(12):
            obs, *_ = e.step(np.array([0.0, 0.3], np.float32))
            images.append(obs["image"])
        frames = e.render()
        assert len(frames) == 13 and e.render() == []          # popped on render
        for frame, image in zip(frames, images):
            assert frame.shape == (88, 200, 3) and frame.dtype == np.uint8
            np.testing.assert_array_equal(downsample(frame), image)
        assert not np.array_equal(frames[0], frames[-1])       # the car moved
    finally:
        e.close()


def test_make_passes_config_fields_and_refuses_unknown_ones():
    e = gymnasium.make(ENV_ID, routes=["straight"], weathers=["sunset"])
    try:
        starts = {(i["scenario"], i["weather"]) for i in (e.reset(seed=s)[1] for s in range(4))}
        assert starts == {("straight", "sunset")}
    finally:
        e.close()
    with pytest.raises(ConfigError, match=r"unknown env arguments \['colour'\]"):
        gymnasium.make(ENV_ID, colour="red")
    with pytest.raises(ConfigError, match=r"env routes \['roundabout'\]"):
        EnvConfig(routes=("roundabout",))
    with pytest.raises(ConfigError, match="env observation='rgb'"):
        EnvConfig(observation="rgb")
    with pytest.raises(ConfigError, match="unknown town 'town_c'"):
        EnvConfig(town="town_c")
    by_path = EnvConfig(town=str(TOWN_DIR / "town01.json"), routes=("right_turn",))
    assert by_path.routes == ("right_turn",)                  # a town file is a town too


def test_grayscale_is_the_floor_of_the_channel_mean():
    img = np.random.default_rng(0).integers(0, 256, (7, 9, 3), dtype=np.uint8)
    np.testing.assert_array_equal(grayscale(img), np.floor(img.mean(axis=2)).astype(np.uint8))


def test_gray84_stacks_the_two_newest_frames_of_an_84px_render():
    gray = DrivingEnv(EnvConfig(observation="gray84"), render_mode="rgb_array")
    full = DrivingEnv(render_mode="rgb_array")
    try:
        obs, info = gray.reset(seed=0, options=STRAIGHT)
        full.reset(seed=0, options=STRAIGHT)
        assert obs["image"].shape == (2, 84, 84) and obs["image"].dtype == np.uint8
        np.testing.assert_array_equal(obs["image"][0], obs["image"][1])   # reset: both the first
        for _ in range(15):
            prev = obs["image"][0]
            obs, _, _, _, info = gray.step(np.array([0.0, 0.4], np.float32))
            full.step(np.array([0.0, 0.4], np.float32))
            np.testing.assert_array_equal(obs["image"][1], prev)
        frame = gray.render()
        assert frame.shape == (84, 84, 3)                  # rendered at 84 x 84, not resized
        np.testing.assert_array_equal(obs["image"][0], grayscale(frame))
        assert not np.array_equal(obs["image"][0], obs["image"][1])        # the car moved
        assert obs["distance_to_goal"][0] == pytest.approx(info["distance_to_goal_m"])
        assert gray.observation_space.contains(obs)
        # the 200 x 88 camera's frustum: close to its frame resized as the a2c driver resizes
        # the contract's image (a square 100-degree frustum differs by about 28 grey levels)
        resized = gray84(full.render())
        np.testing.assert_array_equal(resized, grayscale(
            cv2.resize(full.render(), (84, 84), interpolation=cv2.INTER_AREA)))
        assert np.abs(resized.astype(int) - obs["image"][0]).mean() < 12
    finally:
        gray.close()
        full.close()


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


def test_start_spread_draws_a_seeded_start_along_the_route():
    env = DrivingEnv(EnvConfig(start_spread=0.8, routes=("straight",)))
    try:
        goal = lambda seed: env.reset(seed=seed)[1]["distance_to_goal_m"]  # noqa: E731
        starts = [goal(s) for s in range(6)]
        assert starts[2] == goal(2)                                 # seeded
        assert max(starts) - min(starts) > 5.0                       # spread along the route
    finally:
        env.close()
    with pytest.raises(ConfigError, match="start_spread"):
        EnvConfig(start_spread=0.9)


@pytest.mark.parametrize("time_limit, flags", [("truncate", (False, True)),
                                               ("terminate", (True, False))])
def test_the_frame_limit_truncates_or_terminates_as_configured(time_limit, flags):
    from adverse_ros.learning.rl.evaluate import a2c_env_config

    cfg = replace(a2c_env_config("town_a"), routes=("straight",), time_limit=time_limit)
    env = DrivingEnv(cfg)
    try:
        env.reset(seed=0)
        terminated = truncated = False
        while not (terminated or truncated):
            _, _, terminated, truncated, info = env.step(5)         # full brake: it stops
        assert info["summary"]["termination"] == "frame_limit"
        assert (terminated, truncated) == flags
    finally:
        env.close()
    with pytest.raises(ConfigError, match="time_limit"):
        EnvConfig(time_limit="never")
