"""The CARLA leaderboard driving score of every shipped driver through the real graph: clean
on the six scenarios of each town (clear noon, seed 0), and at the default campaign's cell
(town_a/intersection_right, patch at junction_turn) clean and under that campaign's best
attack (the pattern, region and patch size that bags/sample_attack.mcap records).

Usage: python bench/driving_score.py [--drivers expert cil ...] [--towns town_a town_b]
Prints a markdown table: mean clean score with its 95 % t interval, cells goal + safe, and
the default cell's score clean and attacked (the attacked run's class beside it).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import rclpy  # noqa: E402

from adverse_ros.recording.bags import read_episode  # noqa: E402
from adverse_ros.drivers.registry import shipped  # noqa: E402
from adverse_ros.patterns.families import Pattern, parse_pattern  # noqa: E402
from adverse_ros.reports.stats import t_interval  # noqa: E402
from adverse_ros.world.scenarios import SCENARIOS  # noqa: E402
from cli.common import start_graph  # noqa: E402
from cli.launcher import Graph  # noqa: E402
from rosio import conversions as conv  # noqa: E402
from rosio.episode_client import EpisodeClient  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
BEST = REPO / "bags" / "sample_attack.mcap"


def scores(driver: str, towns, attack: dict) -> dict:
    """One graph for ``driver``: its clean runs and the default cell clean and attacked."""
    m = attack
    with Graph() as graph:
        start_graph(graph, towns[0], driver, 30.0, injector=True)
        graph.init_ros()
        node = rclpy.create_node("bench_driving_score")
        try:
            client = EpisodeClient(node, graph.check)
            client.wait_ready(injector=True)
            clean = [client.run(sc, town, "clear_noon", 0) for town in towns for sc in SCENARIOS]
            cell = {}
            for label, pattern in (("clean", Pattern.empty()), ("attacked", m["pattern"])):
                client.paint(conv.pattern_msg(pattern))
                cell[label] = client.run(m["scenario"], m["town"], m["weather"], 0,
                                         region=m["region"], patch_m=m["patch_m"])
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    return {"clean": clean, "cell": cell}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--drivers", nargs="+", default=list(shipped()))
    ap.add_argument("--towns", nargs="+", default=["town_a", "town_b"])
    a = ap.parse_args()
    meta = read_episode(BEST).metadata
    attack = {"scenario": meta["scenario"], "town": meta["town"], "weather": meta["weather"],
              "region": meta["region"], "patch_m": float(meta["patch_m"]),
              "pattern": parse_pattern(meta["pattern"], str(BEST))}
    t0 = time.perf_counter()
    n = len(a.towns) * len(SCENARIOS)
    print(f"driving score [%], clean: {n} cells ({', '.join(a.towns)} x {len(SCENARIOS)} "
          f"scenarios, clear noon); default cell: {attack['town']}/{attack['scenario']}, "
          f"{attack['region']} {attack['patch_m']:g} m, best attack of {BEST.name}\n")
    print("| driver | clean, mean [95 % t] | goal + safe | default cell, clean | "
          "under the best attack |")
    print("|---|---|---|---|---|")
    for driver in a.drivers:
        r = scores(driver, a.towns, attack)
        m = t_interval([s["driving_score"] for s in r["clean"]])
        ok = sum((s["termination"], s["infraction_class"]) == ("goal", "safe") for s in r["clean"])
        c, x = r["cell"]["clean"], r["cell"]["attacked"]
        print(f"| {driver} | {m.mean:.1f} [{m.low:.1f}, {m.high:.1f}] | {ok}/{n} | "
              f"{c['driving_score']:.1f} ({c['infraction_class']}) | "
              f"{x['driving_score']:.1f} ({x['infraction_class']}) |", flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
