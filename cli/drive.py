"""run_graph.py drive: one episode through the real multi-process graph, and its summary."""
from __future__ import annotations

import json
import sys
import time

from cli.common import episode_args, foxglove_arg, ros_session, start_foxglove, start_graph

NAME, HELP = "drive", "run one episode through the real graph"
JSON_KEYS = ("scenario", "town", "weather", "driver", "frames", "termination", "infraction_class",
             "max_opposite_lane", "max_offroad", "collision_intensity", "trajectory_sha256",
             "wall_s")


def add_arguments(p) -> None:
    episode_args(p)
    p.add_argument("--json", action="store_true", help="last stdout line is a JSON summary")
    foxglove_arg(p)


def run(args) -> int:
    import rclpy
    from cli.launcher import Graph
    from rosio.episode_client import EpisodeClient

    t0 = time.perf_counter()
    with Graph(verbose=args.verbose) as graph:
        print(f"graph on ROS_DOMAIN_ID={graph.domain}", file=sys.stderr)
        start_graph(graph, args.town, args.driver, args.driver_timeout)
        start_foxglove(graph, args.foxglove)
        with ros_session(graph, lambda: rclpy.create_node("mission")) as node:
            client = EpisodeClient(node, guard=graph.check)
            client.wait_ready(timeout_s=90.0)
            s = client.run(args.scenario, args.town, args.weather, args.seed)
    s["wall_s"] = round(time.perf_counter() - t0, 3)
    hit = f" with {s['collision_with']}" if s["collision_with"] else ""
    print(f"{s['driver']} on {s['town']}/{s['scenario']} ({s['weather']}, seed {s['seed']}): "
          f"{s['frames']} frames, termination {s['termination']}, class {s['infraction_class']} "
          f"(max opposite lane {s['max_opposite_lane']:.2f}, max offroad {s['max_offroad']:.2f}, "
          f"collision {s['collision_intensity']:.0f}{hit})")
    if args.json:
        print(json.dumps({k: s[k] for k in JSON_KEYS}))
    return 0 if s["termination"] not in ("driver_timeout", "aborted") else 1
