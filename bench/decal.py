"""Decal swaps: time per swap (compose + PNG + pybullet texture load) and memory after 2,000.

pybullet never frees a texture, so the world starts a fresh pybullet client after
WorldConfig.max_texture_loads loads. This bench measures both with and without that bound.
Usage: python bench/decal.py [--swaps 2000]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from adverse_ros.patterns import family, render  # noqa: E402
from adverse_ros.world.simulator import World, WorldConfig  # noqa: E402


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def run(swaps: int, max_loads: int) -> dict:
    world = World(WorldConfig(max_texture_loads=max_loads))
    world.reset("town_a", "right_turn")
    space = family("two_lines")
    rng = np.random.default_rng(0)
    canvases = [render(space.to_pattern(rng.uniform(space.bounds[:, 0], space.bounds[:, 1])))
                for _ in range(50)]
    rss0, times = rss_mb(), []
    for k in range(swaps):
        t = time.perf_counter()
        world.set_decal(canvases[k % len(canvases)])
        times.append(time.perf_counter() - t)
    out = {"median_ms": 1000 * statistics.median(times),
           "p99_ms": 1000 * float(np.percentile(times, 99)),
           "max_ms": 1000 * max(times), "rss0_mb": rss0, "rss_mb": rss_mb()}
    world.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--swaps", type=int, default=2000)
    a = ap.parse_args()
    print(f"{a.swaps} decal swaps on town_a/right_turn")
    print(f"{'texture bound':<22}{'median ms':>10}{'p99 ms':>9}{'max ms':>9}{'RSS start MB':>14}{'RSS end MB':>12}")
    for label, bound in (("500 loads (default)", 500), ("none", 10 ** 9)):
        r = run(a.swaps, bound)
        print(f"{label:<22}{r['median_ms']:>10.2f}{r['p99_ms']:>9.1f}{r['max_ms']:>9.0f}"
              f"{r['rss0_mb']:>14.0f}{r['rss_mb']:>12.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
