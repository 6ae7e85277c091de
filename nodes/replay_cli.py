"""run_graph.py replay | redrive | rerun: recorded episodes played again.

  replay BAG [--rate R | --max] [--loop] [--topics T ...] [--wait-subscribers S]
      republish a bag (or a campaign folder's bags) on the graph's ROS domain
  redrive BAG --driver NAME [--out PNG]
      open loop: the recorded frames into another driver, steering compared frame by frame
  rerun BAG --driver NAME [--top-k K] [--out DIR]
      closed loop: the same scenario, seed and pattern against another driver, new bag

BAG is one episode .mcap or a campaign folder. Wire in with ``add_commands(sub, episode_args)``
and ``COMMANDS``; errors are AdverseError subclasses with one-line messages.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from adverse_ros.drivers.registry import EXTERNAL, check_spec, describe
from adverse_ros.errors import AdverseError, ConfigError

REPLAY_HELP = "episode .mcap, or a campaign folder (all complete bags, in name order)"


def _positive(kind: str):
    def check(value: str) -> float:
        try:
            x = float(value)
        except ValueError:
            x = math.nan
        if not (math.isfinite(x) and x > 0):
            raise argparse.ArgumentTypeError(f"{kind} must be a number > 0, got {value!r}")
        return x
    return check


def _seconds(value: str) -> float:
    try:
        x = float(value)
    except ValueError:
        x = math.nan
    if not (math.isfinite(x) and x >= 0):
        raise argparse.ArgumentTypeError(f"seconds must be a number >= 0, got {value!r}")
    return x


def _driver(allow_external: bool):
    def check(value: str) -> str:
        try:
            check_spec(value)
        except AdverseError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        if value == EXTERNAL and not allow_external:
            raise argparse.ArgumentTypeError("redrive runs the driver in-process: the external "
                                             "driver is a separate node")
        return value
    return check


def _top_k(value: str) -> int:
    if not value.isdigit() or int(value) < 1:
        raise argparse.ArgumentTypeError(f"top-k must be an integer >= 1, got {value!r}")
    return int(value)


def add_commands(sub, episode_args=None) -> None:
    """Add replay, redrive and rerun to run_graph.py's subparsers. ``episode_args`` is not
    used: scenario, town, weather and seed come from the bag."""
    r = sub.add_parser("replay", help="republish recorded bags (like ros2 bag play --clock)")
    r.add_argument("bag", help=REPLAY_HELP)
    speed = r.add_mutually_exclusive_group()
    speed.add_argument("--rate", type=_positive("rate"), default=1.0,
                       help="recorded log time is divided by this (default 1.0)")
    speed.add_argument("--max", action="store_true", help="as fast as possible, in order")
    r.add_argument("--loop", action="store_true", help="play again until Ctrl-C")
    r.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics")
    r.add_argument("--wait-subscribers", type=_seconds, default=0.0, metavar="S",
                   help="[s] before playing, wait up to S for a subscriber on every topic")

    d = sub.add_parser("redrive", help="open loop: recorded frames into another driver")
    d.add_argument("bag", help=REPLAY_HELP)
    d.add_argument("--driver", type=_driver(False), required=True, help=describe())
    d.add_argument("--out", default=None, help="PNG (one bag) or folder (several); default "
                                               "<bag dir>/../redrive-<driver>/")

    c = sub.add_parser("rerun", help="closed loop: the recorded attack against another driver")
    c.add_argument("bag", help="episode .mcap, or a campaign folder (its top-k attacks)")
    c.add_argument("--driver", type=_driver(True), required=True, help=describe())
    c.add_argument("--top-k", type=_top_k, default=3, help="attacks of a campaign folder")
    c.add_argument("--out", default=None, help="folder of the new bags; default "
                                               "<bag dir>/../rerun-<driver>/")
    c.add_argument("--driver-timeout", type=_positive("driver timeout"), default=10.0,
                   help="[s] wall-clock wait for each control")
    c.add_argument("--verbose", action="store_true", help="stream every node's log")


def cmd_replay(args) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from adverse_ros.replay import Pace, episode_bags
    from nodes.graph import Graph
    from nodes.replay_node import ReplayNode, replay

    bags = episode_bags(args.bag)
    pace = Pace(None if args.max else args.rate)
    log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    with Graph() as graph:
        log(f"replay on ROS_DOMAIN_ID={graph.domain} (attach with ROS_DOMAIN_ID={graph.domain} "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST); {len(bags)} bag(s), "
            f"{'max speed' if args.max else f'rate {args.rate:g}'}")
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)   # Ctrl-C: KeyboardInterrupt
        node = None
        try:
            node = ReplayNode()
            n, dt = replay(node, bags, pace, args.topics, args.loop, args.wait_subscribers, log)
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    print(f"replayed {n} messages from {len(bags)} bag(s) in {dt:.2f} s")
    return 0


def cmd_redrive(args) -> int:
    from adverse_ros.bags import read_episode
    from adverse_ros.drivers.registry import make_driver
    from adverse_ros.replay import default_out, episode_bags, plot_redrive, redrive

    bags = episode_bags(args.bag)
    for b in bags:                       # bad bags fail before a driver is loaded
        read_episode(b)
    driver = make_driver(args.driver)
    if args.out and len(bags) == 1 and args.out.endswith(".png"):
        outs = [Path(args.out)]
    else:
        folder = Path(args.out) if args.out else default_out(args.bag, "redrive", args.driver)
        outs = [folder / f"{b.stem}.png" for b in bags]
    total, frames = 0.0, 0
    for b, png in zip(bags, outs):
        was = read_episode(b).metadata.get("driver", "recorded")
        res = redrive(b, driver)
        plot_redrive(res, png, (f"recorded ({was})", f"new ({args.driver})"),
                     f"{b.name}: L1 {res.l1:.4f}, mean |Δsteer| {res.mean_abs_diff:.4f}")
        total, frames = total + res.l1, frames + res.frames
        print(f"{b.name}: {res.frames} frames, {was} vs {args.driver}: L1 {res.l1:.6g}, "
              f"mean |Δsteer| {res.mean_abs_diff:.6g}; wrote {png}")
    if len(bags) > 1:
        print(f"all {len(bags)} bags: {frames} frames, L1 {total:.6g}, "
              f"mean |Δsteer| {total / max(frames, 1):.6g}")
    return 0


def _start_graph(graph, town: str, driver: str, timeout_s: float) -> None:
    """world, driver (unless external) and pattern injector, as run_graph.start_graph."""
    graph.start("world_node", town=town, driver_timeout_s=float(timeout_s), driver_name=driver)
    if driver != EXTERNAL:
        graph.start("driver_node", driver=driver, use_sim_time=True)
    else:
        print(f"waiting for an external driver on ROS_DOMAIN_ID={graph.domain}", file=sys.stderr)
    graph.start("pattern_injector_node")


def cmd_rerun(args) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from adverse_ros.replay import classes_table, default_out, rerun_jobs
    from nodes.attacker_node import RosEpisodeRunner
    from nodes.graph import Graph

    jobs = rerun_jobs(args.bag, args.driver, args.top_k)
    towns = sorted({j.config.town for j in jobs})
    if len(towns) > 1:
        raise ConfigError(f"the bags were recorded in several towns ({', '.join(towns)}); "
                          f"rerun them one at a time")
    out = Path(args.out) if args.out else default_out(args.bag, "rerun", args.driver)
    targets = [out / j.bag.name for j in jobs]
    if any(t.resolve() == j.bag.resolve() for t, j in zip(targets, jobs)):
        raise ConfigError(f"--out {out} would overwrite the recorded bags; pick another folder")
    was = sorted({j.metadata.get("driver", "?") for j in jobs})
    rows, t0 = [], time.perf_counter()
    with Graph(verbose=args.verbose) as graph:
        print(f"rerun on ROS_DOMAIN_ID={graph.domain}: {len(jobs)} episode(s) with driver "
              f"{args.driver}; new bags in {out}", file=sys.stderr)
        _start_graph(graph, towns[0], args.driver, args.driver_timeout)
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("rerun")
        try:
            runner = RosEpisodeRunner(node, jobs[0].config, guard=graph.check)
            for job, target in zip(jobs, targets):
                target.unlink(missing_ok=True)          # a previous rerun of this bag
                runner.cfg = job.config
                meta = {**job.metadata, "driver": args.driver, "rerun_of": str(job.bag)}
                s = runner.run(job.pattern, target, meta, job.command_override)
                rows.append((job.bag.name, job.objective, job.recorded_class, s["infraction_class"]))
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    print(classes_table(rows, "/".join(was), args.driver))
    print(f"wrote {len(rows)} bag(s) to {out} in {time.perf_counter() - t0:.1f} s")
    return 0


COMMANDS = {"replay": cmd_replay, "redrive": cmd_redrive, "rerun": cmd_rerun}
