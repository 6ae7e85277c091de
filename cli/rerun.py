"""run_graph.py rerun: closed loop, a recorded attack (scenario, seed, pattern from the bag's
metadata) against another driver in the full graph, recorded as a new bag."""
from __future__ import annotations

import sys
import time
from pathlib import Path

from adverse_ros.errors import ConfigError
from cli.common import graph_args, positive_int, ros_session, start_graph

NAME, HELP = "rerun", "closed loop: the recorded attack against another driver"


def add_arguments(c) -> None:
    c.add_argument("bag", help="episode .mcap, or a campaign folder (its top-k attacks)")
    graph_args(c, driver_required=True)
    c.add_argument("--top-k", type=positive_int("top-k"), default=3,
                   help="attacks of a campaign folder")
    c.add_argument("--successes", action="store_true",
                   help="of a campaign folder: its successful attacks only, strongest first")
    c.add_argument("--out", default=None, help="folder of the new bags; default "
                                               "<bag dir>/../rerun-<driver>/")


def run(args) -> int:
    import rclpy

    from adverse_ros.attack.rerun import classes_table, rerun_jobs
    from adverse_ros.recording.replay import default_out
    from cli.launcher import Graph
    from rosio.episode_runner import RosEpisodeRunner

    jobs = rerun_jobs(args.bag, args.driver, args.top_k, args.successes)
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
        start_graph(graph, towns[0], args.driver, args.driver_timeout, injector=True)
        with ros_session(graph, lambda: rclpy.create_node("rerun")) as node:
            runner = RosEpisodeRunner(node, jobs[0].config, guard=graph.check)
            for job, target in zip(jobs, targets):
                target.unlink(missing_ok=True)          # a previous rerun of this bag
                runner.cfg = job.config
                meta = {**job.metadata, "driver": args.driver, "rerun_of": str(job.bag)}
                s = runner.run(job.pattern, target, meta, job.command_override)
                rows.append((job.bag.name, job.objective, job.recorded_class,
                             s["infraction_class"]))
    print(classes_table(rows, "/".join(was), args.driver))
    print(f"wrote {len(rows)} bag(s) to {out} in {time.perf_counter() - t0:.1f} s")
    return 0
