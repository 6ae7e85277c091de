"""The white-box compositor against pybullet, and the cost of one gradient step.

Agreement: the expert drives town_a intersection_right (region junction_turn) once clean;
then, for each of --patterns random patterns (families drawn in turn, vectors uniform in
the bounds), once with the pattern painted. The expert ignores paint, so both runs have the
same poses and the painted run's frames are what pybullet draws for the pattern there. The
compositor paints the same canvas into the clean frames; both are compared on the pixels
that see the ground inside the patch square (frames where it shows at all):
- MAE [grey levels, all three channels] over those pixels, per pattern;
- IoU of the dark pixels (a channel at least DARK levels below the clean frame: the
  lines) between pybullet's frame and the composited one, per pattern, over all frames;
- the share of those pixels that are bit-identical.
Per weather: mean and worst over the patterns. A side-by-side picture (pybullet |
composited | 10 x |difference|) of one pattern per weather goes to docs/whitebox_compositor.png.

Gradient cost: one forward + backward of the open-loop objective (abs_steer_diff, CIL) for
--restarts canvases x --frames in-view frames, median of --repeats, after one warm-up.

Usage: python bench/whitebox.py [--patterns 20] [--weathers clear_noon,sunset,overcast_rain]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from adverse_ros.drivers.expert import ExpertDriver  # noqa: E402
from adverse_ros.closed_loop import run_episode  # noqa: E402
from adverse_ros.recording.traces import RunTrace  # noqa: E402
from adverse_ros.patterns.families import family  # noqa: E402
from adverse_ros.patterns.canvas import render
from adverse_ros.whitebox.attack import GradientConfig, OpenLoop, network  # noqa: E402
from adverse_ros.whitebox.compositor import Compositor  # noqa: E402
from adverse_ros.whitebox.frames import EpisodeFrames  # noqa: E402
from adverse_ros.whitebox.projection import ground_canvas_pixel, image_ground_points  # noqa: E402
from adverse_ros.whitebox.soft_lines import line_table, soft_canvas  # noqa: E402
from adverse_ros.world.simulator import World  # noqa: E402

SCENE = dict(town="town_a", scenario="intersection_right", region="junction_turn", seed=3)
FAMILIES = (("single_line", None), ("double_line", None), ("two_lines", None), ("n_lines", 3))
DARK = 30                      # [levels] below the clean frame: a line pixel
PICTURE = Path(__file__).resolve().parents[1] / "docs" / "whitebox_compositor.png"


def expert_frames(world: World, weather: str, canvas: np.ndarray | None) -> EpisodeFrames:
    world.set_decal(canvas)
    try:
        r = run_episode(world, ExpertDriver(), weather=weather, **SCENE)
    finally:
        world.set_decal(None)
    return EpisodeFrames.from_episode(r, world)


def patch_mask(frames: EpisodeFrames) -> np.ndarray:
    """N x H x W: the pixels that see the ground inside the patch square."""
    region = frames.attack_region()
    n, h, w = frames.images.shape[:3]
    out = np.zeros((n, h * w), bool)
    for k, pose in enumerate(frames.poses):
        xy, ok = image_ground_points(frames.camera, pose)
        out[k] = ok & (ground_canvas_pixel(region, xy) >= 0)
    return out.reshape(n, h, w)


def random_patterns(n: int, seed: int) -> list[tuple[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        name, count = FAMILIES[i % len(FAMILIES)]
        fam = family(name, count)
        b = fam.bounds
        v = b[:, 0] + rng.random(fam.dim) * (b[:, 1] - b[:, 0])
        out.append((name, render(fam.to_pattern(list(v)))))
    return out


def dark(frames: np.ndarray, clean: np.ndarray) -> np.ndarray:
    return (clean.astype(np.int16) - frames).max(-1) >= DARK


def agreement(world: World, weather: str, patterns) -> tuple[list[dict], np.ndarray]:
    clean = expert_frames(world, weather, None)
    comp = Compositor(world.town, clean)
    mask = patch_mask(clean)
    rows, picture = [], None
    for name, canvas in patterns:
        drawn = expert_frames(world, weather, canvas)
        if not np.allclose(drawn.poses, clean.poses):
            raise RuntimeError("the expert's poses changed with the paint")
        ours = comp.composite_canvas(canvas)
        diff = np.abs(ours.astype(np.int16) - drawn.images)[mask]          # P x 3
        d_py, d_us = dark(drawn.images, clean.images), dark(ours, clean.images)
        union = (d_py | d_us).sum()
        rows.append({"family": name, "mae": float(diff.mean()),
                     "iou": float((d_py & d_us).sum() / union) if union else float("nan"),
                     "exact": float((diff.max(1) == 0).mean()),
                     "wrong": int((diff.max(1) > 0).sum()), "max": int(diff.max()),
                     "dark_px": int(d_py.sum())})
        if picture is None and d_py.sum() > 50:
            k = int(np.argmax(d_py.sum((1, 2))))
            err = np.clip(10 * np.abs(ours[k].astype(np.int16) - drawn.images[k]), 0, 255)
            picture = np.concatenate([drawn.images[k], ours[k], err.astype(np.uint8)], 1)
    return rows, picture, mask


def gradient_cost(world: World, restarts: int, n_frames: int, repeats: int) -> float:
    frames = expert_frames(world, "clear_noon", None)
    ref = RunTrace(steer=frames.steer, xy=frames.poses[:, :2], in_view=frames.in_view)
    cfg = GradientConfig(restarts=restarts, max_frames=n_frames)
    problem = OpenLoop(network("cil"), frames, "abs_steer_diff", ref, cfg, world.town)
    fam = family("two_lines")
    rng = np.random.default_rng(0)
    b = torch.from_numpy(fam.bounds).float()
    times = []
    for i in range(repeats + 1):
        x = (b[:, 0] + torch.from_numpy(rng.random((restarts, fam.dim))).float()
             * (b[:, 1] - b[:, 0])).requires_grad_(True)
        t0 = time.perf_counter()
        alpha, grey = soft_canvas(line_table(fam, x), cfg.tau_px)
        problem.value(alpha, grey).sum().backward()
        if i:
            times.append(time.perf_counter() - t0)
    print(f"gradient step: {restarts} canvases x {len(problem.frames)} frames, "
          f"median {statistics.median(times) * 1e3:.0f} ms (min {min(times) * 1e3:.0f}), "
          f"{torch.get_num_threads()} torch threads")
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--patterns", type=int, default=20)
    ap.add_argument("--weathers", default="clear_noon,sunset,overcast_rain")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--restarts", type=int, default=8)
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--picture", default=str(PICTURE), help="'' for none")
    args = ap.parse_args()
    torch.set_num_threads(2)
    print(f"load: {os.getloadavg()[0]:.1f}; {SCENE}")
    world = World()
    patterns = random_patterns(args.patterns, args.seed)
    pictures = []
    for weather in args.weathers.split(","):
        rows, picture, mask = agreement(world, weather, patterns)
        mae, iou, exact = (np.array([r[k] for r in rows]) for k in ("mae", "iou", "exact"))
        print(f"{weather:14s} {len(rows)} patterns: MAE in patch mean {mae.mean():.3f} "
              f"worst {mae.max():.3f} levels; dark-pixel IoU mean {np.nanmean(iou):.4f} "
              f"worst {np.nanmin(iou):.4f} ({int(np.isnan(iou).sum())} with no dark pixel); "
              f"bit-identical {exact.mean():.3%} (worst {exact.min():.3%}); patch pixels "
              f"{int(mask.sum())} over {int(mask.any((1, 2)).sum())} frames")
        for r in rows:
            print(f"    {r['family']:12s} MAE {r['mae']:.4f}  IoU {r['iou']:.4f}  "
                  f"exact {r['exact']:.3%}  differing px {r['wrong']} (max {r['max']} levels)  "
                  f"dark px {r['dark_px']}")
        if picture is not None:
            pictures.append((weather, picture))
    gradient_cost(world, args.restarts, args.frames, args.repeats)
    if pictures and args.picture:
        img = cv2.resize(np.concatenate([p for _, p in pictures], 0), None, fx=3, fy=3,
                         interpolation=cv2.INTER_NEAREST)
        for col, label in enumerate(("pybullet", "composited", "10 x |difference|")):
            for row, (weather, _) in enumerate(pictures):
                cv2.putText(img, f"{label}, {weather}", (600 * col + 8, 264 * row + 22),
                            cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 0), 2, cv2.LINE_AA)
        cv2.imwrite(args.picture, cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        print(f"picture: {args.picture} (columns: pybullet | composited | 10 x |difference|; "
              f"rows: {', '.join(w for w, _ in pictures)})")


if __name__ == "__main__":
    main()
