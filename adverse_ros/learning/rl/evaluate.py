"""Deterministic evaluation of RL actors in-process, on the env: return, termination and
infraction class per (scenario, town, weather) cell, from the scenario's own start.

    python -m adverse_ros.learning.rl.evaluate runs/rl/bc_actor.pt weights/rl.pt

compares the cloned actor with the PPO-improved one on the same cells (the graph baseline,
bench/baseline.py --driver rl, is the reference table; this one adds the returns).
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import torch

from ...drivers.rl import load_actor, observation_tensors
from ...envs.driving import DrivingEnv
from ...world.scenarios import SCENARIOS
from ...world.towns import TOWNS
from ...world.weather import WEATHERS


@torch.inference_mode()
def run_cell(env: DrivingEnv, actor, town: str, scenario: str, weather: str) -> dict:
    obs, _ = env.reset(seed=0, options={"town": town, "scenario": scenario, "weather": weather,
                                        "start_offset": (0.0, 0.0)})
    total, terms, done = 0.0, {}, False
    while not done:
        action = actor(*observation_tensors(obs["image"][None], obs["speed"], [obs["command"]]))
        obs, r, term, trunc, info = env.step(action[0].numpy())
        total, done = total + r, term or trunc
        for k, v in info["reward_terms"].items():
            terms[k] = terms.get(k, 0.0) + v
    s = info["summary"]
    return {"town": town, "scenario": scenario, "weather": weather, "return": total,
            "terms": terms, "frames": s["frames"], "termination": s["termination"],
            "infraction_class": s["infraction_class"]}


def evaluate(weights: str, scenarios, towns, weathers) -> list[dict]:
    actor, _ = load_actor(weights)
    env = DrivingEnv()
    try:
        return [run_cell(env, actor, t, sc, w) for w in weathers for sc in scenarios for t in towns]
    finally:
        env.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m adverse_ros.learning.rl.evaluate")
    ap.add_argument("weights", nargs="+")
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--towns", nargs="+", default=list(TOWNS))
    ap.add_argument("--weathers", nargs="+", default=list(WEATHERS))
    ap.add_argument("--json", default=None, help="write every row here")
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    rows = {w: evaluate(w, a.scenarios, a.towns, a.weathers) for w in a.weights}
    print("| scenario | town | weather | " + " | ".join(a.weights) + " |")
    print("|---|---|---|" + "---|" * len(a.weights))
    for i, r in enumerate(rows[a.weights[0]]):
        cells = [f"{rows[w][i]['termination']}, {rows[w][i]['infraction_class']}, "
                 f"{rows[w][i]['return']:.1f}" for w in a.weights]
        print(f"| {r['scenario']} | {r['town']} | {r['weather']} | " + " | ".join(cells) + " |")
    for w in a.weights:
        clean = sum((r["termination"], r["infraction_class"]) == ("goal", "safe") for r in rows[w])
        terms = {k: np.mean([r["terms"].get(k, 0.0) for r in rows[w]]) for k in rows[w][0]["terms"]}
        print(f"{w}: {clean}/{len(rows[w])} goal + safe, mean return "
              f"{np.mean([r['return'] for r in rows[w]]):.2f}, mean frames "
              f"{np.mean([r['frames'] for r in rows[w]]):.1f}; mean per episode: "
              + ", ".join(f"{k} {v:.2f}" for k, v in terms.items()))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
