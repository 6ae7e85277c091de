"""A gymnasium environment over the ROS-free world: one episode of a scenario per reset.

    env = gymnasium.make("adverse_ros/Driving-v0")
    obs, info = env.reset(seed=0, options={"scenario": "right_turn", "weather": "sunset"})
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Observation (Dict):
    image    44 x 100 x 3 uint8 RGB: the 200 x 88 camera frame downsampled 2x (INTER_AREA),
             exactly as the RL driver downsamples the contract's image
    speed    (1,) float32, forward speed [m/s]
    command  Discrete(6): the route-command code (2 follow, 3 left, 4 right, 5 straight)
Action: Box [-1, 1]^2 = (steer, acceleration); steer > 0 turns right; acceleration is
throttle and brake combined (> 0 throttle, < 0 brake), as ``controls_from_action`` maps it.
Reward: ``adverse_ros.envs.reward`` (dense; documented there).
Termination: collision, off_route (> 8 m from the route) and goal; the scenario's frame
limit truncates.

reset(seed=..., options=...) samples a town_a route (the six scenarios and the extra training
routes), a weather and a small start offset from the env's seeded generator; options pin any
of "town", "scenario" (a scenario or training-route name), "weather", "pattern" (a
patterns.Pattern or its dict, painted as the scenario's decal) and "start_offset"
((lateral [m], yaw [rad])). The same seed and options give the same trajectory.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium
import numpy as np
from gymnasium import spaces

from ..contract import Control
from ..drivers.rl import (N_COMMAND_CODES, RL_IMAGE_H, RL_IMAGE_W, controls_from_action,
                          downsample)
from ..errors import ConfigError
from ..patterns import Pattern, render
from ..world.geometry import project
from ..world.simulator import Frame, World, WorldConfig
from ..world.towns import TOWNS, load_town
from ..world.weather import WEATHERS
from .reward import RewardConfig, step_reward, target_speed_profile

OPTION_KEYS = ("town", "scenario", "weather", "pattern", "start_offset")
MAX_SPEED_MPS = 25.0


@dataclass(frozen=True)
class EnvConfig:
    town: str = "town_a"                    # where routes are sampled when no option pins one
    weathers: tuple[str, ...] = tuple(WEATHERS)
    start_lateral_m: float = 0.6            # start offset drawn in [-x, x] [m]
    start_yaw_rad: float = 0.08             # start heading offset drawn in [-x, x] [rad]
    reward: RewardConfig = field(default_factory=RewardConfig)
    world: WorldConfig = field(default_factory=WorldConfig)

    def __post_init__(self):
        if self.town not in TOWNS:
            raise ConfigError(f"env town={self.town!r}; valid towns: {', '.join(TOWNS)}")
        bad = [w for w in self.weathers if w not in WEATHERS] or ([] if self.weathers else ["(none)"])
        if bad:
            raise ConfigError(f"env weathers {bad} invalid; valid: {', '.join(WEATHERS)}")
        if not 0.0 <= self.start_lateral_m <= 1.5:
            raise ConfigError(f"env start_lateral_m={self.start_lateral_m} is out of range [0, 1.5]")
        if not 0.0 <= self.start_yaw_rad <= 0.5:
            raise ConfigError(f"env start_yaw_rad={self.start_yaw_rad} is out of range [0, 0.5]")


def route_names(town: str) -> tuple[str, ...]:
    """Every route an episode can follow in a town: its scenarios and training routes."""
    t = load_town(town)
    return tuple(sorted({**t.scenarios, **t.training_routes}))


def _pattern_canvas(pattern) -> np.ndarray | None:
    if pattern is None:
        return None
    if isinstance(pattern, dict):
        pattern = Pattern.from_dict(pattern)
    if not isinstance(pattern, Pattern):
        raise ConfigError(f"option pattern must be a Pattern or its dict, got {type(pattern).__name__}")
    return render(pattern) if pattern.lines else None


class DrivingEnv(gymnasium.Env):
    """One closed-loop driving episode per reset (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode={render_mode!r}; valid: None, 'rgb_array'")
        self.cfg = config or EnvConfig()
        self.render_mode = render_mode
        self.observation_space = spaces.Dict({
            "image": spaces.Box(0, 255, (RL_IMAGE_H, RL_IMAGE_W, 3), np.uint8),
            "speed": spaces.Box(0.0, MAX_SPEED_MPS, (1,), np.float32),
            "command": spaces.Discrete(N_COMMAND_CODES),
        })
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.world = World(self.cfg.world)
        self.frame: Frame | None = None

    # -- gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(OPTION_KEYS))
        if unknown:
            raise ConfigError(f"unknown reset options {unknown}; valid: {', '.join(OPTION_KEYS)}")
        rng = self.np_random
        town = options.get("town", self.cfg.town)
        routes = route_names(town)                       # raises on an unknown town
        scenario = options.get("scenario") or routes[int(rng.integers(len(routes)))]
        weather = options.get("weather") or self.cfg.weathers[int(rng.integers(len(self.cfg.weathers)))]
        offset = options.get("start_offset")
        if offset is None:
            offset = (float(rng.uniform(-self.cfg.start_lateral_m, self.cfg.start_lateral_m)),
                      float(rng.uniform(-self.cfg.start_yaw_rad, self.cfg.start_yaw_rad)))
        world_seed = int(rng.integers(2 ** 31))
        self.world.load_town(town)
        self.world.set_decal(_pattern_canvas(options.get("pattern")))
        self.frame = self.world.reset(town, scenario, weather, world_seed,
                                      start_offset=tuple(offset), route_name=scenario)
        self._route = self.world.scenario.route
        self._target = target_speed_profile(self._route, self.cfg.reward)
        self._route_idx = project(self._route, self.frame.state.x, self.frame.state.y)[0]
        self.episode_return = 0.0
        return self._observation(), self._info({})

    def step(self, action):
        if self.frame is None or self.frame.done:
            raise ConfigError("step() called without a running episode; call reset() first")
        control = controls_from_action(action)
        prev = self.frame
        self.frame = frame = self.world.step(control)
        st = frame.state
        self._route_idx, lane_offset = project(self._route, st.x, st.y, self._route_idx)
        impact = frame.infractions.collision_intensity / self.cfg.world.vehicle.mass_kg
        terms = step_reward(self.cfg.reward, prev.distance_to_goal_m - frame.distance_to_goal_m,
                            st.speed_mps, float(self._target[self._route_idx]), lane_offset,
                            frame.infractions, impact, frame.termination,
                            1.0 / self.cfg.world.control_hz)
        reward = float(sum(terms.values()))
        self.episode_return += reward
        terminated = frame.termination in ("goal", "collision", "off_route")
        truncated = frame.done and not terminated
        info = self._info(terms, control)
        if frame.done:
            info["summary"] = self.world.summary()
        return self._observation(), reward, terminated, truncated, info

    def render(self):
        return None if self.frame is None or self.render_mode is None else self.frame.image.copy()

    def close(self):
        self.world.close()

    # -- helpers ------------------------------------------------------------------------------
    def _observation(self) -> dict:
        f = self.frame
        return {"image": downsample(f.image),
                "speed": np.array([min(f.state.speed_mps, MAX_SPEED_MPS)], np.float32),
                "command": int(f.command)}

    def _info(self, terms: dict, control: Control | None = None) -> dict:
        f, sc = self.frame, self.world.scenario
        info = {"town": self.world.town.name, "scenario": sc.name, "weather": self.world.weather.name,
                "frame": f.index, "termination": f.termination,
                "distance_to_goal_m": f.distance_to_goal_m, "reward_terms": terms,
                "pose": f.state.pose, "opposite_lane": f.infractions.opposite_lane,
                "offroad": f.infractions.offroad}
        if control is not None:
            info["control"] = (control.steer, control.throttle, control.brake)
        return info


def make_env(config: EnvConfig | None = None) -> DrivingEnv:
    """Entry point of the registered id (and a picklable factory for SubprocVecEnv)."""
    return DrivingEnv(config)

