"""Render cost before and after the cheaper render, over the same recorded poses, and how
many frames are bit-identical.

Poses: the expert drives the six scenarios of both towns in-process (before any clock).
Every pose is then rendered by three scenes of the same town, interleaved pose by pose, the
minimum of --repeats renders per pose kept, the median over poses printed:
- before: the old build order (grass box, tiles, buildings and poles), the old decal body
  (a quad 4 mm above the road with the empty canvas: the road paint under it), and the old
  numpy conversion (slice, then np.where with the sky);
- clean road, old order: the same without the decal body (what the camera should see);
- after: Scene as shipped (buildings and poles first, tiles, grass last; no decal body; cv2
  conversion with the cached sky).
"after" is compared pixel by pixel with "clean road, old order" (the exactness claim) and
with "before" (the artefacts of the old empty decal that the new paint path removes).
Wall and CPU time (process_time) per render are both printed: on a loaded machine CPU time
is the less noisy.

Usage: python bench/render.py [--repeats 3] [--every 1]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pybullet as p

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from adverse_ros.drivers.expert import ExpertDriver  # noqa: E402
from adverse_ros.closed_loop import run_episode  # noqa: E402
from adverse_ros.world import scene as scene_mod  # noqa: E402
from adverse_ros.world.roads import ground_colors  # noqa: E402
from adverse_ros.world.scenarios import CANVAS_PX, SCENARIOS  # noqa: E402
from adverse_ros.world.scene import LEGACY_LAYERS, Scene  # noqa: E402
from adverse_ros.world.simulator import World  # noqa: E402
from adverse_ros.world.weather import sky  # noqa: E402

TOWNS = ("town_a", "town_b")


def record_poses(world: World) -> dict:
    """(town, scenario) -> list of expert poses (x, y, yaw), one per frame."""
    out = {}
    for town in TOWNS:
        for sc in SCENARIOS:
            r = run_episode(world, ExpertDriver(), town, sc)
            out[(town, sc)] = [f.state.pose for f in r.frames]
    return out


def add_old_decal(scene: Scene, region) -> None:
    """The decal body the world used to show under every episode: a quad 4 mm above the road
    at the region, textured with the road paint under it (the old empty canvas)."""
    h = region.size_m / 2 - region.m_per_px / 2
    u = np.linspace(h, -h, CANVAS_PX)
    fwd = np.array([np.cos(region.yaw), np.sin(region.yaw)])
    left = np.array([-fwd[1], fwd[0]])
    uu, vv = np.meshgrid(u, u, indexing="ij")
    pts = np.array([region.x, region.y]) + uu.reshape(-1, 1) * fwd + vv.reshape(-1, 1) * left
    rgb = ground_colors(scene.town.network, pts).reshape(CANVAS_PX, CANVAS_PX, 3)
    body = scene_mod._quad(scene.client, region.corners(), 0.004)
    scene.client.changeVisualShape(body, -1, textureUniqueId=scene._texture(rgb),
                                   rgbaColor=[1, 1, 1, 1])


def old_render(scene: Scene, camera, pose, weather) -> np.ndarray:
    """Scene.render as it was: the same call, the numpy conversion."""
    cfg = camera.cfg
    _, _, rgba, depth, _ = scene.client.getCameraImage(
        cfg.width_px, cfg.height_px, camera.view(pose).T.ravel().tolist(),
        camera.projection.T.ravel().tolist(), renderer=p.ER_TINY_RENDERER, shadow=0,
        lightDirection=list(weather.light_direction), lightColor=list(weather.light_color),
        lightAmbientCoeff=weather.ambient, lightDiffuseCoeff=weather.diffuse,
        lightSpecularCoeff=weather.specular, flags=p.ER_NO_SEGMENTATION_MASK)
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(cfg.height_px, cfg.width_px, 4)[:, :, :3]
    background = np.asarray(depth).reshape(cfg.height_px, cfg.width_px) >= 0.99999
    return np.where(background[..., None], sky(weather, cfg.height_px, cfg.width_px), rgb)


def timed(fn, repeats: int):
    """(result, min wall s, min cpu s) over repeats calls."""
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - t)
    return out, min(wall), min(cpu)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3, help="renders per pose and variant")
    ap.add_argument("--every", type=int, default=1, help="use every n-th recorded pose")
    a = ap.parse_args()
    world = World()
    poses = record_poses(world)
    cam, weather = world.camera, world.weather
    t = {k: ([], []) for k in ("before", "clean road, old order", "after")}
    diff_clean = diff_before = px_before = frames = 0
    for town in TOWNS:
        world.load_town(town)
        after = Scene(world.town)
        clean_old = Scene(world.town, LEGACY_LAYERS)
        for sc in SCENARIOS:
            before = Scene(world.town, LEGACY_LAYERS)
            add_old_decal(before, world.town.scenarios[sc].attack)
            for pose in poses[(town, sc)][::a.every]:
                shots = {}
                order = list(t) if frames % 2 == 0 else list(t)[::-1]    # alternate who goes first
                for k in order:
                    fn = {"before": lambda: old_render(before, cam, pose, weather),
                          "clean road, old order": lambda: old_render(clean_old, cam, pose, weather),
                          "after": lambda: after.render(cam, pose, weather)}[k]
                    shots[k], wall, cpu = timed(fn, a.repeats)
                    t[k][0].append(wall)
                    t[k][1].append(cpu)
                frames += 1
                diff_clean += not np.array_equal(shots["after"], shots["clean road, old order"])
                d = (shots["after"] != shots["before"]).any(axis=2).sum()
                diff_before += d > 0
                px_before += int(d)
            before.close()
        after.close()
        clean_old.close()
    world.close()
    load = os.getloadavg()[0]
    print(f"{frames} recorded poses (expert, 6 scenarios x 2 towns), 200x88, clear_noon; "
          f"min of {a.repeats} renders per pose, median over poses; load average {load:.1f}")
    print(f"{'variant':<24}{'wall ms':>9}{'CPU ms':>9}")
    for k, (wall, cpu) in t.items():
        print(f"{k:<24}{1000 * statistics.median(wall):>9.2f}{1000 * statistics.median(cpu):>9.2f}")
    w0, w1 = statistics.median(t["before"][0]), statistics.median(t["after"][0])
    c0, c1 = statistics.median(t["before"][1]), statistics.median(t["after"][1])
    print(f"after / before: wall {w1 / w0:.2f}, CPU {c1 / c0:.2f}")
    print(f"after vs clean road, old order: {frames - diff_clean} / {frames} frames bit-identical")
    print(f"after vs before (old empty decal): {diff_before} / {frames} frames differ, "
          f"{px_before} pixels in all (the old decal's resampling and parallax)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
