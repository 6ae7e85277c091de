"""The reward-trained agent (learning/rl/a2c.py): one step budget across runs, and the driver
its weights file makes acts as the trained policy does on the env's own frames."""
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from adverse_ros.contract import Observation
from adverse_ros.drivers import rl
from adverse_ros.drivers.a2c import CARLA_ACTIONS, A2CDriver
from adverse_ros.drivers.registry import make_driver
from adverse_ros.drivers.rl import controls_from_action
from adverse_ros.envs.driving import DrivingEnv
from adverse_ros.errors import ConfigError, WeightsError
from adverse_ros.learning.rl.evaluate import Cell

STRAIGHT = {"scenario": "straight", "weather": "clear_noon"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A run of 30 steps, then resumed to the same budget and to 60."""
    from adverse_ros.learning.rl import a2c

    run, docs = tmp_path_factory.mktemp("a2c"), tmp_path_factory.mktemp("docs")
    snaps = a2c.Snapshots(every=20, cells=(Cell("town_a", "straight", "clear_noon"),))
    results = [a2c.train(run, steps=s, minutes=5, n_envs=1, checkpoint_every=10, docs=docs,
                         snapshots=snaps) for s in (30, 30, 60)]
    return run, results


def test_a_run_keeps_one_step_budget_across_resumes(run):
    folder, (first, again, more) = run
    assert 30 <= first["env_steps"] < 35 and (folder / "a2c.zip").is_file()
    assert again["env_steps"] == first["env_steps"]           # budget spent: nothing more
    assert 60 <= more["env_steps"] < 65
    assert (more["reward"], more["actions"], more["observation"]) == ("carla-2017", "carla9",
                                                                      "gray84")
    with pytest.raises(ConfigError, match="a2c n_steps=0"):
        __import__("adverse_ros.learning.rl.a2c", fromlist=["A2CConfig"]).A2CConfig(n_steps=0)


def test_a_run_continues_only_with_the_reward_it_began_with(run):
    from adverse_ros.learning.rl import a2c

    folder, (_, _, more) = run
    with pytest.raises(ConfigError, match="learned from reward carla-2017, not "
                                          "carla-2017-lanes-level"):
        a2c.train(folder, steps=more["env_steps"] + 10, minutes=1, n_envs=1,
                  reward_kind="carla_level")
    with pytest.raises(ConfigError, match="reward 'sparse'; valid: carla, carla_level"):
        a2c.train(folder, steps=10, minutes=1, reward_kind="sparse")


def test_snapshots_are_scored_and_the_best_ships(run):
    folder, (first, again, more) = run
    steps = [s["timesteps"] for s in more["snapshots"]]
    assert steps == sorted(steps) and len(steps) >= 3 and steps[-1] == more["env_steps"]
    assert all(s["score"]["cells"] == 1 for s in more["snapshots"])
    top = max(more["snapshots"], key=lambda s: (s["score"]["clean"], s["score"]["mean_return"]))
    assert more["shipped"]["rule"] == "best" and more["shipped"]["score"] == top["score"]
    shipped = torch.load(folder / "rl_a2c.pt", weights_only=True)
    chosen = torch.load(folder / "snapshots" / f"a2c_{more['shipped']['timesteps']:07d}.pt",
                        weights_only=True)
    for k, v in chosen["state_dict"].items():
        assert torch.equal(shipped["state_dict"][k], v)
    assert shipped["meta"]["env_steps"] == more["shipped"]["timesteps"]
    assert shipped["meta"]["selection"]["label"] == more["shipped"]["label"]
    kept = {p.name for p in (folder / "snapshots").glob("*.pt")}          # the rest pruned
    assert kept == {f"a2c_{t:07d}.pt" for t in (more["shipped"]["timesteps"], steps[-1])}


def test_the_exported_driver_acts_as_the_policy_on_the_envs_frames(run):
    from stable_baselines3 import A2C

    from adverse_ros.learning.rl.a2c import env_config

    folder, _ = run
    model = A2C.load(folder / "a2c.zip", device="cpu")
    driver = A2CDriver(folder / "snapshots" / f"a2c_{model.num_timesteps:07d}.pt")   # the last
    assert driver.meta["env_steps"] >= 60 and driver.meta["stage"].startswith("A2C from reward")
    env = DrivingEnv(env_config(), render_mode="rgb_array")
    try:
        obs, _ = env.reset(seed=2, options=STRAIGHT)
        driver.reset()
        decided = 0
        for _ in range(12):
            tensors, _ = model.policy.obs_to_tensor(obs)
            with torch.no_grad():
                logits = model.policy.get_distribution(tensors).distribution.logits[0]
                ours = driver.agent(torch.from_numpy(obs["image"][None]).float() / 255.0,
                                    torch.tensor([[float(obs["speed"][0])]]),
                                    torch.nn.functional.one_hot(torch.tensor([obs["command"]]),
                                                                6).float())[0]
            np.testing.assert_allclose(ours - ours.mean(), logits - logits.mean(), atol=2e-2)
            control = driver.act(Observation(env.render(), float(obs["speed"][0]),
                                             int(obs["command"])))
            top2 = torch.topk(logits, 2).values
            if top2[0] - top2[1] > 0.05:                       # float16 weights: no near-ties
                assert control == controls_from_action(CARLA_ACTIONS[int(logits.argmax())])
                decided += 1
            obs, *_ = env.step(int(logits.argmax()))
        assert decided > 0
    finally:
        env.close()


def test_rl_drives_an_a2c_file_and_says_when_none_ships(run, tmp_path, monkeypatch):
    folder, _ = run
    monkeypatch.setattr(rl, "REWARD_WEIGHTS_FILE", tmp_path / "rl.pt")
    missing = re.escape(f"no policy trained from reward ships ({tmp_path / 'rl.pt'} is missing)")
    with pytest.raises(WeightsError, match=f"^{missing}: the behaviour-cloned one drives as "):
        make_driver("rl")
    (tmp_path / "rl.pt").write_bytes((folder / "rl_a2c.pt").read_bytes())
    d = make_driver("rl")
    assert isinstance(d, A2CDriver) and d.name == "rl"
    c = d.act(Observation(np.zeros((88, 200, 3), np.uint8), 0.0, 2))   # the contract's frame
    assert (c.steer, c.throttle - c.brake) in CARLA_ACTIONS


def test_its_model_card_names_the_algorithm_env_steps_and_reward(run, tmp_path):
    from adverse_ros.drivers.cards import card

    folder, (_, _, more) = run
    (tmp_path / "rl.pt").write_bytes((folder / "rl_a2c.pt").read_bytes())
    c = card("rl", tmp_path)
    assert c["arch"] == "a2c" and c["algorithm"] == "A2C from reward, from scratch"
    assert (c["training"]["env_steps"], c["training"]["reward"]) == (
        more["shipped"]["timesteps"], "carla-2017")
    assert (c["selection"]["label"], c["selection"]["cells"]) == (more["shipped"]["label"], 1)


def test_the_shipped_rl_weights_learned_from_reward_in_the_training_town_only():
    from adverse_ros.drivers.rl import REWARD_WEIGHTS_FILE

    assert REWARD_WEIGHTS_FILE.is_file() and REWARD_WEIGHTS_FILE.stat().st_size <= 25 * 2 ** 20
    blob = torch.load(REWARD_WEIGHTS_FILE, map_location="cpu", weights_only=True)
    meta = blob["meta"]
    assert blob["arch"] == "a2c" and meta["stage"] == "A2C from reward, from scratch"
    assert meta["reward"] == "carla-2017" and meta["env_steps"] >= 500_000
    assert not {"town_b", "town02"} & set(meta["towns"])      # the test towns never train
    assert isinstance(make_driver("rl"), A2CDriver)


def test_the_lanes_ablation_ships_as_its_own_driver_and_says_its_reward():
    from adverse_ros.drivers.cards import card

    d = make_driver("rl_lanes")
    assert isinstance(d, A2CDriver) and d.name == "rl_lanes"
    assert d.meta["reward"] == "carla-2017-lanes-level"          # not the paper's victim's
    assert make_driver("rl").meta["reward"] == "carla-2017"
    assert not {"town_b", "town02"} & set(d.meta["towns"])
    c = card("rl_lanes")
    assert c["training"]["reward"] == "carla-2017-lanes-level"
    assert c["selection"]["label"] == f"a2c_{d.meta['env_steps']}"


def test_the_learning_rate_anneals_to_zero_and_advantages_are_normalised(run):
    from stable_baselines3 import A2C

    from adverse_ros.learning.rl.a2c import A2CConfig, LinearToZero

    kw = A2CConfig().sb3()
    assert kw["learning_rate"] == LinearToZero(7e-4) and kw["normalize_advantage"] is True
    assert "anneal_lr" not in kw and A2CConfig(anneal_lr=False).sb3()["learning_rate"] == 7e-4
    folder, _ = run
    model = A2C.load(folder / "a2c.zip", device="cpu")        # the schedule survives a resume
    assert model.normalize_advantage is True
    assert [model.lr_schedule(p) for p in (1.0, 0.25, 0.0)] == pytest.approx([7e-4, 1.75e-4, 0.0])


def test_two_training_towns_split_the_actors_and_the_snapshot_cells():
    from dataclasses import replace

    from adverse_ros.learning.rl.evaluate import SNAPSHOT_CELLS, a2c_env_config, snapshot_cells
    from adverse_ros.learning.rl.ppo import make_vec_env

    cells = snapshot_cells(("carla_town01", "town_a"))
    assert len(cells) == 12 and {c.town for c in SNAPSHOT_CELLS} == {"town_a"}
    first = [c for c in cells if c.town == "carla_town01"]
    assert len(first) == 6 and all(c.weather == "clear_noon" and c.start_offset == (0.0, 0.0)
                                   for c in first)
    assert all(c.start_offset != (0.0, 0.0) for c in cells if c.town == "town_a")
    vec = make_vec_env(3, 0, [replace(a2c_env_config(t), start_spread=0.5) for t in ("town_a", "town_b")])
    try:
        assert [c.town for c in vec.get_attr("cfg")] == ["town_a", "town_b", "town_a"]
        assert {c.start_spread for c in vec.get_attr("cfg")} == {0.5}
    finally:
        vec.close()


def test_a_town01_actor_shows_every_route_without_rebuilding_its_client():
    from adverse_ros.envs.driving import route_names
    from adverse_ros.learning.rl.a2c import actor_config
    from adverse_ros.world.simulator import World, WorldConfig

    cfg = actor_config("carla_town01", 0.5)
    assert cfg.start_spread == 0.5 and cfg.world.max_texture_mb > WorldConfig.max_texture_mb
    assert actor_config("town_a", 0.0).world == WorldConfig()        # a small town: as before
    world = World(cfg.world)
    try:
        world.reset("carla_town01", "straight")
        scene = world.scene
        for name in route_names("carla_town01"):
            world.reset("carla_town01", name, route_name=name)
            assert world.scene is scene
        assert scene.texture_mb <= cfg.world.max_texture_mb
    finally:
        world.close()


def test_a_vec_env_closes_when_an_interrupt_cut_its_step_short(time_guard):
    from adverse_ros.learning.rl.evaluate import a2c_env_config
    from adverse_ros.learning.rl.ppo import close_vec_env, make_vec_env

    vec = make_vec_env(2, 0, a2c_env_config("town_a"))
    inner = vec.unwrapped
    vec.reset()
    inner.step_async(np.zeros(2, np.int64))
    inner.remotes[0].recv()                # one answer read, then Ctrl-C: SB3's close hangs
    close_vec_env(vec)
    assert inner.closed and not any(p.is_alive() for p in inner.processes)


def test_a_run_folder_moved_elsewhere_still_finds_its_snapshots(run, tmp_path):
    import json
    import shutil

    from adverse_ros.learning.rl.snapshots import SnapshotBook

    folder, _ = run
    logged = [json.loads(ln)["weights"] for ln in (folder / "snapshots.jsonl").read_text().splitlines()]
    assert logged and all(w.startswith("snapshots/") for w in logged)   # relative to the run
    moved = shutil.copytree(folder, tmp_path / "elsewhere")
    rows = SnapshotBook(moved).rows()
    assert [r["weights"] for r in rows] == [str(moved / w) for w in logged]
    assert Path(rows[-1]["weights"]).is_file()                         # kept by the prune
