"""Demonstration shards (.npz) and the in-memory torch Dataset the trainer reads.

A shard holds N frames: images uint8 (N, 88, 200, 3) RGB, speed_mps float32 (N,), command
uint8 (N,), steer/throttle/brake float32 (N,), episode int64 (N,) — a global episode id,
unique across shards — and town/weather/scenario str (N,). Extra arrays are kept on disk.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Sequence

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from adverse_ros.errors import ConfigError

IMAGE_SHAPE = (88, 200, 3)
FLOAT_KEYS = ("speed_mps", "steer", "throttle", "brake")
STR_KEYS = ("town", "weather", "scenario")
REQUIRED = ("images", "command", "episode") + FLOAT_KEYS
DTYPES = {"images": np.uint8, "command": np.uint8, "episode": np.int64,
          **{k: np.float32 for k in FLOAT_KEYS}}


def write_shard(path: str | os.PathLike, compress: bool = True, **arrays) -> Path:
    """Validate and atomically write one shard (tmp file, then os.replace). Returns the path."""
    path = Path(path)
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise ConfigError(f"write_shard {path.name}: missing arrays {missing}")
    out = {}
    n = len(arrays["images"])
    for key, value in arrays.items():
        arr = np.asarray(value)
        if key in DTYPES:
            arr = arr.astype(DTYPES[key], copy=False)
        elif key in STR_KEYS or arr.dtype == object:
            arr = arr.astype(str)
        if len(arr) != n:
            raise ConfigError(f"write_shard {path.name}: {key} has {len(arr)} rows, "
                              f"images has {n}")
        out[key] = arr
    if out["images"].shape[1:] != IMAGE_SHAPE:
        raise ConfigError(f"write_shard {path.name}: images must be (N, 88, 200, 3), got "
                          f"{out['images'].shape}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        (np.savez_compressed if compress else np.savez)(fh, **out)
    os.replace(tmp, path)
    return path


_NOISE_BANK: dict[tuple, np.ndarray] = {}


def _unit_noise(shape: tuple, k: int) -> np.ndarray:
    """k-th of 8 fixed unit-variance float32 noise fields (seeded, built once per shape);
    drawing 52,800 normals per sample would cost ~0.7 ms, a lookup and roll ~30 us."""
    if shape not in _NOISE_BANK:
        _NOISE_BANK[shape] = np.random.default_rng(12345).standard_normal(
            (8,) + shape, dtype=np.float32)
    return _NOISE_BANK[shape][k]


def augment_image(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Codevilla-style photometric augmentation. img H x W x 3 uint8 -> same shape, uint8.

    Gaussian blur (p .2, sigma 0.3-1.5), contrast (x0.7-1.3 about the mean) and brightness
    (+-25) jitter (p .5), additive Gaussian noise (p .3, sigma up to 0.05*255; fields from
    a fixed bank, randomly rolled), pixel dropout (p .2, up to 10% of pixels set to 0).
    Geometry is untouched, so labels stay valid. ~0.15 ms per 88 x 200 frame.
    """
    out = img
    if rng.random() < 0.2:
        out = cv2.GaussianBlur(out, (0, 0), float(rng.uniform(0.3, 1.5)))
    if rng.random() < 0.5:
        alpha, beta = rng.uniform(0.7, 1.3), rng.uniform(-25.0, 25.0)
        mean = float(np.mean(cv2.mean(out)[:3]))
        out = cv2.addWeighted(out, alpha, out, 0.0, beta + mean * (1.0 - alpha))  # saturates
    if rng.random() < 0.3:
        noise = _unit_noise(out.shape, int(rng.integers(8)))
        noise = np.roll(noise, int(rng.integers(out.shape[1])), axis=1)
        f = out.astype(np.float32) + noise * np.float32(rng.uniform(0.0, 0.05 * 255))
        out = np.clip(f, 0, 255).astype(np.uint8)
    if rng.random() < 0.2:
        out = out.copy() if out is img else out
        out[rng.random(out.shape[:2]) < rng.uniform(0.0, 0.1)] = 0
    return out


def _str_column(z, key: str, n: int) -> np.ndarray:
    return z[key].astype(str) if key in z.files else np.full(n, "unknown")


class DemoDataset(Dataset):
    """All frames of ``shard_paths`` in RAM (images stay uint8).

    Item i -> dict(image uint8 88 x 200 x 3, speed float32, command int, target float32 (3,)).
    With ``augment`` the image is augmented with an rng seeded by (seed, epoch, i), so a run
    is reproducible whatever the batch order; call :meth:`set_epoch` each epoch.
    """

    def __init__(self, shard_paths: Sequence[str | os.PathLike], augment: bool = False,
                 seed: int = 0):
        paths = [Path(p) for p in shard_paths]
        if not paths:
            raise ConfigError("no demonstration shards given")
        sizes = []
        for p in paths:
            if not p.is_file():
                raise ConfigError(f"shard not found: {p}")
            try:
                with np.load(p, allow_pickle=False) as z:
                    sizes.append(len(z["command"]))
            except Exception as exc:
                raise ConfigError(f"unreadable shard {p}: {type(exc).__name__}") from exc
        total = int(sum(sizes))
        self.images = np.empty((total,) + IMAGE_SHAPE, np.uint8)
        cols = {k: [] for k in FLOAT_KEYS + STR_KEYS + ("command", "episode")}
        start = 0
        for p, n in zip(paths, sizes):
            with np.load(p, allow_pickle=False) as z:
                missing = [k for k in REQUIRED if k not in z.files]
                if missing:
                    raise ConfigError(f"shard {p} lacks arrays {missing}")
                img = z["images"]
                if img.shape != (n,) + IMAGE_SHAPE:
                    raise ConfigError(f"shard {p}: images shape {img.shape}")
                self.images[start:start + n] = img
                for k in FLOAT_KEYS + ("command", "episode"):
                    cols[k].append(z[k].astype(DTYPES[k]))
                for k in STR_KEYS:
                    cols[k].append(_str_column(z, k, n))
            start += n
        for k, v in cols.items():
            setattr(self, k, np.concatenate(v))
        self.targets = np.stack([self.steer, self.throttle, self.brake], 1).astype(np.float32)
        self.paths, self.augment, self.seed, self.epoch = paths, augment, seed, 0

    def __len__(self) -> int:
        return len(self.images)

    @property
    def nbytes(self) -> int:
        return int(self.images.nbytes)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def item(self, i: int, augment: bool) -> dict:
        """Frame i (global index); augmented with rng seeded by (seed, epoch, i)."""
        img = self.images[i]
        if augment:
            img = augment_image(img, np.random.default_rng((self.seed, self.epoch, int(i))))
        return {"image": img, "speed": self.speed_mps[i], "command": int(self.command[i]),
                "target": self.targets[i]}

    def __getitem__(self, i: int) -> dict:
        return self.item(i, self.augment)

    def view(self, indices: np.ndarray, augment: bool) -> "FrameView":
        """A subset sharing this dataset's arrays, with its own augment flag."""
        return FrameView(self, indices, augment)


class FrameView(Dataset):
    """Indices into a DemoDataset (no copy); train views augment, validation views don't."""

    def __init__(self, base: DemoDataset, indices: np.ndarray, augment: bool):
        self.base, self.indices, self.augment = base, np.asarray(indices, np.int64), augment

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, j: int) -> dict:
        return self.base.item(int(self.indices[j]), self.augment)


def collate(items: list[dict], channels_last: bool = False) -> dict:
    """Stack items into tensors: image B x 3 x 88 x 200 float [0, 1], speed B, command B,
    target B x 3. uint8 -> float happens here, once per batch."""
    imgs = torch.from_numpy(np.stack([it["image"] for it in items]))  # B x H x W x 3 uint8
    # permute of an NHWC buffer is already channels_last; .contiguous() makes it NCHW
    img = imgs.permute(0, 3, 1, 2).float().div_(255.0)
    img = img.contiguous(memory_format=torch.channels_last if channels_last
                         else torch.contiguous_format)
    return {"image": img,
            "speed": torch.tensor(np.array([it["speed"] for it in items], np.float32)),
            "command": torch.tensor([it["command"] for it in items], dtype=torch.long),
            "target": torch.from_numpy(np.stack([it["target"] for it in items]))}


def split_by_episode(episodes: np.ndarray, val_fraction: float = 0.1, seed: int = 0
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Hold out whole episodes. episodes: N ids -> (train_idx, val_idx) int arrays.

    At least one episode is held out when there are two or more; with one episode the
    validation set is empty. The choice depends only on the set of ids and the seed.
    """
    if not 0.0 <= val_fraction < 1.0:
        raise ConfigError(f"val_fraction must be in [0, 1), got {val_fraction}")
    ids = np.unique(episodes)
    n_val = 0 if len(ids) < 2 or val_fraction == 0 else max(1, round(val_fraction * len(ids)))
    held = np.random.default_rng(seed).permutation(ids)[:n_val]
    is_val = np.isin(episodes, held)
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


def shard_paths_in(sources: Iterable[str | os.PathLike]) -> list[Path]:
    """Expand directories to their *.npz files (sorted); keep files as given."""
    out: list[Path] = []
    for s in sources:
        p = Path(s)
        if p.is_dir():
            found = sorted(p.rglob("*.npz"))
            if not found:
                raise ConfigError(f"no .npz shards under {p}")
            out.extend(found)
        elif p.is_file():
            out.append(p)
        else:
            raise ConfigError(f"shard path not found: {p}")
    return out
