"""A gymnasium environment over the ROS-free world: one episode of a scenario per reset.

    env = gymnasium.make("adverse_ros/Driving-v0")                 # or render_mode="rgb_array"
    obs, info = env.reset(seed=0, options={"scenario": "right_turn", "weather": "sunset"})
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    fast = gymnasium.make("adverse_ros/Driving-v0", observation="gray84")   # EnvConfig fields

Observation (Dict), by EnvConfig.observation:
  "driver" (default; what the shipped ``bc_small`` driver was trained on):
    image    44 x 100 x 3 uint8 RGB: the 200 x 88 camera frame downsampled 2x (INTER_AREA),
             exactly as the RL driver downsamples the contract's image
    speed    (1,) float32, forward speed [m/s]
    command  Discrete(6): the route-command code (2 follow, 3 left, 4 right, 5 straight)
  "gray84" (the cheap path: CARLA's RL baseline input, Dosovitskiy et al. 2017, code
  carla-simulator/reinforcement-learning: agent/asyncrl/run_train_test.py InputPreprocessor,
  n_images_to_accum=2 in agent/trained_model/args.txt):
    image    2 x 84 x 84 uint8 grayscale, [0] the newest frame, [1] the one before (reset
             fills both with the first), grey = floor(mean of R, G, B) as the baseline's
             np.mean; the world renders the camera's own frustum straight at 84 x 84, so the
             200 x 88 frame is never made
    speed, command as above; distance_to_goal (1,) float32 [m] along the route, capped
Action (EnvConfig.actions): "box", Box [-1, 1]^2 = (steer, acceleration); steer > 0 turns
right; acceleration is throttle and brake combined (> 0 throttle, < 0 brake), as
``controls_from_action`` maps it; "carla9", Discrete(9): CARLA's baseline's actions
(``drivers.a2c.CARLA_ACTIONS``).
Reward (EnvConfig.reward_kind): "dense", ``adverse_ros.envs.reward`` (documented there);
"carla", CARLA's baseline's (``adverse_ros.envs.carla_reward``); "carla_level", the same with
the sidewalk and opposite lane charged per step, not per change (an ablation).
Termination: collision, off_route (> 8 m from the route) and goal; the scenario's frame
limit truncates (a learner bootstraps past it), or with time_limit "terminate" ends the
episode as a failure does (A3C's rule: no value past any episode's end).
render(): render_mode "rgb_array" gives the world's camera frame (H x W x 3 uint8 RGB: 88 x
200, or 84 x 84 on the gray84 path), None gives None. "human" is not offered: the world has no
window (wrap "rgb_array" in gymnasium's HumanRendering where a display exists).

reset(seed=..., options=...) samples a route (EnvConfig.routes, else every scenario and
training route of the town), a weather, a small start offset and (start_spread > 0) a start
along the route from the env's seeded generator; options pin any of "town", "scenario" (a
scenario or training-route name),
"weather", "pattern" (a patterns.Pattern or its dict, painted as the scenario's decal) and
"start_offset" ((lateral [m], yaw [rad])). The same seed and options give the same trajectory.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import gymnasium
import numpy as np
from gymnasium import spaces

from ..contract import CONTROL_HZ, Control
from ..drivers.a2c import CARLA_ACTIONS, GRAY_FRAMES, GRAY_PX, grayscale
from ..drivers.rl import N_COMMAND_CODES, RL_IMAGE_H, RL_IMAGE_W, controls_from_action, downsample
from ..errors import ConfigError
from ..patterns.canvas import render
from ..patterns.families import Pattern
from ..world.camera import Camera
from ..world.geometry import project
from ..world.simulator import Frame, World, WorldConfig
from ..world.towns import load_town
from ..world.weather import WEATHERS
from .carla_reward import Measurements, carla_reward
from .reward import RewardConfig, step_reward, target_speed_profile

OPTION_KEYS = ("town", "scenario", "weather", "pattern", "start_offset")
OBSERVATIONS = ("driver", "gray84")
ACTION_SETS = ("box", "carla9")          # carla9: the baseline's 9 discrete actions
# dense: reward.py; carla: carla_reward.py; carla_level: the same with the lane terms
# charged per step (carla_reward.py's ablation)
CARLA_LANES = {"carla": "change", "carla_level": "level"}   # reward_kind -> carla_reward lanes
REWARDS = ("dense", *CARLA_LANES)
RENDER_MODES = (None, "rgb_array")
MAX_SPEED_MPS = 25.0
TIME_LIMITS = ("truncate", "terminate")
MAX_DISTANCE_M = 1000.0        # distance_to_goal is capped here (routes are 70 m today)


@dataclass(frozen=True)
class EnvConfig:
    town: str = "town_a"                    # where routes are sampled when no option pins one
    weathers: tuple[str, ...] = tuple(WEATHERS)
    routes: tuple[str, ...] = ()            # routes sampled; () = every route of the town
    observation: str = "driver"             # one of OBSERVATIONS (module docstring)
    actions: str = "box"                    # one of ACTION_SETS
    reward_kind: str = "dense"              # one of REWARDS
    start_lateral_m: float = 0.6            # start offset drawn in [-x, x] [m]
    start_yaw_rad: float = 0.08             # start heading offset drawn in [-x, x] [rad]
    start_spread: float = 0.0               # start drawn in [0, x] of the route's length
    time_limit: str = "truncate"            # the frame limit truncates (bootstrap) | terminates
    reward: RewardConfig = field(default_factory=RewardConfig)
    world: WorldConfig = field(default_factory=WorldConfig)

    def __post_init__(self):
        load_town(self.town)            # a packaged town or a town file; else one line
        bad = [w for w in self.weathers if w not in WEATHERS] or ([] if self.weathers else ["(none)"])
        if bad:
            raise ConfigError(f"env weathers {bad} invalid; valid: {', '.join(WEATHERS)}")
        bad = [r for r in self.routes if r not in route_names(self.town)]
        if bad:
            raise ConfigError(f"env routes {bad} are not routes of {self.town}; valid: "
                              f"{', '.join(route_names(self.town))}")
        if self.observation not in OBSERVATIONS:
            raise ConfigError(f"env observation={self.observation!r}; valid: "
                              f"{', '.join(OBSERVATIONS)}")
        for name, valid in (("actions", ACTION_SETS), ("reward_kind", REWARDS)):
            if getattr(self, name) not in valid:
                raise ConfigError(f"env {name}={getattr(self, name)!r}; valid: {', '.join(valid)}")
        if not 0.0 <= self.start_lateral_m <= 1.5:
            raise ConfigError(f"env start_lateral_m={self.start_lateral_m} is out of range [0, 1.5]")
        if not 0.0 <= self.start_yaw_rad <= 0.5:
            raise ConfigError(f"env start_yaw_rad={self.start_yaw_rad} is out of range [0, 0.5]")
        if not 0.0 <= self.start_spread <= 0.8:
            raise ConfigError(f"env start_spread={self.start_spread} is out of range [0, 0.8]")
        if self.time_limit not in TIME_LIMITS:
            raise ConfigError(f"env time_limit={self.time_limit!r}; valid: {', '.join(TIME_LIMITS)}")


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


def _make_world(cfg: EnvConfig) -> World:
    if cfg.observation != "gray84":
        return World(cfg.world)
    cam = cfg.world.camera
    world = World(replace(cfg.world, camera=replace(cam, width_px=GRAY_PX, height_px=GRAY_PX)))
    # The configured camera's frustum (100 x 55 deg at 200 x 88), squeezed into 84 x 84 pixels
    # as the baseline's resize squeezed its frame: the agent sees what every other driver sees,
    # and the attack's in-view test is unchanged.
    world.camera.projection = Camera(cam).projection
    return world


class DrivingEnv(gymnasium.Env):
    """One closed-loop driving episode per reset (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None):
        if render_mode == "human":
            raise ConfigError("render_mode='human' is not supported: the world renders off-screen "
                              "with no window; use 'rgb_array' (gymnasium's HumanRendering can "
                              "show those frames where a display exists)")
        if render_mode not in RENDER_MODES:
            raise ConfigError(f"render_mode={render_mode!r}; valid: None, 'rgb_array'")
        self.cfg = config or EnvConfig()
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.cfg.world.control_hz}
        obs = {"speed": spaces.Box(0.0, MAX_SPEED_MPS, (1,), np.float32),
               "command": spaces.Discrete(N_COMMAND_CODES)}
        if self.cfg.observation == "gray84":
            obs["image"] = spaces.Box(0, 255, (GRAY_FRAMES, GRAY_PX, GRAY_PX), np.uint8)
            obs["distance_to_goal"] = spaces.Box(0.0, MAX_DISTANCE_M, (1,), np.float32)
            self._stack = np.zeros((GRAY_FRAMES, GRAY_PX, GRAY_PX), np.uint8)
        else:
            obs["image"] = spaces.Box(0, 255, (RL_IMAGE_H, RL_IMAGE_W, 3), np.uint8)
            self._stack = None
        self.observation_space = spaces.Dict(obs)
        self.action_space = (spaces.Discrete(len(CARLA_ACTIONS)) if self.cfg.actions == "carla9"
                             else spaces.Box(-1.0, 1.0, (2,), np.float32))
        self.world = _make_world(self.cfg)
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
        if town == self.cfg.town and self.cfg.routes:
            routes = self.cfg.routes
        scenario = options.get("scenario") or routes[int(rng.integers(len(routes)))]
        weather = options.get("weather") or self.cfg.weathers[int(rng.integers(len(self.cfg.weathers)))]
        offset = options.get("start_offset")
        if offset is None:
            offset = (float(rng.uniform(-self.cfg.start_lateral_m, self.cfg.start_lateral_m)),
                      float(rng.uniform(-self.cfg.start_yaw_rad, self.cfg.start_yaw_rad)))
        world_seed = int(rng.integers(2 ** 31))
        self.world.load_town(town)
        # drawn after the rest, so a start_spread of 0 keeps every earlier seed's episode
        start_s = (float(rng.uniform(0.0, self.cfg.start_spread))
                   * self.world.town.route(scenario).route.length if self.cfg.start_spread else 0.0)
        self.world.set_decal(_pattern_canvas(options.get("pattern")))
        self.frame = self.world.reset(town, scenario, weather, world_seed,
                                      start_offset=tuple(offset), route_name=scenario,
                                      start_s=start_s)
        self._route = self.world.scenario.route
        self._target = target_speed_profile(self._route, self.cfg.reward)
        self._route_idx = project(self._route, self.frame.state.x, self.frame.state.y)[0]
        self.episode_return, self._damage = 0.0, 0.0
        if self._stack is not None:
            self._stack[:] = grayscale(self.frame.image)   # the baseline's first step: all alike
        return self._observation(), self._info({})

    def step(self, action):
        if self.frame is None or self.frame.done:
            raise ConfigError("step() called without a running episode; call reset() first")
        if self.cfg.actions == "carla9":
            action = CARLA_ACTIONS[int(np.asarray(action).reshape(()))]
        control = controls_from_action(action)
        prev = self.frame
        self.frame = frame = self.world.step(control)
        st = frame.state
        self._route_idx, lane_offset = project(self._route, st.x, st.y, self._route_idx)
        if self.cfg.reward_kind in CARLA_LANES:
            before = self._measurements(prev)
            self._damage += frame.infractions.collision_intensity
            terms = carla_reward(before, self._measurements(frame),
                                 CARLA_LANES[self.cfg.reward_kind])
        else:
            impact = frame.infractions.collision_intensity / self.cfg.world.vehicle.mass_kg
            terms = step_reward(self.cfg.reward, prev.distance_to_goal_m - frame.distance_to_goal_m,
                                st.speed_mps, float(self._target[self._route_idx]), lane_offset,
                                frame.infractions, impact, frame.termination,
                                1.0 / self.cfg.world.control_hz)
        reward = float(sum(terms.values()))
        self.episode_return += reward
        ends = ("goal", "collision", "off_route") + (
            ("frame_limit",) if self.cfg.time_limit == "terminate" else ())
        terminated = frame.termination in ends
        truncated = frame.done and not terminated
        info = self._info(terms, control)
        if frame.done:
            info["summary"] = self.world.summary()
        if self._stack is not None:
            self._stack[1:] = self._stack[:-1].copy()
            self._stack[0] = grayscale(frame.image)
        return self._observation(), reward, terminated, truncated, info

    def render(self):
        return None if self.frame is None or self.render_mode is None else self.frame.image.copy()

    def close(self):
        self.world.close()

    # -- helpers ------------------------------------------------------------------------------
    def _observation(self) -> dict:
        f = self.frame
        obs = {"speed": np.array([min(f.state.speed_mps, MAX_SPEED_MPS)], np.float32),
               "command": int(f.command)}
        if self._stack is None:
            obs["image"] = downsample(f.image)
        else:
            obs["image"] = self._stack.copy()
            obs["distance_to_goal"] = np.array([min(f.distance_to_goal_m, MAX_DISTANCE_M)],
                                               np.float32)
        return obs

    def _measurements(self, f: Frame) -> Measurements:
        """CARLA's reward inputs at frame f (the episode's collision damage so far)."""
        return Measurements(f.distance_to_goal_m, f.state.speed_mps, self._damage,
                            f.infractions.offroad, f.infractions.opposite_lane)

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


def make_env(config: EnvConfig | None = None, render_mode: str | None = None,
             **overrides) -> DrivingEnv:
    """Entry point of the registered id (and a picklable factory for SubprocVecEnv).
    overrides are EnvConfig fields: gymnasium.make(ENV_ID, observation="gray84")."""
    if overrides:
        names = [f.name for f in fields(EnvConfig)]
        unknown = sorted(set(overrides) - set(names))
        if unknown:
            raise ConfigError(f"unknown env arguments {unknown}; valid: config, render_mode, "
                              f"{', '.join(names)}")
        # gymnasium.make kwargs arrive as lists where a config holds tuples
        overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()}
        config = replace(config or EnvConfig(), **overrides)
    return DrivingEnv(config, render_mode)
