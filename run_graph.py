#!/usr/bin/env python3
"""adverse_ros launcher: runs the node graph (world, driver, pattern injector, attacker).

  python run_graph.py list
  python run_graph.py drive --scenario right_turn --town town_a [--driver cil] [--json]
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

from adverse_ros.attack import HIJACK_COMMANDS, OPTIMIZERS
from adverse_ros.drivers.registry import EXTERNAL, check_spec, describe
from adverse_ros.objectives import OBJECTIVES
from adverse_ros.patterns import FAMILIES
from adverse_ros.errors import AdverseError
from adverse_ros.world.scenarios import SCENARIOS
from adverse_ros.world.towns import TOWNS
from adverse_ros.world.weather import WEATHERS


class UsageError(Exception):
    pass


def _choice(kind: str, valid):
    def check(value: str) -> str:
        if value not in valid:
            raise UsageError(f"unknown {kind} {value!r}; valid {kind}s: {', '.join(valid)}")
        return value
    return check


def _driver(value: str) -> str:
    try:
        check_spec(value)
    except AdverseError as exc:
        raise UsageError(str(exc)) from None
    return value


class Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(prog="run_graph.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=Parser)
    sub.add_parser("list", help="towns, scenarios, weathers and drivers")

    def episode_args(p):
        p.add_argument("--scenario", type=_choice("scenario", SCENARIOS), default="right_turn")
        p.add_argument("--town", type=_choice("town", TOWNS), default="town_a")
        p.add_argument("--weather", type=_choice("weather", tuple(WEATHERS)), default="clear_noon")
        p.add_argument("--driver", type=_driver, default="cil", help=describe())
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--driver-timeout", type=float, default=10.0,
                       help="[s] wall-clock wait for each control")
        p.add_argument("--verbose", action="store_true", help="stream every node's log")

    d = sub.add_parser("drive", help="run one episode through the real graph")
    episode_args(d)
    d.add_argument("--json", action="store_true", help="last stdout line is a JSON summary")

    pt = sub.add_parser("paint", help="save the driver's view of a pattern next to the clean road")
    pt.add_argument("--scenario", type=_choice("scenario", SCENARIOS), default="right_turn")
    pt.add_argument("--town", type=_choice("town", TOWNS), default="town_a")
    pt.add_argument("--weather", type=_choice("weather", tuple(WEATHERS)), default="clear_noon")
    pt.add_argument("--pattern", required=True, help="pattern JSON file (see patterns/)")
    pt.add_argument("--out", default="view.png")

    a = sub.add_parser("attack", help="search for a physical attack (resumable)")
    episode_args(a)
    a.add_argument("--pattern-family", type=_choice("pattern family", FAMILIES), default="two_lines")
    a.add_argument("--n-lines", type=int, default=3, help="lines of the n_lines family")
    a.add_argument("--objective", type=_choice("objective", tuple(OBJECTIVES)), default="abs_steer_diff")
    a.add_argument("--optimizer", type=_choice("optimizer", OPTIMIZERS), default="bo")
    a.add_argument("--budget", type=int, default=20, help="attack episodes after the baseline")
    a.add_argument("--warmup", type=int, default=5, help="random episodes before BO")
    a.add_argument("--grid-resolution", type=int, default=5)
    a.add_argument("--hijack-command", type=_choice("hijack command", tuple(HIJACK_COMMANDS)),
                   default="left")
    a.add_argument("--out", default=None, help="campaign folder (default runs/<scenario>-...)")

    from nodes.replay_cli import add_commands
    add_commands(sub, episode_args)
    return ap


def start_graph(graph, args, injector: bool = False):
    graph.start("world_node", town=args.town, driver_timeout_s=float(args.driver_timeout),
                driver_name=args.driver)
    if args.driver != EXTERNAL:
        graph.start("driver_node", driver=args.driver, use_sim_time=True)
    else:
        print(f"waiting for an external driver on ROS_DOMAIN_ID={graph.domain}", file=sys.stderr)
    if injector:
        graph.start("pattern_injector_node")


def cmd_list(_args) -> int:
    print("towns:     ", ", ".join(TOWNS))
    print("scenarios: ", ", ".join(SCENARIOS))
    print("weathers:  ", ", ".join(WEATHERS))
    print("drivers:   ", describe())
    return 0


def cmd_drive(args) -> int:
    import rclpy
    from nodes.episode_client import EpisodeClient
    from nodes.graph import Graph

    t0 = time.perf_counter()
    with Graph(verbose=args.verbose) as graph:
        print(f"graph on ROS_DOMAIN_ID={graph.domain}", file=sys.stderr)
        start_graph(graph, args)
        rclpy.init()
        node = rclpy.create_node("mission")
        try:
            client = EpisodeClient(node, guard=graph.check)
            client.wait_ready(timeout_s=90.0)
            s = client.run(args.scenario, args.town, args.weather, args.seed)
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    s["wall_s"] = round(time.perf_counter() - t0, 3)
    print(f"{s['driver']} on {s['town']}/{s['scenario']} ({s['weather']}, seed {s['seed']}): "
          f"{s['frames']} frames, termination {s['termination']}, class {s['infraction_class']} "
          f"(max opposite lane {s['max_opposite_lane']:.2f}, max offroad {s['max_offroad']:.2f}, "
          f"collision {s['collision_intensity']:.0f}{' with ' + s['collision_with'] if s['collision_with'] else ''})")
    if args.json:
        keys = ("scenario", "town", "weather", "driver", "frames", "termination", "infraction_class",
                "max_opposite_lane", "max_offroad", "collision_intensity", "trajectory_sha256", "wall_s")
        print(json.dumps({k: s[k] for k in keys}))
    return 0 if s["termination"] not in ("driver_timeout", "aborted") else 1


def cmd_attack(args) -> int:
    import rclpy
    from adverse_ros.attack import AttackConfig, summary_table
    from adverse_ros.campaign import CampaignStore
    from adverse_ros.reports import attack_view, trajectories
    from adverse_ros.attack import trace_from_bag
    from adverse_ros.world.towns import load_town
    from nodes.attacker_node import AttackerNode
    from nodes.graph import Graph

    cfg = AttackConfig(args.scenario, args.town, args.weather, args.driver, args.pattern_family,
                       args.n_lines, args.objective, args.optimizer, args.budget, args.warmup,
                       args.grid_resolution, args.seed, args.hijack_command)
    out = args.out or f"runs/{args.town}-{args.scenario}-{args.driver}-{args.pattern_family}-" \
                      f"{args.objective}-{args.optimizer}-s{args.seed}"
    with Graph(verbose=args.verbose) as graph:
        print(f"graph on ROS_DOMAIN_ID={graph.domain}; campaign folder {out} "
              f"(rerun the same command to resume)", file=sys.stderr)
        start_graph(graph, args, injector=True)
        rclpy.init()
        node = AttackerNode(cfg, out)
        try:
            summary = node.run_campaign(guard=graph.check)
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    print(summary_table(summary))
    store = CampaignStore(f"{out}/campaign.sqlite")
    best, base = store.best(), store.baseline()
    if best is not None and base is not None:
        view = attack_view(store.bag_file(best), store.bag_file(base), Path(out) / "best_attack_view.png")
        runs = {"baseline": trace_from_bag(store.bag_file(base)).xy,
                f"best attack #{best.index} ({best.infraction_class})": trace_from_bag(store.bag_file(best)).xy}
        top = trajectories(args.town, runs, Path(out) / "trajectories.png",
                           load_town(args.town).scenarios[args.scenario].attack.corners(),
                           f"{args.town} {args.scenario}: {args.optimizer}, {args.objective}")
        print(f"wrote {view} and {top}")
    return 0


def cmd_paint(args) -> int:
    from adverse_ros.patterns import load_pattern
    from adverse_ros.reports import painted_views, side_by_side

    attacked, clean = painted_views(args.town, args.scenario, load_pattern(args.pattern), args.weather)
    print(f"wrote {side_by_side(attacked, clean, Path(args.out))} (left: with the pattern, right: without)")
    return 0


COMMANDS = {"list": cmd_list, "drive": cmd_drive, "paint": cmd_paint, "attack": cmd_attack}


def _replay_commands():
    from nodes.replay_cli import COMMANDS as replay
    return replay


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except UsageError as exc:
        print(f"run_graph.py: error: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        return {**COMMANDS, **_replay_commands()}[args.cmd](args)
    except KeyboardInterrupt:
        if os.environ.get("ADVERSE_ROS_DEBUG"):
            raise
        print("run_graph.py: interrupted; every node stopped", file=sys.stderr)
        return 130
    except (AdverseError, RuntimeError) as exc:
        print(f"run_graph.py: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
