"""Decal swaps: time per swap (composite into the road tiles under the patch + BMP + pybullet
texture loads) and memory after many swaps.

The canvas is painted into copies of the 512^2 road tiles under the patch (2-4 tiles), each
a new texture; pybullet never frees a texture, so the world starts a fresh pybullet client
once WorldConfig.max_texture_loads loads or max_texture_mb of texture memory are passed.
This bench measures swaps with that bound (the default) and without it.
Usage: python bench/decal.py [--swaps 400] [--scenario intersection_right] [--region ...]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from adverse_ros.patterns.families import family  # noqa: E402
from adverse_ros.patterns.canvas import render
from adverse_ros.world.simulator import World, WorldConfig  # noqa: E402


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def run(swaps: int, scenario: str, region: str, bounded: bool) -> dict:
    cfg = WorldConfig() if bounded else WorldConfig(max_texture_loads=10 ** 9,
                                                    max_texture_mb=1e9)
    world = World(cfg)
    world.reset("town_a", scenario, region=region)
    space = family("two_lines")
    rng = np.random.default_rng(0)
    canvases = [render(space.to_pattern(rng.uniform(space.bounds[:, 0], space.bounds[:, 1])))
                for _ in range(50)]
    world.set_decal(canvases[-1])                 # first paint: tiles read, texels listed
    rss0, times, tiles = rss_mb(), [], []
    for k in range(swaps):
        t = time.perf_counter()
        world.set_decal(canvases[k % len(canvases)])
        times.append(time.perf_counter() - t)
        tiles.append(len(world.scene._painted))
    out = {"median_ms": 1000 * statistics.median(times),
           "p99_ms": 1000 * float(np.percentile(times, 99)),
           "max_ms": 1000 * max(times), "rss0_mb": rss0, "rss_mb": rss_mb(),
           "tiles": statistics.mean(tiles)}
    world.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--swaps", type=int, default=400)
    ap.add_argument("--scenario", default="intersection_right")
    ap.add_argument("--region", default="", help="attack region ('' = the scenario's default)")
    a = ap.parse_args()
    print(f"{a.swaps} swaps of random two_lines canvases on town_a/{a.scenario} "
          f"({a.region or 'default region'}); load average {os.getloadavg()[0]:.1f}")
    print(f"{'texture bound':<26}{'tiles':>6}{'median ms':>10}{'p99 ms':>9}{'max ms':>9}"
          f"{'RSS start MB':>14}{'RSS end MB':>12}")
    for label, bounded in (("500 loads / 300 MB (default)", True), ("none", False)):
        r = run(a.swaps, a.scenario, a.region, bounded)
        print(f"{label:<26}{r['tiles']:>6.1f}{r['median_ms']:>10.2f}{r['p99_ms']:>9.1f}"
              f"{r['max_ms']:>9.0f}{r['rss0_mb']:>14.0f}{r['rss_mb']:>12.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
