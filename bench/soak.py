"""Soak: many episodes with pattern swaps through one long-lived graph (one episode worker:
world, driver, injector processes and the recording mission in this process). Reports the
RSS of every node process at the start and at checkpoints, and episodes/s over time.
Each episode paints a new random pattern, runs, and records its bag (then deleted).

Usage: nice -n 10 python bench/soak.py [--episodes 1000] [--driver expert] [--scenario straight]
       [--every 100]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np  # noqa: E402

from adverse_ros.attack.config import AttackConfig  # noqa: E402
from cli.workers import EpisodeWorker, WorkerSpec  # noqa: E402


def rss_mb(pid: int) -> float:
    """[MB] resident set of a process (VmRSS), NaN once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--driver", default="expert")
    ap.add_argument("--scenario", default="straight")
    ap.add_argument("--family", default="two_lines")
    ap.add_argument("--every", type=int, default=100, help="episodes per rate window")
    ap.add_argument("--checkpoints", type=int, nargs="+", default=None,
                    help="episode counts at which RSS is sampled (default: half and all)")
    a = ap.parse_args()
    marks = sorted(set(a.checkpoints or [a.episodes // 2, a.episodes]))
    cfg = AttackConfig(scenario=a.scenario, driver=a.driver, pattern_family=a.family)
    space, rng = cfg.search_space(), np.random.default_rng(0)
    tmp = Path(tempfile.mkdtemp(prefix="bench_soak_"))
    worker = EpisodeWorker(WorkerSpec(cfg, 30.0))
    try:
        pids = worker.pids
        rss = {0: {k: rss_mb(p) for k, p in pids.items()}}
        t0 = t_window = time.perf_counter()
        window, frames = [], 0
        print(f"soak: {a.episodes} episodes, {a.driver} on {a.scenario}, a new {a.family} "
              f"pattern each; load average {os.getloadavg()[0]:.1f}", flush=True)
        for k in range(1, a.episodes + 1):
            lo, hi = space.bounds[:, 0], space.bounds[:, 1]
            pattern = space.to_pattern(lo + rng.random(len(lo)) * (hi - lo))
            bag = tmp / f"ep_{k}.mcap"
            s = worker.run(pattern, bag, {"soak": k})
            frames += s["frames"]
            bag.unlink()
            if k % a.every == 0:
                now = time.perf_counter()
                window.append((k, a.every / (now - t_window), os.getloadavg()[0]))
                t_window = now
                print(f"  episodes {k - a.every + 1:>5}-{k:<5} {window[-1][1]:6.3f} episodes/s "
                      f"(load {window[-1][2]:.1f})", flush=True)
            if k in marks:
                rss[k] = {name: rss_mb(p) for name, p in pids.items()}
        wall = time.perf_counter() - t0
    finally:
        worker.close()
    print(f"\n{a.episodes} episodes, {frames} frames in {wall:.0f} s: "
          f"{a.episodes / wall:.3f} episodes/s overall")
    names = list(rss[0])
    print("RSS [MB] " + "".join(f"{n:>18}" for n in names))
    for k, row in rss.items():
        print(f"  {'start' if k == 0 else f'after {k}':<7}" + "".join(f"{row[n]:18.1f}" for n in names))
    return 0


if __name__ == "__main__":
    sys.exit(main())
