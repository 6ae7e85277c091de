"""Attack campaigns through the real graph: where an episode's wall time goes, how many
episodes BO and random search need to find a first successful attack, and episodes/s with
1 and 2 workers (--scaling: the same campaign config, the workers' graphs started before
the clock, the rounds interleaved 1, 2, 1, 2, ...; medians).

Usage: python bench/campaign.py [--driver cil] [--budget 20] [--seeds 0 1 2] [--episodes 10]
       [--split-only] [--scaling [--rounds 2] [--workers 1 2]]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import rclpy  # noqa: E402

from adverse_ros.attack.config import AttackConfig  # noqa: E402
from adverse_ros.attack.campaign import Campaign  # noqa: E402
from adverse_ros.attack.table import episodes_to_first_success  # noqa: E402
from rosio.episode_runner import RosEpisodeRunner  # noqa: E402
from bench.episode import cpu_delta, cpu_s  # noqa: E402
from cli.common import start_graph  # noqa: E402
from cli.launcher import Graph  # noqa: E402


class TimedRunner:
    """Wraps the ROS runner and keeps each episode's phase timings and CPU time by process."""

    def __init__(self, inner, graph):
        self.inner, self.graph, self.rows = inner, graph, []

    def run(self, *args, **kw):
        t, cpu0 = time.perf_counter(), cpu_s(self.graph)
        s = self.inner.run(*args, **kw)
        self.rows.append({**self.inner.timing, "runner": time.perf_counter() - t,
                          "frames": s["frames"], "cpu": cpu_delta(cpu0, cpu_s(self.graph))})
        return s


def campaign(node, graph, cfg, out, stop_on_success=False):
    runner = TimedRunner(RosEpisodeRunner(node, cfg, graph.check), graph)
    t = time.perf_counter()
    c = Campaign(cfg, out, runner)
    c.run(progress=False, stop_on_success=stop_on_success)
    total = time.perf_counter() - t
    classes = [r.infraction_class for r in c.store.attacks()]
    return runner.rows, total, classes


def scaling(a) -> None:
    """Episodes/s of one campaign config on N workers (baseline + attacks), per round."""
    from cli.pools import open_pool
    from cli.workers import WorkerSpec

    cfg = AttackConfig(scenario=a.scenario, driver=a.driver, pattern_family=a.family,
                       objective=a.objective, optimizer="random", budget=a.episodes)
    tmp = Path(tempfile.mkdtemp(prefix="bench_scaling_"))
    rates: dict[int, list[float]] = {n: [] for n in a.workers}
    for r in range(a.rounds):
        for n in a.workers:
            with open_pool(WorkerSpec(cfg, 30.0), n) as pool:     # graphs up before the clock
                t = time.perf_counter()
                Campaign(cfg, tmp / f"r{r}-n{n}", pool=pool).run(progress=False)
                rates[n].append((cfg.budget + 1) / (time.perf_counter() - t))
            print(f"round {r}: {n} worker(s) {rates[n][-1]:.3f} episodes/s", flush=True)
    one = statistics.median(rates[a.workers[0]])
    print(f"\nepisodes/s ({a.driver}, {a.scenario}, {cfg.budget} attacks + baseline per "
          f"campaign, median of {a.rounds} rounds; load average {os.getloadavg()[0]:.1f})")
    for n in a.workers:
        med = statistics.median(rates[n])
        print(f"  {n} worker(s)  {med:6.3f}  ({med / one:.2f}x)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--driver", default="cil")
    ap.add_argument("--scenario", default="right_turn")
    ap.add_argument("--family", default="two_lines")
    ap.add_argument("--objective", default="abs_steer_diff")
    ap.add_argument("--budget", type=int, default=20)
    ap.add_argument("--episodes", type=int, default=10, help="episodes for the time split")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--split-only", action="store_true",
                    help="only the time split, not BO against random")
    ap.add_argument("--scaling", action="store_true", help="episodes/s with N workers")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    if a.scaling:
        scaling(a)
        return 0
    tmp = Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    with Graph() as graph:
        start_graph(graph, "town_a", a.driver, 30.0, injector=True)
        graph.init_ros()
        node = rclpy.create_node("bench_campaign")
        try:
            cfg = AttackConfig(scenario=a.scenario, driver=a.driver, pattern_family=a.family,
                               objective=a.objective, optimizer="random", budget=a.episodes)
            rows, total, _ = campaign(node, graph, cfg, tmp / "split")
            n = len(rows)                        # the baseline and the attacks
            mean = lambda k: statistics.mean(r[k] for r in rows)  # noqa: E731
            frames = statistics.mean(r["frames"] for r in rows)
            per_ep = total / n
            print(f"time per episode ({a.driver}, {a.scenario}, {n - 1} attacks + baseline, "
                  f"{frames:.0f} frames on average)")
            print(f"  frame loop (world: reset to summary)  {mean('world'):6.3f} s  "
                  f"({1000 * mean('world') / frames:.1f} ms/frame)")
            print(f"  paint (pattern -> injector -> world)  {mean('paint'):6.3f} s")
            print(f"  action round trip beyond the loop     {mean('episode') - mean('world'):6.3f} s")
            print(f"  recording finalised (fsync, rename)   {mean('finalize'):6.3f} s")
            other = per_ep - mean("runner")
            print(f"  objective from bag + store row        {other:6.3f} s")
            print(f"  per-episode overhead                  {per_ep - mean('world'):6.3f} s")
            print(f"  total                                 {per_ep:6.3f} s/episode "
                  f"({1 / per_ep:.2f} episodes/s)")
            cpu = {k: sum(r["cpu"][k] for r in rows) / sum(r["frames"] for r in rows)
                   for k in rows[0]["cpu"]}
            print(f"  CPU per frame of the runs (ms)        {1000 * sum(cpu.values()):6.2f}  ("
                  + ", ".join(f"{k} {1000 * v:.2f}" for k, v in cpu.items()) + ")")
            if a.split_only:
                return 0
            print(f"\nepisodes to the first successful attack ({a.scenario}, {a.family}, "
                  f"{a.objective}, budget {a.budget}; '-' = none)")
            print(f"{'seed':<6}{'random':>8}{'bo':>6}")
            for seed in a.seeds:
                found = {}
                for opt in ("random", "bo"):
                    cfg = AttackConfig(scenario=a.scenario, driver=a.driver, pattern_family=a.family,
                                       objective=a.objective, optimizer=opt, budget=a.budget,
                                       warmup=5, seed=seed)
                    _, _, classes = campaign(node, graph, cfg, tmp / f"{opt}-{seed}", True)
                    found[opt] = episodes_to_first_success(classes)
                show = lambda v: "-" if v is None else str(v)  # noqa: E731
                print(f"{seed:<6}{show(found['random']):>8}{show(found['bo']):>6}", flush=True)
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
