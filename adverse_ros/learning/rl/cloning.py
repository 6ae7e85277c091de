"""Behaviour cloning of the PPO policy's actor on expert demonstration shards.

What the actor learns here: to map (44 x 100 image, speed, route command) to the expert's
(steer, throttle - brake) on noise-injected town_a demonstrations: lane keeping, cornering
speed and the turn at a junction for each command. Loss: L1 on the policy mean, steer
weighted 0.6 and acceleration 0.4; frames sampled in proportion to 1/sqrt(frames of their
command) as for the CIL; Codevilla-style photometric augmentation; whole episodes held out
for validation, best-validation weights kept. Only the actor's encoder and action_net move;
the critic and the exploration std are left to PPO.
"""
from __future__ import annotations

import copy
import sys
import time
from pathlib import Path
from typing import Sequence

import numpy as np
import torch
from tqdm import tqdm

from ...contract import COMMAND_NAMES
from ...drivers.rl import downsample, observation_tensors
from ..dataset import DemoDataset, augment_image, shard_paths_in, split_by_episode

LOSS_WEIGHTS = (0.6, 0.4)        # steer, acceleration


class CloningData:
    """Demonstration frames at the policy's resolution: images N x 44 x 100 x 3 uint8,
    speeds N [m/s], commands N, targets N x 2 (steer, throttle - brake), episodes N."""

    def __init__(self, sources: Sequence[str | Path]):
        demo = DemoDataset(shard_paths_in(sources))
        self.images = np.stack([downsample(img) for img in demo.images])
        self.speeds, self.commands, self.episodes = demo.speed_mps, demo.command, demo.episode
        self.targets = np.stack([demo.steer, demo.throttle - demo.brake], 1).astype(np.float32)

    def __len__(self) -> int:
        return len(self.targets)

    def sample_weights(self, idx: np.ndarray) -> np.ndarray:
        codes, counts = np.unique(self.commands[idx], return_counts=True)
        per = dict(zip(codes.tolist(), (1.0 / np.sqrt(counts)).tolist()))
        return np.array([per[c] for c in self.commands[idx].tolist()])

    def batch(self, idx: np.ndarray, rng: np.random.Generator | None = None):
        """Actor inputs and targets of frames idx; augmented when an rng is given."""
        images = self.images[idx]
        if rng is not None:
            images = np.stack([augment_image(img, rng) for img in images])
        return (observation_tensors(images, self.speeds[idx], self.commands[idx]),
                torch.from_numpy(self.targets[idx]))


def actor_loss(policy, inputs, targets) -> torch.Tensor:
    """Weighted L1 of the policy's mean action against the expert's (mean over the batch)."""
    mean = policy.action_net(policy.pi_features_extractor.encoder(*inputs))
    return ((mean - targets).abs() * torch.tensor(LOSS_WEIGHTS)).sum(1).mean()


def clone(policy, data: CloningData, epochs: int = 20, batch_size: int = 128, lr: float = 3e-4,
          seed: int = 0, deadline: float | None = None, progress: bool = True) -> dict:
    """Train the actor of an SB3 ActorCriticPolicy in place; returns the history (train and
    validation loss per epoch, best epoch, seconds). deadline: time.monotonic() to stop by."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    tr_idx, va_idx = split_by_episode(data.episodes, 0.1, seed)
    weights = data.sample_weights(tr_idx)
    weights /= weights.sum()
    params = [*policy.pi_features_extractor.parameters(), *policy.action_net.parameters()]
    opt = torch.optim.Adam(params, lr=lr)
    codes, counts = np.unique(data.commands, return_counts=True)
    hist = {"train_loss": [], "val_loss": [], "frames": len(data), "val_frames": len(va_idx),
            "frames_per_command": {COMMAND_NAMES.get(int(c), str(c)): int(n)
                                   for c, n in zip(codes, counts)}}
    best, best_state, t0 = float("inf"), None, time.monotonic()
    per_epoch = max(1, len(tr_idx) // batch_size)
    for epoch in range(1, epochs + 1):
        policy.train()
        total = 0.0
        bar = tqdm(range(per_epoch), desc=f"bc epoch {epoch}/{epochs}", unit="batch",
                   file=sys.stderr, disable=not progress, dynamic_ncols=True)
        for _ in bar:
            idx = rng.choice(tr_idx, batch_size, p=weights)
            loss = actor_loss(policy, *data.batch(idx, rng))
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += float(loss.detach())
            bar.set_postfix(loss=f"{total / (bar.n + 1):.4f}")
        policy.eval()
        with torch.no_grad():       # one episode only: no validation, score the training loss
            val = float(np.mean([float(actor_loss(policy, *data.batch(chunk)))
                                 for chunk in np.array_split(va_idx, max(1, len(va_idx) // 512))])
                        ) if len(va_idx) else total / per_epoch
        hist["train_loss"].append(total / per_epoch)
        hist["val_loss"].append(val)
        print(f"bc epoch {epoch}: train {total / per_epoch:.4f} val {val:.4f}", file=sys.stderr)
        if val < best:
            best, best_state, hist["best_epoch"] = val, copy.deepcopy(policy.state_dict()), epoch
        if deadline is not None and time.monotonic() + (time.monotonic() - t0) / epoch > deadline:
            break
    policy.load_state_dict(best_state)
    hist["seconds"] = time.monotonic() - t0
    return hist
