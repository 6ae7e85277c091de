"""run_graph.py replay: republish recorded bags on the graph's ROS domain, with /clock, like
``ros2 bag play --clock``."""
from __future__ import annotations

import sys

from cli.common import foxglove_arg, number, ros_session, start_foxglove

NAME, HELP = "replay", "republish recorded bags (like ros2 bag play --clock)"
BAG_HELP = "episode .mcap, or a campaign folder (all complete bags, in name order)"
FOXGLOVE_WAIT_S = 15.0   # [s] for the bridge node to start and subscribe


def add_arguments(r) -> None:
    r.add_argument("bag", help=BAG_HELP)
    speed = r.add_mutually_exclusive_group()
    speed.add_argument("--rate", type=number("rate"), default=1.0,
                       help="recorded log time is divided by this (default 1.0)")
    speed.add_argument("--max", action="store_true", help="as fast as possible, in order")
    r.add_argument("--loop", action="store_true", help="play again until Ctrl-C")
    r.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics")
    r.add_argument("--wait-subscribers", type=number("seconds", strict=False), default=0.0,
                   metavar="S", help="[s] before playing, wait up to S for a subscriber on every topic")
    r.add_argument("--discovery", type=number("seconds", strict=False), default=2.0, metavar="S",
                   help="[s] before playing, wait until the subscribers already on the domain "
                        "matched, with discovery quiet for S (default 2; 0: publish at once)")
    foxglove_arg(r)


def run(args) -> int:
    from adverse_ros.recording.replay import Pace, episode_bags
    from cli.launcher import Graph
    from nodes.replay_node import ReplayNode, message_class, replay, topic_types

    bags = episode_bags(args.bag)
    for msgtype in topic_types(bags, args.topics).values():    # bad input fails before the graph
        message_class(msgtype)
    pace = Pace(None if args.max else args.rate)
    log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    # With a live viewer, wait (bounded) for the bridge's subscriptions so nothing is lost.
    wait_s = max(args.wait_subscribers, FOXGLOVE_WAIT_S) if args.foxglove else args.wait_subscribers
    with Graph() as graph:
        start_foxglove(graph, args.foxglove)
        log(f"replay on ROS_DOMAIN_ID={graph.domain} (attach with ROS_DOMAIN_ID={graph.domain} "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST); {len(bags)} bag(s), "
            f"{'max speed' if args.max else f'rate {args.rate:g}'}")
        with ros_session(graph, ReplayNode) as node:
            # On a domain the user chose, subscribers are expected; a fresh one is empty.
            n, dt = replay(node, bags, pace, args.topics, args.loop, wait_s, log,
                           args.discovery, expect_peers=graph.domain_requested)
    print(f"replayed {n} messages from {len(bags)} bag(s) in {dt:.2f} s")
    return 0
