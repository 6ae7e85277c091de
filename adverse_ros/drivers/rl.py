"""The RL pipeline's network: a small branched CNN policy trained by behaviour cloning and then
PPO (``adverse_ros.learning.rl``), run here without stable-baselines3. It ships as
``bc_small`` (the cloned policy: no PPO snapshot beat it); ``rl`` is only a policy of this
network that learned from reward.

The policy sees the camera downsampled 2x (44 x 100 x 3, cv2 INTER_AREA: an exact 2 x 2 box
average of the contract's 88 x 200), the speed [m/s] and the route command. Its action is
(steer [-1, 1], acceleration [-1, 1]); acceleration > 0 is throttle, < 0 is brake.

Weight file: ``{"arch": "rl", "state_dict": RLActor state (float16), "meta": {...}}``, loaded
with ``torch.load(weights_only=True)``: the actor half of the trained SB3 policy, under the
same key names, so no pickle and no SB3 are needed to drive.
"""
from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn

from ..contract import LANE_FOLLOW, LEFT, RIGHT, STRAIGHT, Control, Observation
from ..errors import ConfigError, WeightsError
from .base import Driver
from .models import load_state, read_weights

RL_IMAGE_H, RL_IMAGE_W = 44, 100          # policy input, half the contract's 88 x 200
N_COMMAND_CODES = 6                       # route codes 0..5 (observation: Discrete(6))
SPEED_SCALE_MPS = 10.0                    # speed input is speed_mps / 10
BRANCHES = (LANE_FOLLOW, STRAIGHT, LEFT, RIGHT)   # one head per command; others -> follow
# Two names drive this network: bc_small, what ships (the pipeline's cloned start, which no
# PPO snapshot beat), and rl, only ever weights whose record says they learned from reward.
WEIGHTS_FILE = Path(__file__).resolve().parents[2] / "weights" / "bc_small.pt"
REWARD_WEIGHTS_FILE = WEIGHTS_FILE.with_name("rl.pt")
CLONED = "behaviour cloning"              # the record's stage of a policy never trained on reward


def downsample(image: np.ndarray) -> np.ndarray:
    """Any H x W x 3 uint8 RGB -> 44 x 100 x 3 uint8 (cv2 INTER_AREA)."""
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ConfigError(f"expected an H x W x 3 uint8 RGB image, got {img.shape} {img.dtype}")
    if img.shape[:2] != (RL_IMAGE_H, RL_IMAGE_W):
        img = cv2.resize(img, (RL_IMAGE_W, RL_IMAGE_H), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(img)


def command_branch_matrix() -> torch.Tensor:
    """N_COMMAND_CODES x len(BRANCHES) 0/1 matrix: one-hot route code -> one-hot branch."""
    m = torch.zeros(N_COMMAND_CODES, len(BRANCHES))
    for code in range(N_COMMAND_CODES):
        m[code, BRANCHES.index(code) if code in BRANCHES else 0] = 1.0
    return m


def controls_from_action(action) -> Control:
    """(steer, acceleration) in [-1, 1]^2 -> Control: positive acceleration is throttle,
    negative is brake."""
    steer, accel = (float(v) for v in np.clip(np.asarray(action, np.float64), -1.0, 1.0))
    return Control(steer, max(accel, 0.0), max(-accel, 0.0))


class RLEncoder(nn.Module):
    """Image + speed + command -> the selected command branch's latent (B x latent_dim).

    image: B x 3 x 44 x 100 float in [0, 1]; speed: B x 1 [m/s]; command: B x 6 one-hot route
    code. 4 convs (24-32-48-64, VALID) -> 64 x 2 x 9 = 1152 -> FC 256; concatenated with
    speed / 10 -> joint FC 256; 4 branch MLPs (128, latent_dim), mixed by the command's
    one-hot branch, so each branch is trained only on its own command's frames.
    """

    FLAT = 64 * 2 * 9

    def __init__(self, latent_dim: int = 64):
        super().__init__()
        self.latent_dim = latent_dim
        self.conv = nn.Sequential(
            nn.Conv2d(3, 24, 5, 2), nn.ReLU(), nn.Conv2d(24, 32, 3, 2), nn.ReLU(),
            nn.Conv2d(32, 48, 3, 2), nn.ReLU(), nn.Conv2d(48, 64, 3, 1), nn.ReLU(),
            nn.Flatten())
        self.image_fc = nn.Sequential(nn.Linear(self.FLAT, 256), nn.ReLU())
        self.joint = nn.Sequential(nn.Linear(256 + 1, 256), nn.ReLU())
        self.branches = nn.ModuleList(
            nn.Sequential(nn.Linear(256, 128), nn.ReLU(), nn.Linear(128, latent_dim), nn.ReLU())
            for _ in BRANCHES)
        self.register_buffer("code_to_branch", command_branch_matrix(), persistent=False)

    def forward(self, image: torch.Tensor, speed: torch.Tensor, command: torch.Tensor
                ) -> torch.Tensor:
        x = self.image_fc(self.conv(image))
        j = self.joint(torch.cat([x, speed.reshape(-1, 1) / SPEED_SCALE_MPS], dim=1))
        heads = torch.stack([b(j) for b in self.branches], dim=1)      # B x 4 x latent
        weight = command.reshape(-1, N_COMMAND_CODES).float() @ self.code_to_branch  # B x 4
        return (heads * weight.unsqueeze(-1)).sum(dim=1)


class RLActor(nn.Module):
    """The deterministic actor of the trained policy: encoder -> Linear -> (steer, accel)
    mean, unclipped. Key names match the SB3 policy's ``pi_features_extractor.encoder`` and
    ``action_net``, so its weights are a renamed subset of the policy's state dict."""

    arch = "rl"

    def __init__(self, latent_dim: int = 64):
        super().__init__()
        self.encoder = RLEncoder(latent_dim)
        self.action_net = nn.Linear(latent_dim, 2)

    def forward(self, image: torch.Tensor, speed: torch.Tensor, command: torch.Tensor
                ) -> torch.Tensor:
        return self.action_net(self.encoder(image, speed, command))


def observation_tensors(images: np.ndarray, speeds, commands) -> tuple[torch.Tensor, ...]:
    """B x 44 x 100 x 3 uint8, B speeds [m/s], B route codes -> the actor's three inputs."""
    img = torch.from_numpy(np.require(images, np.uint8, "W")).permute(0, 3, 1, 2).float() / 255.0
    speed = torch.as_tensor(np.asarray(speeds, np.float32).reshape(-1, 1))
    codes = torch.as_tensor(np.asarray(commands, np.int64).reshape(-1)).clamp(0, N_COMMAND_CODES - 1)
    return img, speed, nn.functional.one_hot(codes, N_COMMAND_CODES).float()


def load_actor(path: str | os.PathLike = WEIGHTS_FILE) -> tuple[RLActor, dict]:
    """Load shipped RL weights (weights_only=True); returns (actor in eval mode, meta)."""
    state, meta = read_weights(path, RLActor.arch, "run `make train-rl` to produce it")
    return load_state(RLActor(int(meta.get("latent_dim", 64))), state, Path(path)), meta


def learned_from_reward(meta: dict) -> bool:
    """Whether a weights record's policy was trained on reward (PPO), not only cloned."""
    return meta.get("stage", CLONED) != CLONED


class RLDriver(Driver):
    """Camera + speed + command -> control, with the RL pipeline's actor (deterministic).
    from_reward: refuse weights that learned from demonstrations only (the ``rl`` name)."""

    name = "bc_small"

    def __init__(self, weights: str | os.PathLike | None = None, num_threads: int | None = None,
                 from_reward: bool = False):
        path = Path(weights or (REWARD_WEIGHTS_FILE if from_reward else WEIGHTS_FILE))
        if from_reward and not path.is_file():
            raise WeightsError(f"no policy trained from reward ships ({path} is missing): "
                               "the behaviour-cloned one drives as bc_small; make "
                               "train-rl-reward trains one")
        self.actor, self.meta = load_actor(path)
        if from_reward and not learned_from_reward(self.meta):
            raise WeightsError(f"{path} learned from demonstrations only (stage "
                               f"{self.meta.get('stage', CLONED)!r}): rl drives a policy "
                               "trained from reward; drive this one as bc_small")
        self.name = "rl" if from_reward else "bc_small"
        if num_threads is not None:
            torch.set_num_threads(num_threads)
        # The first forward pays torch's one-off set-up; pay it here, before a node subscribes
        # and the world starts frame 0's clock on this driver.
        self.act(Observation(np.zeros((2 * RL_IMAGE_H, 2 * RL_IMAGE_W, 3), np.uint8), 0.0,
                             LANE_FOLLOW))

    @torch.inference_mode()
    def act(self, obs: Observation) -> Control:
        inputs = observation_tensors(downsample(obs.image)[None], [obs.speed_mps], [obs.command])
        return controls_from_action(self.actor(*inputs)[0].numpy())
