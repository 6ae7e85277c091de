"""Env steps per second of the reward-trained agent's training (learning/rl/a2c.py: A2C on
gray84, the 9 actions, CARLA's reward) against stepping the same vectorised env with random
actions and no learner, for the actors as training builds them (``--caps actor``: a texture
cap above what their town's routes show) and with the world's default cap (``world``:
CARLA's Town01 then rebuilds a pybullet client every few episodes).

Usage: python bench/rl_train_speed.py [--steps 4000] [--envs 10] [--rounds 2]
           [--towns carla_town01,town_a] [--caps actor world] [--warmup 3000] [--threads 1]

Each (cap, round) builds --envs actor processes over --towns (by turns, as training), steps
them --warmup steps with random actions outside the clock (the tiles of most routes load
there), then times --steps env steps of random actions and --steps of A2C learning; building
the envs and the model, and the model's first update, are outside the clocks. Rounds
alternate the caps so load from other work falls on both alike; the load average is printed
beside each. Prints the median steps/s of each, and the hours the default step budget takes
at the learner's rate.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np  # noqa: E402
import torch  # noqa: E402

from adverse_ros.learning.rl.a2c import (START_SPREAD, TOWNS, A2CConfig, actor_config,  # noqa: E402
                                         make_a2c)
from adverse_ros.learning.rl.ppo import close_vec_env, make_vec_env  # noqa: E402
from adverse_ros.world.simulator import WorldConfig  # noqa: E402

BUDGET = 3_000_000


def env_only(vec, steps: int, rng) -> float:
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


def configs(towns: list[str], cap: str):
    built = [actor_config(t, START_SPREAD) for t in towns]
    return built if cap == "actor" else [replace(c, world=WorldConfig()) for c in built]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--envs", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--towns", type=lambda s: s.split(","), default=list(TOWNS))
    ap.add_argument("--caps", nargs="+", choices=("actor", "world"), default=["actor", "world"])
    ap.add_argument("--warmup", type=int, default=3000)
    ap.add_argument("--threads", type=int, default=1, help="torch threads of the learner "
                    "(a2c.train uses 1)")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    rates = {(cap, k): [] for cap in a.caps for k in ("env only", "A2C learn")}
    for r in range(a.rounds):
        for cap in a.caps:
            vec = make_vec_env(a.envs, r, configs(a.towns, cap))
            try:
                rng = np.random.default_rng(r)
                vec.reset()
                env_only(vec, a.warmup, rng)
                for name, seconds in (("env only", env_only(vec, a.steps, rng)),
                                      ("A2C learn", learner(vec, a.steps, r))):
                    rates[(cap, name)].append(a.steps / seconds)
                    print(f"round {r + 1} cap {cap:5s} {name:9s}: {a.steps / seconds:7.1f} "
                          f"steps/s (load {os.getloadavg()[0]:.2f})", flush=True)
            finally:
                close_vec_env(vec)
    for cap in a.caps:
        env_rate, learn_rate = (statistics.median(rates[(cap, k)]) for k in ("env only", "A2C learn"))
        print(f"| {a.envs} actors, {'+'.join(a.towns)}, cap {cap} | env only {env_rate:.1f} "
              f"steps/s | A2C learn {learn_rate:.1f} steps/s | {BUDGET:,} steps at the "
              f"learner's rate: {BUDGET / learn_rate / 3600:.1f} h |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
