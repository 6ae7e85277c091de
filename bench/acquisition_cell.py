"""BO's acquisition presets on one real cell: the default campaign's (``make run``: CIL,
town_a, intersection_right, junction_turn, two_lines, abs_steer_diff, 8 random first),
seeds x budget attacks each, through the real graph (``run_graph.py attack --acquisition V
--seed S``, two workers by default, proposals one ahead). Campaigns resume: a folder
already complete is read, not run again.

Per preset: successes (attacks not safe) and distinct successful canvases per seed, first
success per seed, the wall of the campaigns it ran here, and the CPU a model proposal took
(the store's propose_s of BO's own proposals); then each preset against qlogei, the
default, with the run-level verdict of study/verdicts.py (seeds are the runs).

Usage: python bench/acquisition_cell.py [--seeds 5] [--budget 30] [--workers 2]
       [--variants qlogei logei qlogei_fewer] [--runs runs/acquisition_cell]
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from adverse_ros.attack.config import ACQUISITIONS  # noqa: E402
from adverse_ros.attack.store import CampaignStore  # noqa: E402
from adverse_ros.study.verdicts import compare, settle  # noqa: E402

sys.path.insert(0, str(REPO / "bench"))
from paper_setting import run_counts  # noqa: E402

DEFAULT = "qlogei"
CELL = ("--scenario", "intersection_right", "--region", "junction_turn", "--town", "town_a",
        "--driver", "cil", "--pattern-family", "two_lines", "--objective", "abs_steer_diff",
        "--optimizer", "bo", "--warmup", "8")            # the Makefile's RUN_ARGS


def campaign(folder: Path, variant: str, seed: int, budget: int, workers: int) -> float | None:
    """Run (or finish) one campaign; the wall [s] it took here, None if it was complete."""
    db = folder / "campaign.sqlite"
    if db.is_file():
        with CampaignStore(db) as store:
            if len(store.attacks()) >= budget:
                return None
    cmd = [sys.executable, str(REPO / "run_graph.py"), "attack", *CELL, "--acquisition", variant,
           "--seed", str(seed), "--budget", str(budget), "--workers", str(workers),
           "--out", str(folder)]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd[1:])}: exit {r.returncode}: {r.stderr.strip()[-400:]}")
    return time.perf_counter() - t0


def read(folder: Path) -> dict:
    with CampaignStore(folder / "campaign.sqlite") as store:
        attacks = store.attacks()
    return {**run_counts(attacks),
            "cpu": [r.propose_s for r in attacks if r.proposer == "bo" and r.propose_s]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--budget", type=int, default=30)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--variants", nargs="+", choices=sorted(ACQUISITIONS),
                    default=[DEFAULT, "logei", "qlogei_fewer"])
    ap.add_argument("--runs", type=Path, default=REPO / "runs" / "acquisition_cell")
    a = ap.parse_args(argv)
    walls_file = a.runs / "walls.json"
    a.runs.mkdir(parents=True, exist_ok=True)
    walls = json.loads(walls_file.read_text()) if walls_file.is_file() else {}
    data: dict[str, list[dict]] = {}
    for v in a.variants:
        for s in range(a.seeds):
            name = f"{v}-s{s}"
            wall = campaign(a.runs / name, v, s, a.budget, a.workers)
            if wall is not None:
                walls[name] = wall
                walls_file.write_text(json.dumps(walls, indent=1))
            data.setdefault(v, []).append(read(a.runs / name))
            print(f"{name}: {data[v][-1]['k']}/{data[v][-1]['n']} not safe", file=sys.stderr,
                  flush=True)
    print(f"default campaign cell, {a.seeds} seeds x {a.budget} attacks, {a.workers} worker(s)")
    print(f"{'preset':<13} {'not safe':<9} {'per seed':<20} {'distinct per seed':<20} "
          f"{'first success':<16} {'wall s/campaign':<16} proposal CPU s (mean, max)")
    for v, runs in data.items():
        ws = [walls[f"{v}-s{s}"] for s in range(a.seeds) if f"{v}-s{s}" in walls]
        cpu = [c for r in runs for c in r["cpu"]]
        pooled = f"{sum(r['k'] for r in runs)}/{sum(r['n'] for r in runs)}"
        print(f"{v:<13} {pooled:<9} {' '.join(str(r['k']) for r in runs):<20} "
              f"{' '.join(str(r['distinct']) for r in runs):<20} "
              f"{' '.join(str(r['first'] or '-') for r in runs):<16} "
              f"{statistics.mean(ws) if ws else float('nan'):<16.1f} "
              + (f"{statistics.mean(cpu):.2f}, {max(cpu):.2f}" if cpu else "-"))
    tests = {v: compare([(r["k"], r["n"]) for r in runs],
                        [(r["k"], r["n"]) for r in data[DEFAULT]])
             for v, runs in data.items() if v != DEFAULT and DEFAULT in data}
    print(f"not safe, preset - {DEFAULT}, points [run-level 95 %], Holm over {len(tests)}:")
    for (v, c), s in zip(tests.items(), settle(list(tests.values()))):
        print(f"  {v:<13} {c.diff:+6.1f} [{c.lo:+6.1f}, {c.hi:+6.1f}]  p(Holm) {s.p:.4f}  "
              f"{s.verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
