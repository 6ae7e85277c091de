"""Env steps per second of the reward-trained agent's training (learning/rl/a2c.py: A2C on
gray84, the 9 actions, CARLA's reward) against stepping the same vectorised env with random
actions and no learner: what the learner costs on top of the env.

Usage: python bench/rl_train_speed.py [--steps 2000] [--envs 2] [--rounds 2] [--threads 1]

Both sides step the same VecEnv of --envs processes for --steps env steps in all, from the
same seed; building the envs and the model, and their first reset, are outside both clocks.
Rounds alternate the two so load from other work falls on both alike; the load average is
printed beside each round. Prints the median steps/s of each, their ratio, and the hours
2 million steps would take at the learner's rate.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np  # noqa: E402
import torch  # noqa: E402

from adverse_ros.learning.rl.a2c import A2CConfig, env_config, make_a2c  # noqa: E402
from adverse_ros.learning.rl.ppo import make_vec_env  # noqa: E402

BUDGET = 2_000_000


def env_only(vec, steps: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    vec.reset()
    t0 = time.perf_counter()
    for _ in range(steps // vec.num_envs):
        vec.step(rng.integers(0, 9, vec.num_envs))
    return time.perf_counter() - t0


def learner(vec, steps: int, seed: int) -> float:
    model = make_a2c(vec, A2CConfig(), seed)
    model.learn(total_timesteps=1)           # the first reset and update, outside the clock
    done = model.num_timesteps
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return (time.perf_counter() - t0) * steps / (model.num_timesteps - done)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--envs", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1, help="torch threads of the learner "
                    "(a2c.train uses 1)")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    vec = make_vec_env(a.envs, 0, env_config())
    rates: dict[str, list[float]] = {"env only": [], "A2C learn": []}
    try:
        for r in range(a.rounds):
            for name, run in (("env only", env_only), ("A2C learn", learner)):
                seconds = run(vec, a.steps, r)
                rates[name].append(a.steps / seconds)
                print(f"round {r + 1} {name:9s}: {a.steps / seconds:7.1f} steps/s "
                      f"(load {os.getloadavg()[0]:.2f})", flush=True)
    finally:
        vec.close()
    env_rate, learn_rate = (statistics.median(rates[k]) for k in ("env only", "A2C learn"))
    print(f"| {a.envs} env processes | env only {env_rate:.1f} steps/s | A2C learn "
          f"{learn_rate:.1f} steps/s | learner / env {learn_rate / env_rate:.2f}x | "
          f"{BUDGET:,} steps at the learner's rate: {BUDGET / learn_rate / 3600:.1f} h |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
