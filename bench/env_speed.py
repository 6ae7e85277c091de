"""Env steps per second of the driving env, before and after the cheap RL observation path:
observation "driver" (200 x 88 render, downsampled to 44 x 100 RGB: what the shipped bc_small
driver sees) against "gray84" (84 x 84 render, two stacked grey frames: CARLA's RL baseline
input), each in one process and in two (SB3 SubprocVecEnv, as training runs it).

Usage: python bench/env_speed.py [--steps 1200] [--rounds 3] [--scenario right_turn]
                                 [--weather sunset] [--seed 0]
Every configuration drives the same number of env steps (resets included; the two-process
ones step both envs steps / 2 times) on the same pinned scenario and weather with the same
constant action (steer 0, throttle 0.3). Rounds interleave the four configurations so load
from other work on the machine falls on all of them alike; the load average is printed beside
each round. Construction, process start and the first reset are outside every clock. The
one-process runs also print where the time goes (the world's own per-stage timers) and their
CPU time per step, which load from other work barely moves: 2000 / CPU ms is what two
processes could reach on two free cores, before IPC (the two-process runs print the main
process's share of that).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np  # noqa: E402

from adverse_ros.envs.driving import OBSERVATIONS, DrivingEnv, EnvConfig, make_env  # noqa: E402

ACTION = np.array([0.0, 0.3], np.float32)
STAGES = ("render", "weather", "metrics", "physics")


def one_process(cfg: EnvConfig, steps: int, seed: int) -> tuple[float, dict]:
    """(seconds for `steps` env steps, ms per step of each world stage, of the rest, and of
    this process's CPU time: the figure other work on the machine does not inflate)."""
    env = DrivingEnv(cfg)
    env.reset(seed=seed)
    env.world.timings.clear()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(ACTION)
        if term or trunc:
            env.reset()
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    ms = {k: 1000 * env.world.timings[k] / steps for k in STAGES}
    ms["env + resets"] = 1000 * seconds / steps - sum(ms.values())
    ms["total"] = 1000 * seconds / steps
    ms["CPU"] = 1000 * cpu / steps
    env.close()
    return seconds, ms


def two_processes(cfg: EnvConfig, steps: int, seed: int) -> tuple[float, float]:
    """(seconds for `steps` env steps, the main process's CPU ms per env step: the IPC and
    batching that compete with the two workers for the cores)."""
    from stable_baselines3.common.vec_env import SubprocVecEnv
    vec = SubprocVecEnv([partial(make_env, cfg) for _ in range(2)], start_method="forkserver")
    vec.seed(seed)
    vec.reset()
    actions = np.stack([ACTION, ACTION])
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps // 2):
        vec.step(actions)              # SubprocVecEnv resets an env whose episode ended
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    vec.close()
    return seconds, 1000 * cpu / steps


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=1200)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--scenario", default="right_turn")
    ap.add_argument("--weather", default="sunset")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    n = max(a.steps // 2 * 2, 2)
    configs = {obs: EnvConfig(routes=(a.scenario,), weathers=(a.weather,), observation=obs)
               for obs in OBSERVATIONS}
    print(f"{n} env steps per configuration and round, {a.rounds} rounds interleaved; "
          f"{a.scenario} / {a.weather}; {os.cpu_count()} cores")
    rates: dict[tuple[str, int], list[float]] = {}
    stages: dict[str, list[dict]] = {obs: [] for obs in configs}
    ipc: dict[str, list[float]] = {}
    for r in range(a.rounds):
        load0 = os.getloadavg()[0]
        for obs, cfg in configs.items():
            s, ms = one_process(cfg, n, a.seed)
            rates.setdefault((obs, 1), []).append(n / s)
            stages[obs].append(ms)
            s, main_ms = two_processes(cfg, n, a.seed)
            rates.setdefault((obs, 2), []).append(n / s)
            ipc.setdefault(obs, []).append(main_ms)
        print(f"round {r + 1}: load average {load0:.2f} -> {os.getloadavg()[0]:.2f}; "
              + ", ".join(f"{o}/{p}p {v[-1]:.0f}" for (o, p), v in rates.items()) + " steps/s")
    print("| observation | processes | steps/s median | min | max |")
    print("|---|---|---|---|---|")
    for (obs, procs), v in rates.items():
        print(f"| {obs} | {procs} | {statistics.median(v):.1f} | {min(v):.1f} | {max(v):.1f} |")
    print("one process, ms per env step (median over rounds; CPU = this process's CPU time):")
    columns = list(stages[OBSERVATIONS[0]][0])
    print("| observation | " + " | ".join(columns) + " | 2 free cores: steps/s |")
    print("|---|" + "---|" * (len(columns) + 1))
    for obs, runs in stages.items():
        med = {k: statistics.median(m[k] for m in runs) for k in runs[0]}
        # two processes, each with a core of its own, at this CPU cost (no IPC counted)
        print(f"| {obs} | " + " | ".join(f"{v:.2f}" for v in med.values())
              + f" | {2000 / med['CPU']:.0f} |")
    print("two processes, the main process's CPU per env step (median): "
          + ", ".join(f"{o} {statistics.median(v):.2f} ms" for o, v in ipc.items()))
    for procs in (1, 2):
        before, after = (statistics.median(rates[(o, procs)]) for o in OBSERVATIONS)
        print(f"{procs} process(es): gray84 / driver = {after / before:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
