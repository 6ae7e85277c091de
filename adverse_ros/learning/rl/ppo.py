"""PPO fine-tuning of the cloned policy on the driving env: vectorised over processes, capped
by wall clock, resumable from its last checkpoint, with a progress bar and an episode log.

What the policy learns here is what the reward pays for (``adverse_ros.envs.reward``): more
route progress at the target speed, nearer the lane centre, with fewer opposite-lane and
offroad frames and no collisions, from its own closed-loop states rather than the expert's.
For the first ``value_warmup_steps`` the actor is frozen and only the critic learns, so that
the first policy updates use advantages from a critic that has seen the cloned policy.
"""
from __future__ import annotations

import json
import os
import sys
import time
from functools import partial
from pathlib import Path

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor
from tqdm import tqdm

from ...envs.driving import EnvConfig, make_env
from .policy import PPOConfig, actor_parameters, ppo_hyperparameters


def make_vec_env(n_envs: int, seed: int, config: EnvConfig | list[EnvConfig] | None = None):
    """n_envs DrivingEnvs, one process each when n_envs > 1, with episode statistics; given a
    list of configs, env i takes config[i % len]."""
    configs = config if isinstance(config, list) else [config]
    factories = [partial(make_env, configs[i % len(configs)]) for i in range(n_envs)]
    vec = SubprocVecEnv(factories, start_method="forkserver") if n_envs > 1 else DummyVecEnv(factories)
    vec.seed(seed)
    return VecMonitor(vec)


def close_vec_env(vec) -> None:
    """Close a vec env, also one whose step a Ctrl-C or SIGTERM cut short: SB3's close would
    then wait for answers some workers already gave, for ever, so those workers are ended."""
    inner = vec.unwrapped
    if isinstance(inner, SubprocVecEnv) and inner.waiting and not inner.closed:
        for proc in inner.processes:
            proc.terminate()
        for proc in inner.processes:
            proc.join(10)
        for remote in inner.remotes:
            remote.close()
        inner.closed = True
    vec.close()


class EpisodeLog(BaseCallback):
    """Appends one JSON line per finished episode (timesteps, return, length, termination,
    class, scenario, weather) and shows a progress bar of timesteps against the wall clock."""

    def __init__(self, path: Path, deadline: float, value_warmup_steps: int):
        super().__init__()
        self.path, self.deadline, self.warmup = path, deadline, value_warmup_steps
        self.bar = None
        self.recent: list[float] = []
        self.update_t0, self.update_s = None, 0.0     # [s] the last policy update took

    def _on_training_start(self) -> None:
        left = max(self.deadline - time.monotonic(), 0.0)
        self.bar = tqdm(total=round(left), desc="ppo", unit="s", file=sys.stderr,
                        dynamic_ncols=True, bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s {postfix}")
        self.t0 = time.monotonic()

    def _on_rollout_start(self) -> None:
        if self.update_t0 is not None:
            self.update_s = time.monotonic() - self.update_t0

    def _on_rollout_end(self) -> None:
        self.update_t0 = time.monotonic()
        frozen = self.num_timesteps < self.warmup
        for p in actor_parameters(self.model):
            p.requires_grad_(not frozen)

    def _on_step(self) -> bool:
        for row in log_episodes(self.path, self.locals, self.num_timesteps):
            self.recent = (self.recent + [row["return"]])[-20:]
        self.bar.n = min(time.monotonic() - self.t0, self.bar.total)
        self.bar.set_postfix_str(f"steps {self.num_timesteps}"
                                 + (f" return(20) {sum(self.recent) / len(self.recent):.1f}"
                                    if self.recent else "")
                                 + (" [critic warm-up]" if self.num_timesteps < self.warmup else ""))
        # stop while there is still time for the update a finished rollout would start
        return time.monotonic() + 1.5 * self.update_s < self.deadline

    def _on_training_end(self) -> None:
        self.bar.close()


def log_episodes(path: Path, step_locals: dict, timesteps: int) -> list[dict]:
    """Append one JSON line per episode that ended in this vectorised step (timesteps,
    return, length, termination, class, town, scenario, weather); the rows."""
    rows = []
    for info, done in zip(step_locals["infos"], step_locals["dones"]):
        if not done or "episode" not in info:
            continue
        s = info.get("summary", {})
        rows.append({"timesteps": timesteps, "return": float(info["episode"]["r"]),
                     "length": int(info["episode"]["l"]), "termination": s.get("termination"),
                     "infraction_class": s.get("infraction_class"),
                     "town": s.get("town"), "scenario": s.get("scenario"),
                     "weather": s.get("weather")})
    if rows:
        with path.open("a") as fh:
            fh.writelines(json.dumps(r) + "\n" for r in rows)
    return rows


class ThreadsPerPhase(BaseCallback):
    """One torch thread while collecting rollouts (batch-of-n_envs forwards, which two
    threads slowed 3-10x on a loaded 2-core machine), ``update_threads`` for the update."""

    def __init__(self, update_threads: int):
        super().__init__()
        self.update_threads = update_threads

    def _on_rollout_start(self) -> None:
        torch.set_num_threads(1)

    def _on_rollout_end(self) -> None:
        torch.set_num_threads(self.update_threads)

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        torch.set_num_threads(self.update_threads)


class Checkpoint(BaseCallback):
    """Saves the model (atomically) after a rollout's update, i.e. at the start of the next
    rollout, once ``every_steps`` env steps have passed since the last save (0: after every
    update), and once more when training stops."""

    def __init__(self, path: Path, every_steps: int = 0):
        super().__init__()
        self.path, self.every, self.saved_at = path, every_steps, None

    def save(self) -> None:
        save_atomic(self.model, self.path)
        self.saved_at = self.model.num_timesteps

    def _on_rollout_start(self) -> None:
        if self.saved_at is None:
            self.saved_at = self.model.num_timesteps
        elif self.model.num_timesteps - self.saved_at >= max(self.every, 1):
            self.save()

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self.save()


def save_atomic(model, path: Path) -> None:
    """model.save to ``path`` by a rename, so an interrupted save leaves the old file."""
    tmp = path.with_name(path.stem + ".tmp.zip")
    model.save(tmp)
    os.replace(tmp, path)


def trim_log(path: Path, timesteps: int) -> None:
    """Drop log lines past a checkpoint's timesteps (they are run again on resume)."""
    if path.exists():
        rows = [ln for ln in path.read_text().splitlines()
                if ln.strip() and json.loads(ln)["timesteps"] <= timesteps]
        path.write_text("".join(r + "\n" for r in rows))


def train_ppo(model: PPO, checkpoint: Path, log_path: Path, deadline: float,
              value_warmup_steps: int, extra: tuple[BaseCallback, ...] = ()) -> PPO:
    """Run PPO until the deadline (time.monotonic()), checkpointing every rollout; extra
    callbacks run after the checkpoint (e.g. snapshots.SnapshotEvery)."""
    trim_log(log_path, model.num_timesteps)
    callbacks = CallbackList([EpisodeLog(log_path, deadline, value_warmup_steps),
                              ThreadsPerPhase(torch.get_num_threads()), Checkpoint(checkpoint),
                              *extra])
    if time.monotonic() < deadline:
        model.learn(total_timesteps=10 ** 8, callback=callbacks, reset_num_timesteps=False)
    return model


def resume(checkpoint: Path, env, cfg: PPOConfig) -> PPO:
    """Load a checkpoint to train on with cfg's hyper-parameters (the saved ones may differ)."""
    return PPO.load(checkpoint, env=env, device="cpu", **ppo_hyperparameters(cfg))
