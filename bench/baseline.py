"""Baseline (no attack) driving table through the real graph, as the README's model card.

Usage: python bench/baseline.py [--driver cil] [--towns ...] [--scenarios ...] [--weathers ...]
Prints one markdown table per weather: termination and infraction class per town x scenario,
with each cell's peak opposite-lane and offroad fractions. Clean with margin: goal,
safe, and both peaks at most half their class thresholds, so no cell flips on another CPU.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import rclpy  # noqa: E402

from adverse_ros.world.metrics import OFFROAD_THRESHOLD, OPPOSITE_LANE_THRESHOLD  # noqa: E402
from adverse_ros.world.scenarios import SCENARIOS  # noqa: E402
from adverse_ros.world.towns import TOWNS  # noqa: E402
from adverse_ros.world.weather import WEATHERS  # noqa: E402
from rosio.episode_client import EpisodeClient  # noqa: E402
from cli.launcher import Graph  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--driver", default="cil")
    ap.add_argument("--towns", nargs="+", default=list(TOWNS))
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--weathers", nargs="+", default=list(WEATHERS))
    a = ap.parse_args()
    t0 = time.perf_counter()
    clean = margin = total = 0
    with Graph() as graph:
        graph.start("world_node", driver_name=a.driver, driver_timeout_s=30.0)
        graph.start("driver_node", driver=a.driver, use_sim_time=True)
        graph.init_ros()
        node = rclpy.create_node("bench_baseline")
        try:
            client = EpisodeClient(node, graph.check)
            client.wait_ready()
            for weather in a.weathers:
                print(f"\n{a.driver}, {weather}\n")
                print("| scenario | " + " | ".join(a.towns) + " |")
                print("|---|" + "---|" * len(a.towns))
                for sc in a.scenarios:
                    cells = []
                    for town in a.towns:
                        s = client.run(sc, town, weather, 0)
                        ok = (s["termination"], s["infraction_class"]) == ("goal", "safe")
                        clean += ok
                        margin += ok and (s["max_opposite_lane"] <= OPPOSITE_LANE_THRESHOLD / 2
                                          and s["max_offroad"] <= OFFROAD_THRESHOLD / 2)
                        total += 1
                        hit = f", {s['collision_with']}" if s["collision_with"] else ""
                        cells.append(f"{s['termination']}, {s['infraction_class']} (opp "
                                     f"{s['max_opposite_lane']:.2f}, off {s['max_offroad']:.2f}{hit})")
                    print(f"| {sc} | " + " | ".join(cells) + " |", flush=True)
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    print(f"\n{clean}/{total} episodes goal + safe, {margin}/{total} with margin (peaks at most "
          f"half the class thresholds), {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
