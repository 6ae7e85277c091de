"""Defence: fine-tune the CIL on its demonstrations with random line patterns painted on the
road of the training frames (adversarial-style augmentation; the labels stay the expert's,
which ignores paint).

Painting needs each frame's camera pose, so the demonstrations are recorded again with it
(``collect``: the same jobs, seeds and noise as learning/demonstrations.py, plus a ``pose``
array; same frames). For a painted frame a square patch is placed on the road ahead (centre
3-16 m ahead of the rear axle, near enough to cover pixels that matter; up to 3 m to either
side, turned up to 30 degrees, 4-10 m across), a family is drawn uniformly from every
family (n_lines with 1-4 lines) with a uniform vector in its bounds, and the uint8 canvas
is composited into the frame by the white-box compositor (the same texel-exact path the
attack uses: road texels only, weather grading and rain included). The photometric
augmentation of training then runs on the painted frame.

Fine-tuning is resumable: a checkpoint (model, optimiser, step, history) every
``checkpoint_every`` steps in the run folder; run the same command again to continue.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, WeightedRandomSampler
from tqdm import tqdm

from ..errors import ConfigError
from ..patterns.canvas import render
from ..patterns.families import FAMILIES, family
from ..world.scenarios import AttackRegion
from ..world.towns import load_town
from .dataset import DemoDataset, augment_image, collate, shard_paths_in, split_by_episode
from .demonstrations import _collect, record_shards
from .training import batch_loss, command_weights, evaluate

POSE = "pose"                         # extra shard array: N x 3 rear-axle (x, y, yaw)


# -- demonstrations with poses ----------------------------------------------------------------
def _collect_posed(job) -> dict:
    data = _collect(job)
    frames = _collect.world.frames[:len(data["images"])]     # the worker's world, this episode
    data[POSE] = np.array([f.state.pose for f in frames], np.float64)
    return data


def collect(out_dir: str | Path, variants: int = 6, workers: int = 2) -> int:
    """Record every demonstration job (learning/demonstrations.py) with poses into
    out_dir/episode_XXXX.npz, skipping shards already there. Returns frames written."""
    shards = record_shards(out_dir, variants, workers, _collect_posed, "posed demos")
    return sum(len(data["images"]) for data in shards)


def load_poses(paths) -> np.ndarray:
    """N x 3 poses of the shards' frames, in DemoDataset order; ConfigError naming a shard
    recorded without them."""
    out = []
    for p in paths:
        with np.load(p, allow_pickle=False) as z:
            if POSE not in z.files:
                raise ConfigError(f"shard {p} has no {POSE!r} array; record the demonstrations "
                                  f"with poses: run_graph.py defend --collect")
            out.append(z[POSE].astype(np.float64))
    return np.concatenate(out)


# -- painting random patterns into training frames ------------------------------------------
@dataclass(frozen=True)
class PaintConfig:
    """Where and what to paint. probability: of painting a frame; ahead_m, side_m, turn_deg,
    size_m: ranges of the patch centre ahead of the rear axle [m], to either side [m], its
    turn from the car's heading [deg] and its side [m]; max_lines: for n_lines."""

    probability: float = 0.5
    ahead_m: tuple[float, float] = (3.0, 16.0)
    side_m: float = 3.0
    turn_deg: float = 30.0
    size_m: tuple[float, float] = (4.0, 10.0)
    max_lines: int = 4

    def __post_init__(self):
        if not 0.0 <= self.probability <= 1.0:
            raise ConfigError(f"paint probability={self.probability} is out of range [0, 1]")
        for name, (lo, hi), (a, b) in (("ahead_m", self.ahead_m, (0.0, 60.0)),
                                       ("size_m", self.size_m, (2.0, 14.0))):
            if not a <= lo <= hi <= b:
                raise ConfigError(f"paint {name}={(lo, hi)} must be an interval in [{a:g}, {b:g}]")
        if not 0.0 <= self.side_m <= 10.0 or not 0.0 <= self.turn_deg <= 90.0:
            raise ConfigError(f"paint side_m={self.side_m} must be in [0, 10] and "
                              f"turn_deg={self.turn_deg} in [0, 90]")
        if not 1 <= self.max_lines <= 16:
            raise ConfigError(f"paint max_lines={self.max_lines} is out of range [1, 16]")


def random_canvas(rng: np.random.Generator, max_lines: int) -> np.ndarray:
    """A uniform vector of a uniformly drawn family, rendered (CANVAS_PX^2 x 4 uint8)."""
    name = list(FAMILIES)[int(rng.integers(len(FAMILIES)))]
    fam = family(name, int(rng.integers(1, max_lines + 1)) if name == "n_lines" else None)
    b = fam.bounds
    return render(fam.to_pattern(list(b[:, 0] + rng.random(fam.dim) * (b[:, 1] - b[:, 0]))))


def random_region(rng: np.random.Generator, pose, cfg: PaintConfig) -> AttackRegion:
    x, y, yaw = pose
    ahead, side = rng.uniform(*cfg.ahead_m), rng.uniform(-cfg.side_m, cfg.side_m)
    c, s = math.cos(yaw), math.sin(yaw)
    return AttackRegion(x + ahead * c - side * s, y + ahead * s + side * c,
                        yaw + math.radians(rng.uniform(-cfg.turn_deg, cfg.turn_deg)),
                        rng.uniform(*cfg.size_m))


class Painter:
    """Paints random patterns into demonstration frames of one town (see the module doc)."""

    def __init__(self, town: str, cfg: PaintConfig):
        from ..whitebox.frames import EpisodeFrames  # torch-free callers never load it
        from ..world.camera import Camera, CameraConfig

        self.town, self.cfg = load_town(town), cfg
        self.camera = Camera(CameraConfig())
        self._frames = EpisodeFrames
        self._streaks: dict[tuple[str, int], np.ndarray] = {}

    def _rain(self, weather: str, seed: int, index: int, shape) -> np.ndarray | None:
        from ..whitebox.shading import rain_streaks
        from ..world.weather import get_weather

        w = get_weather(weather)
        if not w.rain:
            return None
        key = (weather, seed)
        if key not in self._streaks or len(self._streaks[key]) <= index:
            self._streaks[key] = rain_streaks(w, seed, max(index + 1, 128), *shape).astype(bool)
        return self._streaks[key][index:index + 1].astype(np.float32)

    def paint(self, image: np.ndarray, pose, weather: str, seed: int, index: int,
              rng: np.random.Generator) -> np.ndarray:
        """88 x 200 x 3 uint8 frame -> the frame with a random pattern on the road ahead (the
        frame itself when the patch shows no road). The compositor's arithmetic for one
        clean frame and a uint8 canvas, in numpy (no gradient: ~5 x faster per frame)."""
        from ..whitebox.compositor import patch_pixels
        from ..whitebox.shading import effects_delta, shading_lut
        from ..world.weather import get_weather

        region = random_region(rng, pose, self.cfg)
        canvas = random_canvas(rng, self.cfg.max_lines)
        w = get_weather(weather)
        frames = self._frames(self.town.name, "", "", region.size_m, weather, seed, self.camera,
                              image[None], np.asarray([pose], np.float64), np.zeros(1),
                              np.zeros(1, np.int64), np.zeros(1), np.ones(1, bool),
                              np.array([index]))
        px = patch_pixels(self.town, region, frames, w)
        if not len(px.pixel):
            return image
        paint = canvas.reshape(-1, 4)[px.canvas_px].astype(np.float64)
        alpha = paint[:, 3:] / 255.0
        texel = np.floor(px.base * (1.0 - alpha) + paint[:, :3] * alpha + 0.5).astype(np.int64)
        lut = shading_lut(w).astype(np.float64)
        old = px.base.astype(np.int64)
        delta = np.zeros((image.shape[0] * image.shape[1], 3))
        for ch in range(3):
            delta[px.pixel, ch] = lut[ch][texel[:, ch]] - lut[ch][old[:, ch]]
        delta = delta.reshape(image.shape)
        if w.saturation != 1.0 or w.tint != (1.0, 1.0, 1.0) or w.rain:
            streaks = self._rain(weather, seed, index, image.shape[:2])
            change = effects_delta(torch.from_numpy(delta).permute(2, 0, 1)[None], w,
                                   None if streaks is None else torch.from_numpy(streaks))
            delta = change[0].permute(1, 2, 0).numpy()
        return np.floor(np.clip(image + delta, 0.0, 255.0)).astype(np.uint8)


class PaintedFrames(Dataset):
    """Frames ``indices`` of a DemoDataset: painted with probability paint.probability, then
    (``augment``) photometrically augmented, each with an rng seeded by (seed, epoch, frame),
    so an epoch is the same whatever the batch order."""

    def __init__(self, data: DemoDataset, poses: np.ndarray, indices: np.ndarray,
                 painter: Painter | None, augment: bool, seed: int):
        self.data, self.poses, self.indices = data, poses, np.asarray(indices, np.int64)
        self.painter, self.augment, self.seed, self.epoch = painter, augment, seed, 0
        # frame number within its episode (the rain streaks of the world follow it)
        starts = np.r_[0, np.flatnonzero(np.diff(data.episode)) + 1]
        self.frame_index = np.arange(len(data)) - np.repeat(starts, np.diff(np.r_[starts,
                                                                                   len(data)]))

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, j: int) -> dict:
        i = int(self.indices[j])
        rng = np.random.default_rng((self.seed, self.epoch, i))
        img = self.data.images[i]
        if self.painter is not None and rng.random() < self.painter.cfg.probability:
            img = self.painter.paint(img, self.poses[i], str(self.data.weather[i]),
                                     int(self.data.episode[i]), int(self.frame_index[i]), rng)
        if self.augment:
            img = augment_image(img, rng)
        return {"image": img, "speed": self.data.speed_mps[i], "command": int(self.data.command[i]),
                "target": self.data.targets[i]}


@dataclass(frozen=True)
class DefenceConfig:
    """Fine-tuning: from ``base_weights`` on the posed shards in ``shards``; epochs: passes
    over the training frames (fractions allowed); max_minutes: wall-clock cap (it stops,
    validates and saves); lr: Adam's step; checkpoint_every: steps between checkpoints;
    val_frames: held-out frames validated (evenly picked), clean and painted."""

    shards: str = "data/defence_demos"
    base_weights: str = "weights/cil.pt"
    out_weights: str = "weights/cil_defended.pt"
    run_dir: str = "runs/defence"
    epochs: float = 3.0
    max_minutes: float = 30.0
    batch_size: int = 64
    lr: float = 5e-5
    seed: int = 0
    threads: int = 2
    val_fraction: float = 0.1
    val_frames: int = 1024
    checkpoint_every: int = 50
    paint: PaintConfig = PaintConfig()

    def __post_init__(self):
        checks = (("epochs", 0.01, 100.0), ("max_minutes", 0.1, 10000.0), ("batch_size", 1, 4096),
                  ("lr", 1e-8, 1e-1), ("threads", 1, 64), ("checkpoint_every", 1, 10 ** 6),
                  ("val_frames", 1, 10 ** 7))
        for name, lo, hi in checks:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                raise ConfigError(f"defence {name}={v!r} is out of range [{lo:g}, {hi:g}]")
        if not 0.0 < self.val_fraction < 1.0:
            raise ConfigError(f"defence val_fraction={self.val_fraction} is out of range (0, 1)")


def _batches(weights: torch.Tensor, n: int, batch: int, seed: int, epoch: int) -> list:
    """The epoch's batches of sample positions (command-balanced as in training.py)."""
    g = torch.Generator().manual_seed(seed * 1000 + epoch)
    order = list(WeightedRandomSampler(weights, num_samples=n, replacement=True, generator=g))
    return [order[k:k + batch] for k in range(0, n - batch + 1, batch)]


def _save_checkpoint(path: Path, state: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


def _validation(cfg: DefenceConfig, data, poses, va_idx, town: str) -> dict:
    """Loaders of the held-out frames, clean and painted (every frame, the same painter
    settings otherwise)."""
    always = PaintConfig(1.0, cfg.paint.ahead_m, cfg.paint.side_m, cfg.paint.turn_deg,
                         cfg.paint.size_m, cfg.paint.max_lines)
    views = {"clean": PaintedFrames(data, poses, va_idx, None, False, cfg.seed + 1),
             "painted": PaintedFrames(data, poses, va_idx, Painter(town, always), False,
                                      cfg.seed + 1)}
    return {k: DataLoader(v, batch_size=2 * cfg.batch_size, collate_fn=collate)
            for k, v in views.items()}


def _resumed(ckpt_path: Path, fresh: dict, model, opt) -> dict:
    """The run's state: ``fresh``, or the checkpoint's (model and optimizer loaded) when one
    of the same configuration exists."""
    if not ckpt_path.is_file():
        return fresh
    saved = torch.load(ckpt_path, map_location="cpu", weights_only=True)
    if saved["config"] != fresh["config"]:
        raise ConfigError(f"{ckpt_path} was made with another configuration; remove it "
                          f"or use another --run folder")
    model.load_state_dict(saved["model"])
    opt.load_state_dict(saved["optimizer"])
    return {k: saved[k] for k in fresh}


def finetune(cfg: DefenceConfig, progress: bool = True) -> dict:
    """Fine-tune (resumably) and write cfg.out_weights; returns the run's result dict, also
    written to run_dir/defence.json (losses on clean and on painted validation frames,
    before and after)."""
    from ..drivers.models import load_weights, save_weights

    t0 = time.monotonic()
    deadline = t0 + 60.0 * cfg.max_minutes
    torch.set_num_threads(cfg.threads)
    run = Path(cfg.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    ckpt_path = run / "checkpoint.pt"
    data = DemoDataset(shard_paths_in([cfg.shards]), seed=cfg.seed)
    poses = load_poses(data.paths)
    towns = sorted(set(data.town.tolist()))
    if len(towns) != 1:
        raise ConfigError(f"defence shards must come from one town, got {towns}")
    tr_idx, va_idx = split_by_episode(data.episode, cfg.val_fraction, cfg.seed)
    va_idx = va_idx[np.unique(np.linspace(0, len(va_idx) - 1, min(cfg.val_frames, len(va_idx))
                                          ).round().astype(int))]     # evenly, held-out episodes
    train = PaintedFrames(data, poses, tr_idx, Painter(towns[0], cfg.paint), True, cfg.seed)
    val_loaders = _validation(cfg, data, poses, va_idx, towns[0])
    model, meta = load_weights("cil", cfg.base_weights)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    weights = command_weights(data.command[tr_idx])
    per_epoch = len(tr_idx) // cfg.batch_size
    total = max(1, int(round(cfg.epochs * per_epoch)))
    state = _resumed(ckpt_path, {"config": json.loads(json.dumps(asdict(cfg))), "step": 0,
                                 "losses": [], "before": None, "seconds": 0.0}, model, opt)
    if state["before"] is None:           # the undefended network on the same frames
        state["before"] = {k: evaluate(model, v, "l1", False)[0] for k, v in val_loaders.items()}
    bar = tqdm(total=total, initial=state["step"], unit="step", desc="defence fine-tune",
               disable=not progress, dynamic_ncols=True, file=sys.stderr)
    stop, t_run, batches = "steps", time.monotonic(), (None, [])
    model.train()
    try:
        while state["step"] < total:
            epoch, k = divmod(state["step"], per_epoch)
            if batches[0] != epoch:
                batches = (epoch, _batches(weights, len(tr_idx), cfg.batch_size, cfg.seed, epoch))
            train.epoch = epoch
            batch = batches[1][k]
            loss, _ = batch_loss(model, collate([train[j] for j in batch]), "l1", False)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            state["step"] += 1
            state["losses"].append(float(loss.detach()))
            bar.update()
            bar.set_postfix(loss=f"{np.mean(state['losses'][-50:]):.4f}", epoch=epoch)
            if state["step"] % cfg.checkpoint_every == 0 or state["step"] == total:
                state["seconds"] += time.monotonic() - t_run
                t_run = time.monotonic()
                _save_checkpoint(ckpt_path, {**state, "model": model.state_dict(),
                                             "optimizer": opt.state_dict()})
            if time.monotonic() > deadline:
                stop = "max_minutes"
                break
    except KeyboardInterrupt:
        stop = "interrupted"
    finally:
        bar.close()
    state["seconds"] += time.monotonic() - t_run
    _save_checkpoint(ckpt_path, {**state, "model": model.state_dict(),
                                 "optimizer": opt.state_dict()})
    if stop == "interrupted":
        raise KeyboardInterrupt     # the checkpoint holds every step done; run again to go on
    after = {k: evaluate(model, v, "l1", False)[0] for k, v in val_loaders.items()}
    model.eval()
    result = {"stopped": stop, "steps": state["step"], "of_steps": total,
              "epochs": state["step"] / per_epoch, "train_frames": int(len(tr_idx)),
              "val_frames": int(len(va_idx)), "val_loss_before": state["before"],
              "val_loss_after": after, "fine_tune_s": state["seconds"],
              "base_weights": cfg.base_weights, "config": state["config"]}
    save_weights(model, cfg.out_weights, {**meta, "defence": result})
    result["weights"] = cfg.out_weights
    (run / "defence.json").write_text(json.dumps(result, indent=1))
    return result
