"""run_graph.py attack: a resumable search for a physical attack through the real graph."""
from __future__ import annotations

import sys
from pathlib import Path

from adverse_ros.campaign import HIJACK_COMMANDS, OPTIMIZERS
from adverse_ros.objectives import OBJECTIVES
from adverse_ros.patterns import FAMILIES
from adverse_ros.world.regions import ANY, PATCH_RANGE_M, REGIONS_BY_KIND
from adverse_ros.world.scenarios import ATTACK_SCENARIOS, DECAL_SIZE_M
from cli.common import (choice, episode_args, foxglove_arg, number, ros_session,
                        start_foxglove, start_graph)

NAME, HELP = "attack", "search for a physical attack (resumable)"


def add_arguments(a) -> None:
    episode_args(a, ATTACK_SCENARIOS)
    names = sorted({n for kind in REGIONS_BY_KIND.values() for n in kind})
    a.add_argument("--region", type=choice("region", (*names, ANY)), default=None,
                   help=f"attack region ({', '.join(names)}; default: the scenario's own, see "
                        f"adverse_ros/world/regions.py); '{ANY}' searches over the scenario's regions")
    a.add_argument("--patch-m", type=number("patch size", PATCH_RANGE_M[0], strict=False),
                   default=DECAL_SIZE_M, help=f"[m] side of the square patch "
                   f"({PATCH_RANGE_M[0]:g}-{PATCH_RANGE_M[1]:g}; the canvas stays 200x200 px)")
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

    cfg = AttackConfig(scenario=args.scenario, town=args.town, weather=args.weather,
                       driver=args.driver, pattern_family=args.pattern_family,
                       n_lines=args.n_lines, objective=args.objective, optimizer=args.optimizer,
                       budget=args.budget, warmup=args.warmup,
                       grid_resolution=args.grid_resolution, seed=args.seed,
                       hijack_command=args.hijack_command, region=args.region or "",
                       patch_m=args.patch_m)
    region = args.region or cfg.regions[0]
    out = args.out or f"runs/{args.town}-{args.scenario}-{region}-{args.driver}-" \
                      f"{args.pattern_family}-{args.objective}-{args.optimizer}-s{args.seed}"
    with Graph(verbose=args.verbose) as graph:
        print(f"graph on ROS_DOMAIN_ID={graph.domain}; campaign folder {out} "
              f"(rerun the same command to resume)", file=sys.stderr)
        start_graph(graph, args.town, args.driver, args.driver_timeout, injector=True)
        start_foxglove(graph, args.foxglove)
        with ros_session(graph, lambda: AttackerNode(cfg, out)) as node:
            summary = node.run_campaign(guard=graph.check)
    print(summary_table(summary))
    store = CampaignStore(f"{out}/campaign.sqlite")
    best = _shown(store)
    base = None if best is None else store.baseline(best.region)
    if best is not None and base is not None:
        view = attack_view(store.bag_file(best), store.bag_file(base),
                           Path(out) / "best_attack_view.png")
        runs = {"baseline": trace_from_bag(store.bag_file(base)).xy,
                f"attack #{best.index} ({best.infraction_class})":
                    trace_from_bag(store.bag_file(best)).xy}
        patch = load_town(args.town).region(args.scenario, best.region, cfg.patch_m)
        top = trajectories(args.town, runs, Path(out) / "trajectories.png", patch.corners(),
                           f"{args.town} {args.scenario} ({best.region}): {args.optimizer}, "
                           f"{args.objective}")
        print(f"wrote {view} and {top}")
    report = build_report([out])
    print(f"report: {report.html}")
    return 0


def _shown(store):
    """The attack the pictures show: the best successful one, else the best by objective."""
    hits = [r for r in store.attacks() if r.success and r.objective is not None]
    return max(hits, key=lambda r: r.objective) if hits else store.best()
