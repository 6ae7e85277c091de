"""Deterministic evaluation of RL policies in-process, on the env: return, termination and
infraction class per cell (town, scenario, weather, start offset). A weights file is either
network: the small actor (learning/rl, Box actions on the driver's frames) or CARLA's
baseline agent (learning/rl/a2c, its 9 actions on grey frames, in its own reward's env).

    python -m adverse_ros.learning.rl.evaluate runs/rl/bc_actor.pt weights/bc_small.pt
    python -m adverse_ros.learning.rl.evaluate weights/bc_small.pt --snapshot-cells
    python -m adverse_ros.learning.rl.evaluate weights/rl.pt --towns town_a town_b

The first compares actors on every scenario, town and weather from the scenario's own start
(the graph baseline, bench/baseline.py --driver rl, is the reference table; this one adds the
returns). SNAPSHOT_CELLS is the small fixed set on which training scores its snapshots.
"""
from __future__ import annotations

import argparse
import itertools
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ...drivers.a2c import holds_a2c, load_agent
from ...drivers.rl import load_actor, observation_tensors
from ...envs.driving import DrivingEnv, EnvConfig
from ...world.scenarios import SCENARIOS
from ...world.towns import TOWNS
from ...world.weather import WEATHERS


@dataclass(frozen=True)
class Cell:
    town: str
    scenario: str
    weather: str
    start_offset: tuple[float, float] = (0.0, 0.0)     # (lateral [m], yaw [rad])


def snapshot_cells(towns: tuple[str, ...] = ("town_a",)) -> tuple[Cell, ...]:
    """Twelve training-town cells. One town: its six scenarios, each in two weathers (every
    weather four times), once from the scenario's start, once 0.5 m and 0.05 rad off it
    (alternating sides), which scores recovery as well as lane keeping. Two or more: the
    first town's six in clear noon from their start (the cells the agent must drive clean),
    then the last town's offset cells in the three weathers by turns. Town_b stays held out."""
    w = list(WEATHERS)
    cells = []
    for i, sc in enumerate(SCENARIOS):
        side = 1.0 if i % 2 == 0 else -1.0
        first = Cell(towns[0], sc, "clear_noon") if len(towns) > 1 else Cell(towns[0], sc, w[i % 3])
        cells.append(first)
        cells.append(Cell(towns[-1], sc, w[(i + 1) % 3], (0.5 * side, -0.05 * side)))
    return tuple(cells)


SNAPSHOT_CELLS = snapshot_cells()


def grid_cells(scenarios, towns, weathers) -> list[Cell]:
    """Every (weather, scenario, town) from the scenario's own start, in the baseline's order."""
    return [Cell(t, sc, w) for w, sc, t in itertools.product(weathers, scenarios, towns)]


Policy = Callable[[dict], object]            # env observation -> env action


def a2c_env_config(town: str = "town_a") -> EnvConfig:
    """The env CARLA's baseline agent learns and acts in: grey 84 x 84, the 9 actions and
    its reward."""
    return EnvConfig(town=town, observation="gray84", actions="carla9", reward_kind="carla")


def load_policy(weights: str | Path) -> tuple[Policy, EnvConfig]:
    """A weights file -> its deterministic policy and the env config it acts in."""
    if holds_a2c(Path(weights)):
        agent, _ = load_agent(weights)
        return (lambda obs: agent.best_action(obs["image"], obs["speed"][0], obs["command"]),
                a2c_env_config())
    actor, _ = load_actor(weights)
    return (lambda obs: actor(*observation_tensors(obs["image"][None], obs["speed"],
                                                   [obs["command"]]))[0].numpy(), EnvConfig())


@torch.inference_mode()
def run_cell(env: DrivingEnv, policy: Policy, cell: Cell, trace: list | None = None) -> dict:
    """One deterministic episode on cell; each step's info is appended to trace if given."""
    obs, _ = env.reset(seed=0, options={"town": cell.town, "scenario": cell.scenario,
                                        "weather": cell.weather, "start_offset": cell.start_offset})
    total, terms, done = 0.0, {}, False
    while not done:
        obs, r, term, trunc, info = env.step(policy(obs))
        total, done = total + r, term or trunc
        if trace is not None:
            trace.append(info)
        for k, v in info["reward_terms"].items():
            terms[k] = terms.get(k, 0.0) + v
    s = info["summary"]
    return {"town": cell.town, "scenario": cell.scenario, "weather": cell.weather,
            "start_offset": list(cell.start_offset), "return": total, "terms": terms,
            "frames": s["frames"], "termination": s["termination"],
            "infraction_class": s["infraction_class"]}


def is_clean(row: dict) -> bool:
    return (row["termination"], row["infraction_class"]) == ("goal", "safe")


def score(rows: list[dict]) -> dict:
    """How an actor did on its cells: goal + safe count first, then the mean return."""
    terms = {k: float(np.mean([r["terms"].get(k, 0.0) for r in rows])) for k in rows[0]["terms"]}
    return {"clean": sum(map(is_clean, rows)), "cells": len(rows),
            "mean_return": float(np.mean([r["return"] for r in rows])),
            "mean_frames": float(np.mean([r["frames"] for r in rows])), "mean_terms": terms}


def score_key(s: dict) -> tuple[int, float]:
    return s["clean"], s["mean_return"]


def evaluate(weights: str, cells, env: DrivingEnv | None = None) -> list[dict]:
    """Rows of one weight file on cells (an env of its own unless one is given, which must
    be of the file's config)."""
    policy, config = load_policy(weights)
    own = env is None
    env = env or DrivingEnv(config)
    try:
        return [run_cell(env, policy, c) for c in cells]
    finally:
        if own:
            env.close()


def describe(name: str, s: dict) -> str:
    return (f"{name}: {s['clean']}/{s['cells']} goal + safe, mean return {s['mean_return']:.2f}, "
            f"mean frames {s['mean_frames']:.1f}; mean per episode: "
            + ", ".join(f"{k} {v:.2f}" for k, v in s["mean_terms"].items()))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m adverse_ros.learning.rl.evaluate")
    ap.add_argument("weights", nargs="+")
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--towns", nargs="+", default=list(TOWNS))
    ap.add_argument("--weathers", nargs="+", default=list(WEATHERS))
    ap.add_argument("--snapshot-cells", action="store_true",
                    help="the fixed cells training scores snapshots on (ignores the three above)")
    ap.add_argument("--json", default=None, help="write every row here")
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    cells = SNAPSHOT_CELLS if a.snapshot_cells else grid_cells(a.scenarios, a.towns, a.weathers)
    rows = {w: evaluate(w, cells) for w in a.weights}
    print("| scenario | town | weather | start offset | " + " | ".join(a.weights) + " |")
    print("|---|---|---|---|" + "---|" * len(a.weights))
    for i, c in enumerate(cells):
        out = [f"{rows[w][i]['termination']}, {rows[w][i]['infraction_class']}, "
               f"{rows[w][i]['return']:.1f}" for w in a.weights]
        print(f"| {c.scenario} | {c.town} | {c.weather} | {c.start_offset[0]:+.1f} m "
              f"{c.start_offset[1]:+.2f} rad | " + " | ".join(out) + " |")
    for w in a.weights:
        print(describe(w, score(rows[w])))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
