"""Env steps per second of the gymnasium driving env: the bare world, the env in-process,
and the env vectorised over 2 processes (SB3 SubprocVecEnv), as PPO trains it.

Usage: python bench/env.py [--steps 600] [--seed 0]
All three drive the same episodes: env i of the vector is seeded seed + i and each side runs
steps / 2 steps of env 0 and of env 1, with the same constant action (steer 0, throttle 0.3;
episodes that end are reset). Construction and the first reset are outside every clock.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np  # noqa: E402

from adverse_ros.drivers.rl import controls_from_action  # noqa: E402
from adverse_ros.envs.driving import DrivingEnv, make_env  # noqa: E402

ACTION = np.array([0.0, 0.3], np.float32)


def in_process(steps: int, seed: int) -> tuple[float, list]:
    """Seconds for steps/2 steps of each of two envs, one after the other; and the episodes'
    (scenario, weather) starts, to check that the other side drove the same ones."""
    seconds, starts = 0.0, []
    for i in range(2):
        env = DrivingEnv()
        _, info = env.reset(seed=seed + i)
        starts.append((info["scenario"], info["weather"]))
        t0 = time.perf_counter()
        for _ in range(steps // 2):
            _, _, term, trunc, _ = env.step(ACTION)
            if term or trunc:
                _, info = env.reset()
                starts.append((info["scenario"], info["weather"]))
        seconds += time.perf_counter() - t0
        env.close()
    return seconds, starts


def bare_world(steps: int, seed: int) -> float:
    """The same episodes driven on the World directly: no observation, reward or checks."""
    seconds = 0.0
    control = controls_from_action(ACTION)
    for i in range(2):
        env = DrivingEnv()              # only to draw the same episodes from the same seeds
        env.reset(seed=seed + i)
        world = env.world
        t0 = time.perf_counter()
        for _ in range(steps // 2):
            if world.step(control).done:
                env.reset()             # draws the next episode exactly as the env does
        seconds += time.perf_counter() - t0
        env.close()
    return seconds


def vectorised(steps: int, seed: int) -> float:
    from stable_baselines3.common.vec_env import SubprocVecEnv
    vec = SubprocVecEnv([partial(make_env) for _ in range(2)], start_method="forkserver")
    vec.seed(seed)
    vec.reset()
    actions = np.stack([ACTION, ACTION])
    t0 = time.perf_counter()
    for _ in range(steps // 2):
        vec.step(actions)
    seconds = time.perf_counter() - t0
    vec.close()
    return seconds


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    n = a.steps // 2 * 2
    print(f"{n} env steps per variant, load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    world_s = bare_world(n, a.seed)
    env_s, starts = in_process(n, a.seed)
    vec_s = vectorised(n, a.seed)
    print(f"episodes driven: {len(starts)} ({', '.join(f'{s}/{w}' for s, w in starts[:4])}, ...)")
    print("| variant | steps/s | ms/step |")
    print("|---|---|---|")
    for name, s in (("World.step alone (no observation, no reward)", world_s),
                    ("DrivingEnv, 1 env in-process", env_s),
                    ("DrivingEnv, SubprocVecEnv with 2 envs", vec_s)):
        print(f"| {name} | {n / s:.1f} | {1000 * s / n:.1f} |")
    print(f"env overhead over the world: {1000 * (env_s - world_s) / n:.2f} ms/step; "
          f"2 processes / 1: {env_s / vec_s:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
