"""Render cost before and after frustum culling (world/culling.py) and the grass quad, over
the same recorded poses, and how many frames are bit-identical.

Poses: the expert drives every scenario of each --towns town in-process (before any clock).
Each pose is then rendered by three scenes of the same town showing the same route's tiles:
"before" (Scene(cull=False) with the grass the 12-triangle slab it was: every body drawn),
"culled, slab" (culling, the old grass) and "culled" (Scene as shipped: the grass a quad),
interleaved pose by pose in a rotating order; the minimum of
--repeats renders per pose is kept and the median over poses printed, wall and CPU
(process_time). --sizes picks the camera sizes: 200x88 (the graph's) and 84x84 (the RL
agent's env path, the same frustum squeezed).

Usage: python bench/culling.py [--towns carla_town01 town02 town_a] [--repeats 3] [--every 3]
                               [--sizes 200x88 84x84]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pybullet as p

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from adverse_ros.closed_loop import run_episode  # noqa: E402
from adverse_ros.drivers.expert import ExpertDriver  # noqa: E402
from adverse_ros.world.camera import Camera  # noqa: E402
from adverse_ros.world.scene import GRASS_RGBA, Scene  # noqa: E402
from adverse_ros.world.simulator import World  # noqa: E402
from render import timed  # noqa: E402

VARIANTS = ("before", "culled, slab", "culled")


def slab_grass(scene: Scene) -> Scene:
    """The scene with the grass as it was: a box 10 cm thick whose top lies 1 cm under the
    tiles (the quad hidden)."""
    c = scene.client
    c.changeVisualShape(scene.grass, -1, rgbaColor=[1, 1, 1, 0])
    x0, y0, x1, y1 = scene.town.network.bounds(margin_m=40.0)
    box = c.createVisualShape(p.GEOM_BOX, halfExtents=[(x1 - x0) / 2, (y1 - y0) / 2, 0.05],
                              rgbaColor=list(GRASS_RGBA))
    c.createMultiBody(baseMass=0, baseVisualShapeIndex=box,
                      basePosition=[(x0 + x1) / 2, (y0 + y1) / 2, -0.06])
    return scene


def camera_of(world: World, size: str) -> Camera:
    """The world's camera at WxH pixels, with the configured frustum (84x84 squeezes it
    as the env's gray84 path does)."""
    w, h = (int(v) for v in size.split("x"))
    cfg = world.camera.cfg
    cam = Camera(replace(cfg, width_px=w, height_px=h))
    cam.projection = world.camera.projection
    return cam


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--towns", nargs="+", default=["carla_town01", "town02", "town_a"])
    ap.add_argument("--repeats", type=int, default=3, help="renders per pose and variant")
    ap.add_argument("--every", type=int, default=3, help="use every n-th recorded pose")
    ap.add_argument("--sizes", nargs="+", default=["200x88", "84x84"])
    a = ap.parse_args()
    world = World()
    print(f"# python bench/culling.py {' '.join(sys.argv[1:])}; load average "
          f"{os.getloadavg()[0]:.1f}; min of {a.repeats} renders per pose, median over poses")
    print(f"{'town':<14}{'size':>8}{'poses':>7}{'bodies':>8}{'drawn':>7}{'before ms':>11}"
          f"{'culled, slab ms':>17}{'culled ms':>11}{'culled/before CPU':>19}{'identical':>11}")
    for town in a.towns:
        world.load_town(town)
        scenes = {"before": slab_grass(Scene(world.town, cull=False)),
                  "culled, slab": slab_grass(Scene(world.town)), "culled": Scene(world.town)}
        for size in a.sizes:
            cam = camera_of(world, size)
            t = {k: ([], []) for k in VARIANTS}
            same = frames = 0
            drawn, bodies = [], 0
            for sc in world.town.scenarios:
                r = run_episode(world, ExpertDriver(), town, sc)
                for s in scenes.values():
                    s.show_area(world.town.scenarios[sc].route.xy)
                for pose in [f.state.pose for f in r.frames][::a.every]:
                    k0 = frames % len(VARIANTS)
                    order = VARIANTS[k0:] + VARIANTS[:k0]
                    shots = {}
                    for k in order:
                        shots[k], wall, cpu = timed(
                            lambda: scenes[k].render(cam, pose, world.weather), a.repeats)
                        t[k][0].append(wall)
                        t[k][1].append(cpu)
                    frames += 1
                    same += all(np.array_equal(shots["culled"], shots[k]) for k in VARIANTS)
                    drawn.append(scenes["culled"].culler.cull(cam.frustum_planes(pose)))
                bodies = scenes["before"].culler.cull(None)
            ms = {k: 1000 * statistics.median(v[0]) for k, v in t.items()}
            cpu = {k: statistics.median(v[1]) for k, v in t.items()}
            print(f"{town:<14}{size:>8}{frames:>7}{bodies:>8}{statistics.median(drawn):>7.0f}"
                  f"{ms['before']:>11.2f}{ms['culled, slab']:>17.2f}{ms['culled']:>11.2f}"
                  f"{cpu['culled'] / cpu['before']:>19.2f}{f'{same}/{frames}':>11}")
        for s in scenes.values():
            s.close()
    world.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
