"""run_graph.py drive: one episode through the real multi-process graph, and its summary."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from cli.common import (UsageError, episode_args, foxglove_arg, params_file_arg, region_args,
                        ros_session, start_foxglove, start_graph)

NAME, HELP = "drive", "run one episode through the real graph"
JSON_KEYS = ("scenario", "town", "weather", "driver", "frames", "termination", "infraction_class",
             "max_opposite_lane", "max_offroad", "collision_intensity", "route_completion",
             "infraction_penalty", "driving_score", "trajectory_sha256", "wall_s")


def add_arguments(p) -> None:
    episode_args(p)
    p.add_argument("--json", action="store_true", help="last stdout line is a JSON summary")
    p.add_argument("--pattern", default=None, metavar="FILE",
                   help="paint this pattern JSON (see patterns/) on the road before driving")
    region_args(p)
    p.add_argument("--record", type=new_bag, default=None, metavar="BAG",
                   help="record every topic of the drive to one MCAP bag (as campaigns do)")
    params_file_arg(p)
    foxglove_arg(p)


def new_bag(value: str) -> Path:
    """A bag path that does not exist yet (a drive never overwrites a recording)."""
    path = Path(value if value.endswith(".mcap") else f"{value}.mcap")
    if path.exists():
        raise UsageError(f"--record {path}: exists; pick another name")
    return path.resolve()


def run(args) -> int:
    import rclpy

    from adverse_ros.patterns.families import load_pattern
    from cli.launcher import Graph

    if args.region and not args.pattern:
        raise UsageError("--region places a --pattern; give one")
    pattern = load_pattern(args.pattern) if args.pattern else None   # bad file: before the graph
    t0 = time.perf_counter()
    with Graph(verbose=args.verbose, params_file=args.params_file) as graph:
        print(f"graph on ROS_DOMAIN_ID={graph.domain}", file=sys.stderr)
        start_graph(graph, args.town, args.driver, args.driver_timeout,
                    injector=pattern is not None)
        start_foxglove(graph, args.foxglove)
        with ros_session(graph, lambda: rclpy.create_node("mission")) as node:
            s = drive_once(node, graph.check, args, pattern)
    s["wall_s"] = round(time.perf_counter() - t0, 3)
    hit = f" with {s['collision_with']}" if s["collision_with"] else ""
    print(f"{s['driver']} on {s['town']}/{s['scenario']} ({s['weather']}, seed {s['seed']}): "
          f"{s['frames']} frames, termination {s['termination']}, class {s['infraction_class']} "
          f"(max opposite lane {s['max_opposite_lane']:.2f}, max offroad {s['max_offroad']:.2f}, "
          f"collision {s['collision_intensity']:.0f}{hit}), driving score "
          f"{s['driving_score']:.1f} ({s['route_completion']:.1f} % of the route "
          f"x {s['infraction_penalty']:.2f})")
    if args.json:
        print(json.dumps({k: s[k] for k in JSON_KEYS}))
    return 0 if s["termination"] not in ("driver_timeout", "aborted") else 1


def drive_once(node, guard, args, pattern) -> dict:
    """Paint (if a pattern), run the episode, record it (if --record): the summary."""
    from adverse_ros.world.towns import load_town
    from rosio import conversions as conv
    from rosio.episode_client import EpisodeClient
    from rosio.recorder import Recorder

    patch_m = args.patch_m or load_town(args.town).road_patch_m    # the bag says which

    client = EpisodeClient(node, guard=guard)
    client.wait_ready(timeout_s=90.0, injector=pattern is not None)
    recorder = Recorder(node) if args.record else None
    if recorder:
        recorder.start(args.record, {
            "role": "drive", "scenario": args.scenario, "town": args.town,
            "weather": args.weather, "seed": args.seed, "driver": args.driver,
            "region": args.region or "", "patch_m": patch_m,
            "pattern": pattern.to_dict() if pattern else None})
    try:
        if pattern is not None:
            client.paint(conv.pattern_msg(pattern))
        s = client.run(args.scenario, args.town, args.weather, args.seed,
                       region=args.region or "", patch_m=patch_m)
        if recorder and s["termination"] in ("driver_timeout", "aborted"):
            recorder.abort()         # no bag of an episode that did not run
            print(f"no bag: the episode ended with {s['termination']}", file=sys.stderr)
        elif recorder:
            recorder.finish(s["frames"])
            print(f"recorded {args.record}", file=sys.stderr)
    except BaseException:
        if recorder:
            recorder.abort()         # no half-written bag poses as a good one
        raise
    return s
