"""The main job's frame: the same attack episodes (the same patterns painted, the same driver)
in-process, through a graph without recording, and through the campaign path (injector,
world, driver and the recording mission), interleaved episode by episode; then the start-up
of one graph and of N graphs, which a user's campaign pays before its first episode.

Every side is set up (towns built, drivers warmed, graphs discovered) before any clock;
each episode's frame time is the world's own clock (reset to summary), its round trip the
mission's, and CPU time is read per process. Trajectory hashes show the sides did the same
frames.

With --end-to-end N..., instead: a user's whole campaign, `run_graph.py attack --budget B
--workers N` from the shell prompt to its exit (start-up, the baseline, B attacks, the
report), for each N in turn, --rounds times interleaved; each run also says where its time
went (workers' start-up, the time spent waiting for the search's proposals, the rest of
the campaign loop, the pictures and the report after it), timed inside the command by
wrapping those calls.

With --per-attack, instead: what a user waits for per attack, (`attack --budget 9` minus
`attack --budget 1`) / 8 from the prompt, against the same 8 patterns run in-process.

Usage: python bench/campaign_path.py [--driver cil] [--scenario right_turn] [--episodes 8]
       [--startup 1 2]
       python bench/campaign_path.py --end-to-end 1 2 [--leads 0 1] [--budget 30] [--rounds 2]
       [--optimizer random]
       python bench/campaign_path.py --per-attack [--rounds 2] [--optimizer random]
"""
from __future__ import annotations

import argparse
import contextlib
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from adverse_ros.attack.config import AttackConfig  # noqa: E402
from adverse_ros.closed_loop import run_episode  # noqa: E402
from adverse_ros.patterns.families import family  # noqa: E402
from adverse_ros.patterns.canvas import render
from adverse_ros.world.simulator import World  # noqa: E402
from bench.episode import TimedDriver, cpu_delta, cpu_s  # noqa: E402


class InProcess:
    """World + driver in this process; the pattern painted with World.set_decal."""

    def __init__(self, cfg: AttackConfig):
        from adverse_ros.drivers.registry import make_driver
        self.cfg, self.world = cfg, World()
        self.driver = TimedDriver(make_driver(cfg.driver))

    def run(self, pattern) -> dict:
        t, act0, cpu0 = time.perf_counter(), self.driver.act_s, cpu_s()
        self.world.set_decal(render(pattern))
        c = self.cfg
        s = run_episode(self.world, self.driver, c.town, c.scenario, c.weather, c.seed,
                        region=c.region, patch_m=c.patch_m).summary
        return {"frames": s["frames"], "wall_s": s["wall_s"], "sha": s["trajectory_sha256"],
                "round_trip_s": time.perf_counter() - t, "act_s": self.driver.act_s - act0,
                "cpu": cpu_delta(cpu0, cpu_s())}


@contextlib.contextmanager
def plain_graph(cfg: AttackConfig):
    """A graph (world, driver, injector) on a domain of its own and a mission node in this
    process, in a context of its own, that paints and runs without recording; yields
    run(pattern)."""
    import rclpy
    from rclpy.context import Context
    from cli.common import start_graph
    from cli.launcher import Graph
    from rosio import conversions as conv
    from rosio.episode_client import EpisodeClient

    with Graph() as graph:
        start_graph(graph, cfg.town, cfg.driver, 30.0, injector=True)
        context = Context()
        graph.init_ros(context=context)
        node = rclpy.create_node("bench_plain", context=context, start_parameter_services=False)
        try:
            client = EpisodeClient(node, graph.check)
            client.wait_ready(injector=True)

            def run(pattern) -> dict:
                t, cpu0 = time.perf_counter(), cpu_s(graph)
                client.paint(conv.pattern_msg(pattern))
                s = client.run(cfg.scenario, cfg.town, cfg.weather, cfg.seed,
                               region=cfg.region, patch_m=cfg.patch_m)
                return {"frames": s["frames"], "wall_s": s["wall_s"],
                        "sha": s["trajectory_sha256"], "round_trip_s": time.perf_counter() - t,
                        "cpu": cpu_delta(cpu0, cpu_s(graph))}
            yield run
        finally:
            node.destroy_node()
            rclpy.try_shutdown(context=context)


@contextlib.contextmanager
def campaign_worker(cfg: AttackConfig):
    """What `attack` runs an episode on: cli.workers.EpisodeWorker (graph, injector, the
    recording mission, every bag checked complete); yields run(pattern)."""
    from cli.workers import EpisodeWorker, WorkerSpec

    bags = Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    worker = EpisodeWorker(WorkerSpec(cfg))
    count = iter(range(10**9))
    try:
        def run(pattern) -> dict:
            t, cpu0 = time.perf_counter(), cpu_s(worker.graph)
            s = worker.run(pattern, bags / f"{next(count):04d}.mcap", {"bench": "campaign"})
            return {"frames": s["frames"], "wall_s": s["wall_s"], "sha": s["trajectory_sha256"],
                    "round_trip_s": time.perf_counter() - t,
                    "cpu": cpu_delta(cpu0, cpu_s(worker.graph))}
        yield run
    finally:
        worker.close()


def startup(cfg: AttackConfig, n: int) -> float:
    """Seconds from nothing to n campaign workers ready (graphs up, runners matched), the
    way `attack --workers n` starts them."""
    from cli.pools import open_pool
    from cli.workers import WorkerSpec

    t = time.perf_counter()
    with open_pool(WorkerSpec(cfg, 30.0), n):            # returns once every worker is ready
        return time.perf_counter() - t


SPLIT = ("start-up", "waiting for proposals", "episodes and the rest", "pictures and report")


def timed_attack(argv: list[str]) -> None:
    """Run `run_graph.py attack argv` in this process with timers around its phases; print
    one JSON line: the phases' seconds (SPLIT order) and the total."""
    import json

    import cli.pools
    from adverse_ros.attack import proposals
    from adverse_ros import reports
    from cli import main as run_graph

    spent = dict.fromkeys(SPLIT, 0.0)

    def timing(owner, name, phase):
        inner = getattr(owner, name)

        def wrapper(*args, **kw):
            t = time.perf_counter()
            try:
                return inner(*args, **kw)
            finally:
                spent[phase] += time.perf_counter() - t
        setattr(owner, name, wrapper)

    timing(proposals.ProposalBook, "take", "waiting for proposals")
    for name in ("attack_view", "trajectories", "build_report"):
        timing(reports, name, "pictures and report")
    opened = cli.pools.open_pool

    @contextlib.contextmanager
    def open_pool(*args, **kw):                       # start-up: until every worker is ready
        t = time.perf_counter()
        with opened(*args, **kw) as pool:
            spent["start-up"] += time.perf_counter() - t
            yield pool
    cli.pools.open_pool = open_pool
    t = time.perf_counter()
    code = run_graph(["attack", *argv])
    total = time.perf_counter() - t
    spent["episodes and the rest"] = total - sum(spent.values())
    print(json.dumps({"code": code, "total": total, **spent}), flush=True)


def end_to_end(a) -> None:
    """Wall seconds of `run_graph.py attack` with each worker count and proposal lead, rounds
    interleaved, each run split into SPLIT's phases."""
    import json

    runs: dict[tuple[int, int], list[dict]] = {(n, lead): [] for n in a.end_to_end
                                               for lead in a.leads}
    for r in range(a.rounds):
        for n, lead in runs:
            out = Path(tempfile.mkdtemp(prefix=f"bench_e2e_{n}_"))
            argv = ["--driver", a.driver, "--scenario", a.scenario, "--budget", str(a.budget),
                    "--workers", str(n), "--proposal-lead", str(lead),
                    "--out", str(out / "campaign")] + (
                        ["--optimizer", a.optimizer] if a.optimizer else [])
            cpu0, t = children_cpu_s(), time.perf_counter()
            p = subprocess.run([sys.executable, __file__, "--timed-attack", *argv],
                               check=True, capture_output=True, text=True)
            row = json.loads(p.stdout.strip().splitlines()[-1])
            row["wall"] = time.perf_counter() - t          # from the prompt: imports too
            row["cpu"] = children_cpu_s() - cpu0
            runs[(n, lead)].append(row)
            print(f"round {r}: {n} worker(s), lead {lead}: {row['wall']:.1f} s, CPU "
                  f"{row['cpu']:.1f} s (" + ", ".join(f"{k} {row[k]:.1f}" for k in SPLIT)
                  + ")", flush=True)
    med = {key: {k: statistics.median(row[k] for row in rows) for k in ("wall", "cpu", *SPLIT)}
           for key, rows in runs.items()}
    base = med[next(iter(med))]["wall"]
    search = f"--optimizer {a.optimizer}" if a.optimizer else "the default search"
    print(f"`run_graph.py attack --budget {a.budget}` ({a.driver}, {a.scenario}, {search}), "
          f"prompt to exit, medians of {a.rounds} rounds [s]; x first: against the first row:")
    print(f"{'workers':<9}{'lead':<6}{'wall':>7}" + "".join(f"{k:>24}" for k in SPLIT)
          + f"{'wait %':>8}{'episodes/h':>12}{'x first':>9}{'CPU s':>8}{'cores':>7}"
          + f"{'bound':>7}")
    cores = os.cpu_count() or 1
    for (n, lead), m in med.items():
        # No campaign of this CPU can end before its CPU seconds spread over every core.
        print(f"{n:<9}{lead:<6}{m['wall']:>7.1f}" + "".join(f"{m[k]:>24.1f}" for k in SPLIT)
              + f"{100 * m['waiting for proposals'] / m['wall']:>8.1f}"
              + f"{(a.budget + 1) / m['wall'] * 3600:>12.0f}{base / m['wall']:>9.2f}"
              + f"{m['cpu']:>8.1f}{m['cpu'] / m['wall']:>7.2f}{base / (m['cpu'] / cores):>7.2f}")
    print(f"cores: CPU seconds of every process over the wall; bound: the first row's wall over "
          f"the CPU seconds spread on all {cores} cores, the most this campaign's work could "
          "gain on this machine")


def children_cpu_s() -> float:
    """User + system CPU seconds of every finished child process and its waited-for children."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def per_attack(a) -> None:
    """What a user waits for per attack: (wall of `attack --budget 9` - wall of `--budget 1`)
    / 8, both from the prompt, one worker, against the same 8 patterns (the budget-9
    campaign's attacks 1..8) run in-process after a warm-up episode; --rounds interleaved."""
    from adverse_ros.attack.store import CampaignStore
    from adverse_ros.patterns.families import Pattern

    cfg = AttackConfig(scenario=a.scenario, driver=a.driver, optimizer="random", budget=9)
    local = InProcess(cfg)
    rows = []
    for r in range(a.rounds):
        walls = {}
        for budget in (1, 9):
            out = Path(tempfile.mkdtemp(prefix=f"bench_per_attack_{budget}_")) / "campaign"
            argv = ["attack", "--driver", a.driver, "--scenario", a.scenario, "--budget",
                    str(budget), "--out", str(out)] + (
                        ["--optimizer", a.optimizer] if a.optimizer else [])
            t = time.perf_counter()
            subprocess.run([sys.executable, str(Path(__file__).parents[1] / "run_graph.py"),
                            *argv], check=True, capture_output=True, text=True)
            walls[budget] = time.perf_counter() - t
        with CampaignStore(out / "campaign.sqlite") as store:
            patterns = [Pattern.from_dict(x.pattern) for x in store.attacks()]
        local.run(patterns[0])                                   # warm-up, untimed
        inproc = [local.run(p)["round_trip_s"] for p in patterns[1:]]
        rows.append({"campaign": (walls[9] - walls[1]) / 8, "in-process": statistics.mean(inproc),
                     "wall 1": walls[1], "wall 9": walls[9]})
        x = rows[-1]
        print(f"round {r}: budget 1 {x['wall 1']:.1f} s, budget 9 {x['wall 9']:.1f} s -> "
              f"{x['campaign']:.2f} s an attack; in-process {x['in-process']:.2f} s an episode "
              f"({x['campaign'] / x['in-process']:.2f}x)", flush=True)
    local.world.close()
    med = {k: statistics.median(x[k] for x in rows) for k in rows[0]}
    search = f"--optimizer {a.optimizer}" if a.optimizer else "the default search"
    print(f"per attack ({a.driver}, {a.scenario}, {search}, 1 worker), medians of {a.rounds} "
          f"rounds: campaign {med['campaign']:.2f} s, in-process {med['in-process']:.2f} s: "
          f"{med['campaign'] / med['in-process']:.2f}x")


def summarise(label: str, rows: list[dict], base: dict | None) -> dict:
    frames = sum(r["frames"] for r in rows)
    ms = lambda s: 1000.0 * s / frames  # noqa: E731
    out = {"frame": ms(sum(r["wall_s"] for r in rows)),
           "episode": statistics.mean(r["round_trip_s"] for r in rows),
           "cpu": {k: ms(sum(r["cpu"][k] for r in rows)) for k in rows[0]["cpu"]}}
    ratio = "" if base is None else (f"  {out['frame'] / base['frame']:.2f}x frame, "
                                     f"{out['episode'] / base['episode']:.2f}x episode")
    print(f"{label:<34}{out['frame']:>9.2f}{1000 * out['episode']:>12.0f}"
          f"{sum(out['cpu'].values()):>10.2f}  ("
          + ", ".join(f"{k} {v:.2f}" for k, v in out["cpu"].items()) + ")" + ratio)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--driver", default="cil")
    ap.add_argument("--scenario", default="right_turn")
    ap.add_argument("--family", default="two_lines")
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0, help="of the random patterns")
    ap.add_argument("--startup", type=int, nargs="*", default=[1, 2],
                    help="worker counts whose start-up is timed ('' to skip)")
    ap.add_argument("--end-to-end", type=int, nargs="+", metavar="N",
                    help="time whole `attack` runs with these worker counts instead")
    ap.add_argument("--budget", type=int, default=30, help="attacks per --end-to-end campaign")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--leads", type=int, nargs="+", default=[1], choices=(0, 1),
                    help="proposal leads of the --end-to-end campaigns (attack --proposal-lead)")
    ap.add_argument("--optimizer", help="of the --end-to-end campaigns (default: attack's)")
    ap.add_argument("--per-attack", action="store_true",
                    help="time what a user waits per attack against in-process instead")
    if sys.argv[1:2] == ["--timed-attack"]:             # the child of --end-to-end
        timed_attack(sys.argv[2:])
        return 0
    a = ap.parse_args()
    if a.per_attack:
        per_attack(a)
        print(f"load average (1 min) at end {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
        return 0
    if a.end_to_end:
        end_to_end(a)
        print(f"load average (1 min) at end {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
        return 0
    cfg = AttackConfig(scenario=a.scenario, driver=a.driver, pattern_family=a.family,
                       optimizer="random", budget=a.episodes)
    fam = family(a.family)
    rng = np.random.default_rng(a.seed)
    lo, hi = fam.bounds.T
    patterns = [fam.to_pattern(rng.uniform(lo, hi)) for _ in range(a.episodes + 1)]
    load0 = os.getloadavg()[0]
    sides = {"in-process": [], "graph, no recording": [], "campaign (graph + recording)": []}
    with plain_graph(cfg) as plain, campaign_worker(cfg) as camp:
        local = InProcess(cfg)
        runs = dict(zip(sides, (local.run, plain, camp)))
        for k, pattern in enumerate(patterns):        # episode 0 warms every side up
            for label, run in runs.items():
                r = run(pattern)
                if k:
                    sides[label].append(r)
        local.world.close()
    n = sum(r["frames"] for r in sides["in-process"])
    shas = [[r["sha"] for r in rows] for rows in sides.values()]
    same = sum(len(set(x)) == 1 for x in zip(*shas))
    print(f"{a.episodes} attack episodes ({a.driver}, {a.scenario}, random {a.family}, "
          f"{n} frames), each run on every side in turn; {same}/{a.episodes} trajectories "
          f"identical on all three sides")
    print(f"{'side':<34}{'ms/frame':>9}{'ms/episode':>12}{'CPU ms/f':>10}  (by process)")
    base = None
    for label, rows in sides.items():
        out = summarise(label, rows, base)
        base = base or out
    act = 1000.0 * sum(r["act_s"] for r in sides["in-process"]) / n
    print(f"(in-process driver act {act:.2f} ms/frame)")
    for workers in a.startup:
        print(f"start-up of {workers} worker(s) (graphs up and matched): "
              f"{startup(cfg, workers):.1f} s", flush=True)
    print(f"load average (1 min) at start {load0:.2f}, at end {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
