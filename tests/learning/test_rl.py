"""RL training pieces: the exported actor equals the SB3 policy, cloning learns, PPO resumes
from its checkpoint with the current config, snapshots are scored and the best ships (the
cloned policy on a tie), and the budget and log survive a restart."""
import json
import time
from dataclasses import replace

import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv

from adverse_ros.drivers.rl import load_actor, observation_tensors
from adverse_ros.envs.driving import make_env
from adverse_ros.learning.dataset import write_shard
from adverse_ros.learning.rl.cloning import CloningData, actor_loss, clone
from adverse_ros.learning.rl.policy import PPOConfig, actor_state, export_actor, make_ppo
from adverse_ros.learning.rl.evaluate import Cell
from adverse_ros.learning.rl.ppo import resume, train_ppo, trim_log
from adverse_ros.learning.rl.snapshots import SnapshotBook, SnapshotEvery, best
from adverse_ros.learning.rl.train import Budget
from adverse_ros.errors import ConfigError

TINY = PPOConfig(n_steps=16, batch_size=16, n_epochs=1)


@pytest.fixture(scope="module")
def vec():
    env = DummyVecEnv([make_env])
    yield env
    env.close()


@pytest.fixture(scope="module")
def model(vec):
    return make_ppo(vec, TINY, seed=0)


def test_exported_actor_gives_the_policy_deterministic_action(vec, tmp_path):
    model = make_ppo(vec, TINY, seed=1)
    with torch.no_grad():       # SB3 initialises action_net near 0; make the outputs O(1)
        model.policy.action_net.weight.normal_(0.0, 0.5)
    obs = vec.reset()
    path = export_actor(model, tmp_path / "rl.pt", {"stage": "test"})
    actor, meta = load_actor(path)
    want, _ = model.predict(obs, deterministic=True)                 # clipped to [-1, 1]
    with torch.no_grad():
        got = actor(*observation_tensors(obs["image"], obs["speed"][:, 0], obs["command"]))
    np.testing.assert_allclose(np.clip(got.numpy(), -1, 1), want, atol=2e-3)  # float16 file
    assert np.abs(want).max() > 0.05
    assert meta["stage"] == "test" and set(actor.state_dict()) == set(actor_state(model))


def _shards(tmp_path, n_episodes=4, frames=40):
    rng = np.random.default_rng(0)
    for e in range(n_episodes):
        img = rng.integers(0, 255, (frames, 88, 200, 3), dtype=np.uint8)
        bright = img[:, :, :100].mean(axis=(1, 2, 3)) > img[:, :, 100:].mean(axis=(1, 2, 3))
        write_shard(tmp_path / f"episode_{e:04d}.npz", images=img,
                    speed_mps=np.full(frames, 5.0), command=np.full(frames, 2),
                    steer=np.where(bright, 0.5, -0.5), throttle=np.full(frames, 0.4),
                    brake=np.zeros(frames), episode=np.full(frames, e))
    return CloningData([tmp_path])


def test_cloning_lowers_the_loss_and_touches_only_the_actor(model, tmp_path):
    data = _shards(tmp_path)
    assert data.images.shape == (160, 44, 100, 3)
    np.testing.assert_allclose(data.targets[:, 1], 0.4)
    idx = np.arange(len(data))
    with torch.no_grad():
        before = float(actor_loss(model.policy, *data.batch(idx)))
    critic = {k: v.clone() for k, v in model.policy.state_dict().items() if k.startswith("vf_")}
    hist = clone(model.policy, data, epochs=4, batch_size=32, progress=False)
    with torch.no_grad():
        after = float(actor_loss(model.policy, *data.batch(idx)))
    assert after < before
    assert len(hist["train_loss"]) == 4 and hist["val_frames"] > 0
    for k, v in critic.items():
        assert torch.equal(model.policy.state_dict()[k], v), k


def test_ppo_checkpoint_resumes_where_it_stopped_with_the_current_config(model, vec, tmp_path):
    ckpt, log = tmp_path / "ppo.zip", tmp_path / "episodes.jsonl"
    train_ppo(model, ckpt, log, time.monotonic() + 20.0, value_warmup_steps=16)
    assert ckpt.exists() and model.num_timesteps >= 16
    again = resume(ckpt, vec, replace(TINY, learning_rate=1e-5, clip_range=0.05))
    assert again.num_timesteps == model.num_timesteps
    for k, v in model.policy.state_dict().items():
        assert torch.equal(again.policy.state_dict()[k], v), k
    assert again.lr_schedule(1.0) == 1e-5 and again.clip_range(1.0) == 0.05


def test_a_snapshot_is_the_shipped_file_of_the_policy_and_scored(vec, tmp_path):
    model = make_ppo(vec, TINY, seed=2)
    book = SnapshotBook(tmp_path, cells=[Cell("town_a", "straight", "clear_noon")])
    every = SnapshotEvery(book, every=16, deadline=time.monotonic() + 120.0, meta={"stage": "t"})

    class StopInSecondRollout(BaseCallback):
        def _on_step(self) -> bool:
            return self.num_timesteps <= TINY.n_steps

    try:    # one update, then a snapshot at the next rollout's start; no update after it
        train_ppo(model, tmp_path / "ppo.zip", tmp_path / "episodes.jsonl",
                  time.monotonic() + 120.0, value_warmup_steps=0,
                  extra=(every, StopInSecondRollout()))
    finally:
        book.close()
    rows = book.rows()
    assert [r["timesteps"] for r in rows] == [16] and rows[0]["label"] == "ppo_16"
    assert rows[0]["score"]["cells"] == 1 and len(rows[0]["cells"]) == 1
    assert rows[0]["score"]["mean_return"] == pytest.approx(rows[0]["cells"][0]["return"])
    actor, meta = load_actor(rows[0]["weights"])
    assert meta["ppo_timesteps"] == 16 and meta["stage"] == "t"
    for k, v in actor_state(model).items():
        np.testing.assert_allclose(actor.state_dict()[k].numpy(), v.numpy(), atol=2e-3, rtol=2e-3)
    book.trim(15)
    assert book.rows() == []


def test_the_best_snapshot_ships_and_the_cloned_one_wins_ties():
    def row(label, clean, mean_return):
        return {"label": label, "score": {"clean": clean, "mean_return": mean_return}}
    assert best([row("bc", 12, 58.2), row("ppo_1", 12, 58.2), row("ppo_2", 11, 70.0)])["label"] == "bc"
    assert best([row("bc", 12, 58.2), row("ppo_1", 12, 58.3), row("ppo_2", 12, 58.25)])["label"] == "ppo_1"
    assert best([row("bc", 10, 58.2), row("ppo_1", 11, 20.0)])["label"] == "ppo_1"


def test_log_is_trimmed_to_the_checkpoint_and_the_budget_adds_up(tmp_path):
    log = tmp_path / "episodes.jsonl"
    log.write_text("".join(json.dumps({"timesteps": t}) + "\n" for t in (10, 20, 30)))
    trim_log(log, 20)
    assert [json.loads(ln)["timesteps"] for ln in log.read_text().splitlines()] == [10, 20]
    (tmp_path / "budget.json").write_text(json.dumps({"elapsed_s": 600.0}))
    b = Budget(tmp_path / "budget.json", minutes=30.0)
    assert b.deadline() - time.monotonic() == pytest.approx(1200.0, abs=5.0)
    assert b.elapsed() >= 600.0


def test_ppo_config_names_the_bad_field():
    with pytest.raises(ConfigError, match="clip_range=5"):
        PPOConfig(clip_range=5.0)


def test_a_run_folder_takes_one_training_at_a_time(tmp_path):
    from adverse_ros.learning.rl.lock import RunLock
    with RunLock(tmp_path):
        with pytest.raises(ConfigError, match="in use by another training"):
            RunLock(tmp_path).__enter__()
    assert not (tmp_path / "lock").exists()
    (tmp_path / "lock").write_text("999999999")             # a run that died
    with RunLock(tmp_path):
        assert (tmp_path / "lock").read_text() == str(__import__("os").getpid())



def test_runs_side_by_side_draw_each_run_in_both_panels(tmp_path):
    import cv2

    from adverse_ros.learning.rl.curves import plot_runs

    def run(limit_every):
        return [{"timesteps": 10 * i, "termination": "frame_limit" if i % limit_every == 0 else "goal",
                 "infraction_class": "safe"} for i in range(200)]
    png = plot_runs({"a": run(2), "b": run(50)}, tmp_path / "runs.png", window=20)
    img = cv2.imread(str(png))
    assert img.shape == (560, 700, 3)
    blue, orange = np.array([180, 119, 31]), np.array([14, 127, 255])    # BGR of C0, C1
    for colour in (blue, orange):
        hit = np.abs(img.astype(int) - colour).sum(axis=2) < 30
        for panel in (hit[:280], hit[280:]):          # a line across each panel, not a legend
            assert panel.any(axis=0).sum() > 300


def test_the_curves_command_redraws_runs_from_their_folders(tmp_path, capsys):
    from adverse_ros.learning.rl.curves import main

    for name, limit_every in (("a", 2), ("b", 50)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "episodes.jsonl").write_text("".join(
            json.dumps({"timesteps": 10 * i, "return": float(i), "length": 40,
                        "termination": "frame_limit" if i % limit_every == 0 else "goal",
                        "infraction_class": "safe"}) + "\n" for i in range(200)))
    (tmp_path / "a" / "snapshots.jsonl").write_text(json.dumps(
        {"label": "a2c_1000", "timesteps": 1000, "score": {"clean": 1, "cells": 12,
                                                           "mean_return": 3.0}}) + "\n")
    side = tmp_path / "runs.png"
    assert main(["runs", str(side), f"first={tmp_path / 'a'}", f"second={tmp_path / 'b'}",
                 "--window", "20"]) == 0
    assert main(["run", str(tmp_path / "a.png"), str(tmp_path / "a")]) == 0
    assert side.stat().st_size > 10_000 and (tmp_path / "a.png").stat().st_size > 10_000
    assert main(["runs", str(tmp_path / "c.png"), f"c={tmp_path / 'none'}"]) == 2
    assert "holds no episodes.jsonl" in capsys.readouterr().err
    assert not (tmp_path / "c.png").exists()


def test_a_traced_cell_gives_one_info_per_frame_whose_terms_add_up_to_the_row(vec):
    from adverse_ros.learning.rl.evaluate import run_cell
    env = vec.envs[0].unwrapped
    trace = []
    row = run_cell(env, lambda obs: np.array([0.0, 0.6], np.float32),
                   Cell("town_a", "straight", "clear_noon"), trace)
    assert [i["frame"] for i in trace] == list(range(1, row["frames"]))   # frame 0: the reset
    assert trace[-1]["termination"] == row["termination"]
    for k, v in row["terms"].items():
        assert sum(i["reward_terms"][k] for i in trace) == pytest.approx(v)
    assert sum(sum(i["reward_terms"].values()) for i in trace) == pytest.approx(row["return"])
