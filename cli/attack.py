"""run_graph.py attack: a resumable search for a physical attack through the real graph."""
from __future__ import annotations

import sys
from pathlib import Path

from adverse_ros.campaign import HIJACK_COMMANDS, OPTIMIZERS
from adverse_ros.objectives import OBJECTIVES
from adverse_ros.patterns import FAMILIES
from cli.common import (choice, episode_args, foxglove_arg, ros_session, start_foxglove,
                        start_graph)

NAME, HELP = "attack", "search for a physical attack (resumable)"


def add_arguments(a) -> None:
    episode_args(a)
    a.add_argument("--pattern-family", type=choice("pattern family", FAMILIES), default="two_lines")
    a.add_argument("--n-lines", type=int, default=3, help="lines of the n_lines family")
    a.add_argument("--objective", type=choice("objective", tuple(OBJECTIVES)),
                   default="abs_steer_diff")
    a.add_argument("--optimizer", type=choice("optimizer", OPTIMIZERS), default="bo")
    a.add_argument("--budget", type=int, default=20, help="attack episodes after the baseline")
    a.add_argument("--warmup", type=int, default=5, help="random episodes before BO")
    a.add_argument("--grid-resolution", type=int, default=5)
    a.add_argument("--hijack-command", type=choice("hijack command", tuple(HIJACK_COMMANDS)),
                   default="left")
    a.add_argument("--out", default=None, help="campaign folder (default runs/<scenario>-...)")
    foxglove_arg(a)


def run(args) -> int:
    from adverse_ros.campaign import AttackConfig, summary_table, trace_from_bag
    from adverse_ros.reports import attack_view, build_report, trajectories
    from adverse_ros.store import CampaignStore
    from adverse_ros.world.towns import load_town
    from cli.launcher import Graph
    from nodes.attacker_node import AttackerNode

    cfg = AttackConfig(args.scenario, args.town, args.weather, args.driver, args.pattern_family,
                       args.n_lines, args.objective, args.optimizer, args.budget, args.warmup,
                       args.grid_resolution, args.seed, args.hijack_command)
    out = args.out or f"runs/{args.town}-{args.scenario}-{args.driver}-{args.pattern_family}-" \
                      f"{args.objective}-{args.optimizer}-s{args.seed}"
    with Graph(verbose=args.verbose) as graph:
        print(f"graph on ROS_DOMAIN_ID={graph.domain}; campaign folder {out} "
              f"(rerun the same command to resume)", file=sys.stderr)
        start_graph(graph, args.town, args.driver, args.driver_timeout, injector=True)
        start_foxglove(graph, args.foxglove)
        with ros_session(graph, lambda: AttackerNode(cfg, out)) as node:
            summary = node.run_campaign(guard=graph.check)
    print(summary_table(summary))
    store = CampaignStore(f"{out}/campaign.sqlite")
    best, base = store.best(), store.baseline()
    if best is not None and base is not None:
        view = attack_view(store.bag_file(best), store.bag_file(base),
                           Path(out) / "best_attack_view.png")
        runs = {"baseline": trace_from_bag(store.bag_file(base)).xy,
                f"best attack #{best.index} ({best.infraction_class})":
                    trace_from_bag(store.bag_file(best)).xy}
        top = trajectories(args.town, runs, Path(out) / "trajectories.png",
                           load_town(args.town).scenarios[args.scenario].attack.corners(),
                           f"{args.town} {args.scenario}: {args.optimizer}, {args.objective}")
        print(f"wrote {view} and {top}")
    report = build_report([out])
    print(f"report: {report.html}")
    return 0
