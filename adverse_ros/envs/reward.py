"""The dense driving reward, in the spirit of CARLA's RL baseline (Dosovitskiy et al. 2017).

Per step (one 10 Hz control period of dt seconds), with every weight in RewardConfig:

    r =   progress_per_m       * min(metres of route progress in this step,
                                     progress_cap * target speed * dt)
        - speed_error_per_mps  * |speed - target speed| [m/s]
        - lane_offset_per_m    * distance from the lane centre line [m]
        - opposite_lane        * fraction of the footprint in the opposite lane
        - offroad              * fraction of the footprint on the sidewalk or offroad
        - collision_per_mps    * impact speed [m/s] (= collision intensity / mass)
    and once, at the end:  + goal,  - collision,  - off_route.

CARLA's baseline scores the change in distance to goal, speed, collision damage and the
sidewalk / opposite-lane fractions; here the speed term is an error to a target speed, so the
agent is not paid for speeding into curves. Progress is paid only up to the distance the target
speed covers in one step: uncapped, 1 m/s over the target earned 0.1 progress per step and
cost 0.05 in speed error, so speeding paid, and a first PPO run learned to drive 1.7x faster
until it crashed. Capped, the step reward peaks at the target speed: above it progress pays no
more and the speed error grows; below it both lose. The target speed is the expert's rule: a cruise
speed, lowered to sqrt(lateral_accel / curvature) in curves, and ramped down before them at
a comfortable deceleration. The lane-offset term is our addition: without it nothing scores
the drift from the lane centre until a wheel is already over a line.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..errors import ConfigError
from ..world.geometry import Polyline
from ..world.metrics import Infractions


@dataclass(frozen=True)
class RewardConfig:
    progress_per_m: float = 1.0         # per m of route progress
    progress_cap: float = 1.0           # progress paid up to this x target speed x dt [m]
    speed_error_per_mps: float = 0.1    # per m/s of |speed - target|
    lane_offset_per_m: float = 0.1      # per m from the lane centre
    opposite_lane: float = 2.0          # per step at a footprint fully in the opposite lane
    offroad: float = 2.0                # per step at a footprint fully off the road
    collision_per_mps: float = 1.0      # per m/s of impact speed
    collision: float = 10.0             # once, when a collision ends the episode
    off_route: float = 10.0             # once, when the car ends > 8 m from the route
    goal: float = 10.0                  # once, when the goal is reached
    cruise_mps: float = 7.0             # [m/s] target speed on straights
    lateral_accel_mps2: float = 2.5     # [m/s^2] sets the target speed in curves
    decel_mps2: float = 2.5             # [m/s^2] how early the target drops before a curve

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"reward {f.name}={value} must be finite and >= 0")
        for name in ("cruise_mps", "lateral_accel_mps2", "decel_mps2", "progress_cap"):
            if getattr(self, name) <= 0.0:
                raise ConfigError(f"reward {name}={getattr(self, name)} must be > 0")


def target_speed_profile(route: Polyline, cfg: RewardConfig) -> np.ndarray:
    """N target speeds [m/s], one per route sample: the corner speed, ramped down ahead of
    each curve so that v(s)^2 <= v_corner(s')^2 + 2 decel (s' - s) for every s' >= s."""
    kappa = np.abs(route.curvature())
    corner = np.minimum(cfg.cruise_mps, np.sqrt(cfg.lateral_accel_mps2 / np.maximum(kappa, 1e-6)))
    reach = corner ** 2 + 2.0 * cfg.decel_mps2 * route.s           # min over s' >= s, minus 2a s
    ahead = np.minimum.accumulate(reach[::-1])[::-1]
    return np.sqrt(np.maximum(ahead - 2.0 * cfg.decel_mps2 * route.s, 0.0))


def step_reward(cfg: RewardConfig, progress_m: float, speed_mps: float, target_mps: float,
                lane_offset_m: float, infractions: Infractions, impact_speed_mps: float,
                termination: str, dt_s: float) -> dict[str, float]:
    """The reward terms of one step of dt_s seconds (signed; their sum is the reward).
    Negative progress (backwards) is never capped."""
    paid_m = min(progress_m, cfg.progress_cap * target_mps * dt_s)
    terms = {
        "progress": cfg.progress_per_m * paid_m,
        "speed": -cfg.speed_error_per_mps * abs(speed_mps - target_mps),
        "lane_offset": -cfg.lane_offset_per_m * lane_offset_m,
        "opposite_lane": -cfg.opposite_lane * infractions.opposite_lane,
        "offroad": -cfg.offroad * infractions.offroad,
        "collision": -cfg.collision_per_mps * impact_speed_mps,
    }
    terms["terminal"] = {"goal": cfg.goal, "collision": -cfg.collision,
                         "off_route": -cfg.off_route}.get(termination, 0.0)
    return terms
