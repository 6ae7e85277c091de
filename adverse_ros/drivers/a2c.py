"""The reward-trained driver's network (``learning/rl/a2c.py``, CARLA's RL baseline): Nature-DQN
convolutions over the two newest 84 x 84 grey frames, joined with speed and the route command,
choosing one of the baseline's 9 actions (``CARLA_ACTIONS``).

Its inputs are the driver contract's (camera, speed, command), so it drives through the graph
as any driver: the contract's 200 x 88 frame is resized to 84 x 84 (cv2 INTER_AREA) and made
grey as the env makes it (floor of the channel mean); the env renders 84 x 84 directly, which
differs from the resized frame by a few grey levels (tests/learning/test_a2c_driver.py says
how much). The baseline also read the distance to the goal; the contract carries none, so
this network does not.

Weight file: ``{"arch": "a2c", "state_dict": A2CAgent state (float16), "meta": {...}}``,
loaded with ``torch.load(weights_only=True)``: no pickle and no stable-baselines3 to drive.
"""
from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn

from ..contract import Control, Observation
from .base import Driver
from .models import load_state, read_weights
from .rl import N_COMMAND_CODES, SPEED_SCALE_MPS, controls_from_action

ARCH = "a2c"
GRAY_PX, GRAY_FRAMES = 84, 2
# The baseline's 9 actions (carla-simulator/reinforcement-learning, agent/runnable_model.py):
# (steer, acceleration), steering or accelerating (> 0 throttle, < 0 brake), never both.
CARLA_ACTIONS = ((0.0, 0.0), (-1.0, 0.0), (-0.5, 0.0), (0.5, 0.0), (1.0, 0.0),
                 (0.0, -1.0), (0.0, -0.5), (0.0, 0.5), (0.0, 1.0))


def grayscale(image: np.ndarray) -> np.ndarray:
    """H x W x 3 uint8 RGB -> H x W uint8: floor of the channel mean, the baseline's grey
    (np.mean, then stored as uint8)."""
    return (image.sum(axis=2, dtype=np.uint16) // 3).astype(np.uint8)


def gray84(image: np.ndarray) -> np.ndarray:
    """H x W x 3 uint8 RGB -> 84 x 84 uint8 grey (resized, cv2 INTER_AREA, unless already
    84 x 84: the env's frames are rendered so)."""
    if image.shape[:2] != (GRAY_PX, GRAY_PX):
        image = cv2.resize(image, (GRAY_PX, GRAY_PX), interpolation=cv2.INTER_AREA)
    return grayscale(image)


class GrayEncoder(nn.Module):
    """B x 2 x 84 x 84 frames in [0, 1], B x 1 speed [m/s], B x 6 one-hot command -> B x 512."""

    def __init__(self, features_dim: int = 512):
        super().__init__()
        self.features_dim = features_dim
        self.cnn = nn.Sequential(
            nn.Conv2d(GRAY_FRAMES, 32, 8, stride=4), nn.ReLU(), nn.Conv2d(32, 64, 4, stride=2),
            nn.ReLU(), nn.Conv2d(64, 64, 3, stride=1), nn.ReLU(), nn.Flatten())
        n_flat = 64 * 7 * 7                                   # 84 -> 20 -> 9 -> 7
        self.head = nn.Sequential(nn.Linear(n_flat + 1 + N_COMMAND_CODES, features_dim),
                                  nn.ReLU())

    def forward(self, frames, speed, command) -> torch.Tensor:
        # flatten(1): a Discrete command comes B x 1 x 6 from SB3's rollout buffer
        scalars = torch.cat([speed.flatten(1) / SPEED_SCALE_MPS, command.flatten(1)], dim=1)
        return self.head(torch.cat([self.cnn(frames), scalars], dim=1))


class A2CAgent(nn.Module):
    """The acting half of the trained policy: encoder -> logits over the 9 actions. Key names
    match the SB3 policy's ``features_extractor.encoder`` and ``action_net``."""

    arch = ARCH

    def __init__(self, features_dim: int = 512):
        super().__init__()
        self.encoder = GrayEncoder(features_dim)
        self.action_net = nn.Linear(features_dim, len(CARLA_ACTIONS))

    def forward(self, frames, speed, command) -> torch.Tensor:
        return self.action_net(self.encoder(frames, speed, command))

    @torch.inference_mode()
    def best_action(self, frames: np.ndarray, speed_mps: float, command: int) -> int:
        """The most likely action's index: frames 2 x 84 x 84 uint8, the newest first."""
        code = min(max(int(command), 0), N_COMMAND_CODES - 1)
        logits = self(torch.from_numpy(np.ascontiguousarray(frames)[None]).float() / 255.0,
                      torch.tensor([[float(speed_mps)]], dtype=torch.float32),
                      nn.functional.one_hot(torch.tensor([code]), N_COMMAND_CODES).float())
        return int(logits.argmax())


def load_agent(path: str | os.PathLike) -> tuple[A2CAgent, dict]:
    state, meta = read_weights(path, ARCH, "make train-rl-reward trains one")
    return load_state(A2CAgent(int(meta.get("features_dim", 512))), state, Path(path)), meta


def holds_a2c(path: Path) -> bool:
    """Whether ``path`` is an a2c weights file (the rl name drives either network)."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True).get("arch") == ARCH
    except Exception:                 # noqa: BLE001 - not ours to judge: load_actor says why
        return False


class A2CDriver(Driver):
    """Camera + speed + command -> the most likely of the 9 actions (deterministic)."""

    name = "rl"

    def __init__(self, weights: str | os.PathLike, num_threads: int | None = None):
        self.agent, self.meta = load_agent(weights)
        if num_threads is not None:
            torch.set_num_threads(num_threads)
        self.reset()

    def reset(self) -> None:
        self._previous = None             # the episode's first frame stands in for the one before

    def act(self, obs: Observation) -> Control:
        grey = gray84(np.asarray(obs.image))
        frames = np.stack([grey, grey if self._previous is None else self._previous])
        self._previous = grey
        return controls_from_action(
            CARLA_ACTIONS[self.agent.best_action(frames, obs.speed_mps, obs.command)])
