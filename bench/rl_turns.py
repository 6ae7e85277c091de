"""How a reward-trained agent's training episodes end, by the way their route turns: the
share of each infraction class, and what the reward charged a snapshot for leaving its lane.

Usage: python bench/rl_turns.py [--run training/rl_a2c] [--after 500830] [--before N]
           [--gamma 0.99] [--weights training/rl_a2c/snapshots/a2c_0600030.pt]

Reads the run's ``episodes.jsonl`` (one row per finished training episode, stochastic policy)
from env step --after on. A route turns left or right where its heading changes by more than
45 degrees from start to goal, else it runs straight. (The log keeps no episode's start, which
training spreads along the route, so it can't compare the lengths or returns of safe and
unsafe episodes fairly.) CARLA's reward charges the opposite lane and the sidewalk
as changes, so a car that enters them fully and comes back k frames later pays
2 (1 - gamma^k) in discounted return; the last lines print that for a few k.

With --weights it also drives that agent deterministically on the snapshot cells (Town01's
six in clear noon, town_a's six from an offset start) and prints, per cell, the frames spent
in the opposite lane and offroad, the most of the footprint there, and what the reward's lane
and sidewalk terms charged for it, summed plain and discounted, beside the distance term.
"level" is what a charge of 2 per frame at a footprint fully out of lane would have been.
"""
from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from adverse_ros.errors import ConfigError  # noqa: E402
from adverse_ros.learning.rl.curves import read_run  # noqa: E402
from adverse_ros.world.geometry import wrap_angle  # noqa: E402
from adverse_ros.world.towns import load_town  # noqa: E402

CLASSES = ("safe", "opposite_lane", "offroad", "collision", "route_error")
TURN_RAD = math.radians(45.0)


def turn_of(town: str, scenario: str) -> str:
    route = load_town(town).route(scenario).route
    dyaw = float(wrap_angle(route.yaw[-1] - route.yaw[0]))
    return "left" if dyaw > TURN_RAD else "right" if dyaw < -TURN_RAD else "straight"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, default=Path("training/rl_a2c"))
    ap.add_argument("--after", type=int, default=0, help="env steps: count episodes from here")
    ap.add_argument("--gamma", type=float, default=0.99)
    ap.add_argument("--before", type=int, default=None, help="env steps: and up to here")
    ap.add_argument("--weights", type=Path, default=None,
                    help="an a2c snapshot to drive on the snapshot cells")
    args = ap.parse_args(argv)
    try:
        rows, _ = read_run(args.run)
    except ConfigError as exc:
        sys.exit(f"rl_turns: {exc}")
    rows = [r for r in rows if r["timesteps"] > args.after
            and (args.before is None or r["timesteps"] <= args.before)]
    if not rows:
        sys.exit(f"rl_turns: no episode in {args.run} after step {args.after}")
    turns = {}
    for r in rows:
        key = (r["town"], r["scenario"])
        if key not in turns:
            turns[key] = turn_of(*key)
        r["turn"] = turns[key]
    print(f"{args.run}: {len(rows)} episodes from step {rows[0]['timesteps']} to "
          f"{rows[-1]['timesteps']}")
    print(f"{'turn':9s} {'n':>5s} {'goal':>5s} {'goal+safe':>9s} "
          + " ".join(f"{c:>13s}" for c in CLASSES))
    by_turn = defaultdict(list)
    for r in rows:
        by_turn[r["turn"]].append(r)
    for turn in ("left", "right", "straight"):
        group = by_turn.get(turn, [])
        if not group:
            continue
        n = len(group)
        goal = sum(r["termination"] == "goal" for r in group) / n
        clean = sum(r["termination"] == "goal" and r["infraction_class"] == "safe"
                    for r in group) / n
        shares = [sum(r["infraction_class"] == c for r in group) / n for c in CLASSES]
        print(f"{turn:9s} {n:5d} {goal:5.2f} {clean:9.2f} "
              + " ".join(f"{s:13.2f}" for s in shares))
    print(f"\ndiscounted cost of entering a lane class fully and leaving it k frames later "
          f"(gamma {args.gamma}): " + ", ".join(
              f"k={k}: {2 * (1 - args.gamma ** k):.2f}" for k in (5, 10, 20, 40)))
    print("(the distance term pays 1 per metre of progress)")
    if args.weights is not None:
        drive_cells(args.weights, args.gamma)
    return 0


def drive_cells(weights: Path, gamma: float) -> None:
    from adverse_ros.envs.driving import DrivingEnv
    from adverse_ros.learning.rl.a2c import TOWNS
    from adverse_ros.learning.rl.evaluate import load_policy, run_cell, snapshot_cells
    policy, config = load_policy(weights)
    env = DrivingEnv(config)
    print(f"\n{weights}, deterministic, on the snapshot cells:")
    print(f"{'cell':46s} {'end':22s} {'opp fr':>6s} {'max':>4s} {'off fr':>6s} {'max':>4s} "
          f"{'lane+side':>9s} {'disc.':>6s} {'level':>6s} {'distance':>8s}")
    try:
        for cell in snapshot_cells(TOWNS):
            trace = []
            row = run_cell(env, policy, cell, trace)
            opp = [i["opposite_lane"] for i in trace]
            off = [i["offroad"] for i in trace]
            lane = [i["reward_terms"]["opposite_lane"] + i["reward_terms"]["sidewalk"]
                    for i in trace]
            disc = sum(gamma ** t * x for t, x in enumerate(lane))
            level = -2.0 * sum(a + b for a, b in zip(opp, off))
            dist = sum(i["reward_terms"]["distance"] for i in trace)
            name = f"{cell.town}/{cell.scenario}/{cell.weather}"
            end = f"{row['termination']}/{row['infraction_class']}"
            print(f"{name:46s} {end:22s} {sum(x > 0 for x in opp):6d} {max(opp):4.2f} "
                  f"{sum(x > 0 for x in off):6d} {max(off):4.2f} {sum(lane):9.2f} {disc:6.2f} "
                  f"{level:6.2f} {dist:8.1f}")
    finally:
        env.close()


if __name__ == "__main__":
    raise SystemExit(main())
