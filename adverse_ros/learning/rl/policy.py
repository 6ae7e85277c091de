"""The SB3 side of the RL driver's network: the features extractor, the PPO model, and the
export of its actor half to a plain weight file the driver loads with weights_only=True.

Actor and critic each get their own RLEncoder (share_features_extractor=False): PPO's value
loss must not move the features that behaviour cloning taught the actor. net_arch is empty:
the encoder's branch latent feeds SB3's action_net / value_net directly.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from ...drivers.models import save_weights
from ...drivers.rl import RLActor, RLEncoder
from ...errors import ConfigError

ACTOR_PREFIXES = {"pi_features_extractor.encoder.": "encoder.", "action_net.": "action_net."}


class DrivingFeatures(BaseFeaturesExtractor):
    """SB3 features extractor over the env's Dict observation (preprocessed by SB3: image
    B x 3 x 44 x 100 in [0, 1], speed B x 1, command B x 6 one-hot)."""

    def __init__(self, observation_space: spaces.Dict, latent_dim: int = 64):
        super().__init__(observation_space, latent_dim)
        self.encoder = RLEncoder(latent_dim)

    def forward(self, obs: dict) -> torch.Tensor:
        return self.encoder(obs["image"], obs["speed"], obs["command"])


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyper-parameters for fine-tuning a cloned policy: small steps, a tight clip and an
    early stop on KL, so PPO refines the cloned driving instead of overwriting it."""

    n_steps: int = 256                  # per env per rollout
    batch_size: int = 128
    n_epochs: int = 4
    learning_rate: float = 5e-5         # 1e-4 moved the cloned policy far within 8k steps
    gamma: float = 0.97                 # ~3 s horizon at 10 Hz
    gae_lambda: float = 0.92
    clip_range: float = 0.1
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: float = 0.03
    steer_std: float = 0.08             # initial exploration std of the Gaussian policy
    accel_std: float = 0.15
    latent_dim: int = 64

    def __post_init__(self):
        checks = {"n_steps": (8, 8192), "batch_size": (8, 8192), "n_epochs": (1, 50),
                  "learning_rate": (1e-7, 1e-2), "gamma": (0.5, 1.0), "gae_lambda": (0.5, 1.0),
                  "clip_range": (0.01, 1.0), "ent_coef": (0.0, 1.0), "vf_coef": (0.0, 10.0),
                  "max_grad_norm": (0.01, 100.0), "target_kl": (1e-4, 1.0),
                  "steer_std": (1e-3, 1.0), "accel_std": (1e-3, 1.0), "latent_dim": (8, 512)}
        for name, (lo, hi) in checks.items():
            if not lo <= getattr(self, name) <= hi:
                raise ConfigError(f"ppo {name}={getattr(self, name)} is out of range [{lo}, {hi}]")


def ppo_hyperparameters(cfg: PPOConfig) -> dict:
    """PPO's constructor arguments from the config (also given to PPO.load, so that a run
    resumed from a checkpoint trains with the config of this code, not the saved one's)."""
    return dict(n_steps=cfg.n_steps, batch_size=cfg.batch_size, n_epochs=cfg.n_epochs,
                learning_rate=cfg.learning_rate, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda,
                clip_range=cfg.clip_range, ent_coef=cfg.ent_coef, vf_coef=cfg.vf_coef,
                max_grad_norm=cfg.max_grad_norm, target_kl=cfg.target_kl)


def make_ppo(env, cfg: PPOConfig, seed: int = 0) -> PPO:
    """A PPO model with the branched encoder for actor and critic, on CPU."""
    model = PPO(
        "MultiInputPolicy", env, **ppo_hyperparameters(cfg), seed=seed, device="cpu", verbose=0,
        policy_kwargs=dict(features_extractor_class=DrivingFeatures,
                           features_extractor_kwargs=dict(latent_dim=cfg.latent_dim),
                           share_features_extractor=False, net_arch=[]))
    set_exploration(model, cfg)
    return model


def set_exploration(model: PPO, cfg: PPOConfig) -> None:
    with torch.no_grad():
        model.policy.log_std.copy_(torch.tensor([math.log(cfg.steer_std), math.log(cfg.accel_std)]))


def actor_parameters(model: PPO) -> list[torch.nn.Parameter]:
    """The parameters of the actor: its encoder, action_net and log_std."""
    p = model.policy
    return [*p.pi_features_extractor.parameters(), *p.action_net.parameters(), p.log_std]


def actor_state(model: PPO) -> dict[str, torch.Tensor]:
    """The policy's actor weights under RLActor's key names."""
    return renamed(model.policy.state_dict(), ACTOR_PREFIXES)


def renamed(state: dict, prefixes: dict[str, str]) -> dict:
    """The entries of ``state`` under one of ``prefixes`` (old -> new), the prefix replaced."""
    return {new + key[len(old):]: value for key, value in state.items()
            for old, new in prefixes.items() if key.startswith(old)}


def export_actor(model: PPO, path: str | os.PathLike, meta: dict) -> Path:
    """Write the actor to ``path`` as an RLActor weight file (float16, weights_only)."""
    actor = RLActor(model.policy.pi_features_extractor.encoder.latent_dim)
    actor.load_state_dict(actor_state(model))
    return save_weights(actor, path, {**meta, "latent_dim": actor.encoder.latent_dim})
