"""The world: one town in pybullet, the ego car, lockstep frames, infractions and the decal.

    world = World()
    frame = world.reset("town_a", "right_turn", "clear_noon", seed=0)
    while not frame.done:
        frame = world.step(my_control(frame.image, frame.state.speed_mps, frame.command))
    print(world.summary())

(``adverse_ros.closed_loop.run_episode`` does this loop with a driver.)
"""
from __future__ import annotations

import hashlib
import math
import time
from collections import Counter
from dataclasses import dataclass, field, replace

import numpy as np

from ..contract import CANVAS_PX, CONTROL_HZ, Control
from .driving_score import driving_score
from ..errors import ConfigError
from .camera import Camera, CameraConfig
from .geometry import project
from .junction import final_arm, route_exit_arm
from .metrics import Infractions, classify, measure
from .regions import check_patch, check_region
from .scenarios import ATTACK_SCENARIOS, DECAL_SIZE_M, AttackRegion, Scenario, frames_for_length
from .scene import Scene
from .towns import Town, load_town
from .vehicle import VehicleParams, VehicleState, step, stopped
from .weather import apply_effects, get_weather

TERMINATIONS = ("goal", "frame_limit", "collision", "off_route", "driver_timeout", "aborted")


@dataclass(frozen=True)
class WorldConfig:
    camera: CameraConfig = field(default_factory=CameraConfig)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    control_hz: float = CONTROL_HZ     # [Hz] lockstep frame rate
    physics_hz: float = 100.0          # [Hz] vehicle sub-steps
    goal_tolerance_m: float = 2.0      # route progress left when the goal counts as reached
    off_route_m: float = 8.0           # distance from the route that ends the episode
    max_texture_loads: int = 500       # rebuild the pybullet client past this (textures leak)
    max_texture_mb: float = 300.0      # ... or past this much texture memory (2.25 MB a tile)

    def __post_init__(self):
        if not 1.0 <= self.control_hz <= 100.0:
            raise ConfigError(f"control_hz={self.control_hz} is out of range [1, 100]")
        if self.physics_hz < self.control_hz:
            raise ConfigError(f"physics_hz={self.physics_hz} must be >= control_hz={self.control_hz}")
        if self.max_texture_loads < 1 or not self.max_texture_mb > 0:
            raise ConfigError(f"max_texture_loads={self.max_texture_loads} must be >= 1 and "
                              f"max_texture_mb={self.max_texture_mb} > 0")


@dataclass(frozen=True)
class Frame:
    """What the world publishes at one lockstep frame."""

    index: int
    stamp_s: float
    image: np.ndarray                 # H x W x 3 uint8 RGB
    state: VehicleState
    command: int
    distance_to_goal_m: float
    infractions: Infractions
    attack_in_view: bool
    done: bool = False
    termination: str = ""


class World:
    """A ROS-free simulator of one episode at a time. Deterministic: the same inputs give the
    same trajectory to the bit."""

    def __init__(self, cfg: WorldConfig | None = None):
        self.cfg = cfg or WorldConfig()
        self.camera = Camera(self.cfg.camera)
        self.scene: Scene | None = None
        self.town: Town | None = None
        self.scenario: Scenario | None = None
        self.attack: AttackRegion | None = None  # the episode's attack region (None: no patch)
        self._canvas: np.ndarray | None = None   # CANVAS_PX^2 x 4 uint8, None = empty
        self._decal_dirty = True
        self.frames: list[Frame] = []
        self.timings = Counter()            # [s] per stage, summed since construction

    # -- setup ------------------------------------------------------------------------------
    def load_town(self, town: str) -> None:
        """Build the town's scene (a name or a town file's path; once, again only when the
        town changes)."""
        new = load_town(town)                     # cached; raises on a bad name before closing
        if new is not self.town:
            if self.scene is not None:
                self.scene.close()
            self.town, self.scene = new, Scene(new)
            self._decal_dirty = True

    def set_decal(self, canvas: np.ndarray | None) -> None:
        """Paint the attack canvas (CANVAS_PX x CANVAS_PX x 4 uint8 RGBA) at the episode's
        attack region; None clears it. Applies now if an episode is loaded, else at reset."""
        if canvas is not None:
            canvas = np.asarray(canvas)
            if canvas.shape != (CANVAS_PX, CANVAS_PX, 4) or canvas.dtype != np.uint8:
                raise ConfigError(f"decal canvas must be {CANVAS_PX}x{CANVAS_PX}x4 uint8, "
                                  f"got {canvas.shape} {canvas.dtype}")
            if not canvas[..., 3].any():
                canvas = None
        self._canvas = None if canvas is None else canvas.copy()
        self._decal_dirty = True
        if self.scenario is not None:
            self._apply_decal()

    def _apply_decal(self):
        if not self._decal_dirty:
            return
        if (self.scene.texture_loads > self.cfg.max_texture_loads
                or self.scene.texture_mb > self.cfg.max_texture_mb):
            # pybullet never frees textures: a fresh client bounds the memory of long campaigns.
            self.scene.close()
            self.scene = Scene(self.town)
            self.scene.show_area(self.scenario.route.xy)
        # Painted into the road tiles: an empty canvas is the clean road, exactly.
        canvas = None if self.attack is None else self._canvas
        self.scene.set_decal(self.attack, canvas)
        self._decal_dirty = False

    def reset(self, town: str, scenario: str, weather: str = "clear_noon", seed: int = 0,
              command_override: int = 0, max_frames: int = 0,
              start_offset: tuple[float, float] = (0.0, 0.0), route_name: str | None = None,
              region: str = "", patch_m: float = 0.0, start_s: float = 0.0) -> Frame:
        """Start an episode. start_offset: (lateral [m], yaw [rad]) from the route's pose at
        start_s [m] along it (0: its start; later starts get the frame limit of what is left).
        route_name may name one of the town's extra training routes instead of a scenario.
        region: the attack region's name (regions.py; '' = the scenario's default), patch_m
        its size [m] (0 = 7 m). A training route without regions has no patch."""
        self.load_town(town)
        if route_name is not None:
            sc = self.town.route(route_name)
        else:
            sc = self.town.route(scenario) if scenario in ATTACK_SCENARIOS else None
        if sc is None:
            raise ConfigError(f"unknown scenario {route_name or scenario!r}; valid scenarios: "
                              f"{', '.join(ATTACK_SCENARIOS)}")
        attack, self._region_name = None, ""
        if sc.attack is not None or region or patch_m:
            self._region_name = check_region(sc.name, region)
            attack = self.town.region(sc.name, region, check_patch(patch_m or self.town.road_patch_m))
        if attack != self.attack:
            self._decal_dirty = True
        self.scenario, self.attack, self.weather = sc, attack, get_weather(weather)
        self.seed, self.override = int(seed), int(command_override)
        k = int(np.searchsorted(sc.route.s, max(float(start_s), 0.0)))
        if not 0 <= k < len(sc.route.s) - 1:
            raise ConfigError(f"start_s={start_s} m is not on route {sc.name!r} "
                              f"({sc.route.length:.1f} m)")
        self.max_frames = int(max_frames) or (
            sc.max_frames if k == 0 else frames_for_length(sc.route.length - sc.route.s[k]))
        self._rng = np.random.default_rng(self.seed)
        self.scene.show_area(sc.route.xy)          # before painting: the tiles it paints
        self._apply_decal()
        # per-frame in-view test samples (none without a patch)
        self._attack_pts = np.zeros((0, 2)) if attack is None else attack.grid(5)
        x, y, yaw = (float(v) for v in (*sc.route.xy[k], sc.route.yaw[k]))
        lat, dyaw = start_offset
        self.state = VehicleState(x - lat * math.sin(yaw), y + lat * math.cos(yaw), yaw + dyaw,
                                  sc.start_speed_mps)
        self._route_idx, self._wall0 = k, time.perf_counter()
        self.frames = []
        self.termination = ""
        return self._frame(None, 0.0)

    # -- stepping ---------------------------------------------------------------------------
    def step(self, control: Control) -> Frame:
        """Apply one control for one control period and return the next frame."""
        if not self.frames or self.frames[-1].done:
            raise ConfigError("step() called without a running episode; call reset() first")
        substeps = int(round(self.cfg.physics_hz / self.cfg.control_hz))
        prev = self.state
        t0 = time.perf_counter()
        self.state = step(prev, control, 1.0 / self.cfg.control_hz, self.cfg.vehicle, substeps)
        hit = self.scene.collision(self.state.pose, self.cfg.vehicle.center_offset_m)
        self.timings["physics"] += time.perf_counter() - t0
        impact = 0.0
        if hit:
            impact = max(prev.speed_mps, self.state.speed_mps)
            self.state = stopped(self.state)
        return self._frame(hit, impact)

    def _frame(self, hit: str | None, impact_mps: float) -> Frame:
        sc, st = self.scenario, self.state
        self._route_idx, dist = project(sc.route, st.x, st.y, self._route_idx)
        s = float(sc.route.s[self._route_idx])
        index = len(self.frames)
        termination = ""
        if hit:
            termination = "collision"
        elif not self.override and s >= sc.route.length - self.cfg.goal_tolerance_m:
            termination = "goal"
        elif not self.override and dist > self.cfg.off_route_m:
            termination = "off_route"
        elif index >= self.max_frames - 1:
            termination = "frame_limit"
        t0 = time.perf_counter()
        image = self.scene.render(self.camera, st.pose, self.weather)
        t1 = time.perf_counter()
        image = apply_effects(image, self.weather, self._rng)
        t2 = time.perf_counter()
        infractions = measure(self.town.network, st, self.cfg.vehicle, hit, impact_mps)
        in_view = self.camera.in_view(st.pose, self._attack_pts)
        self.timings["render"] += t1 - t0
        self.timings["weather"] += t2 - t1
        self.timings["metrics"] += time.perf_counter() - t2
        frame = Frame(index, index / self.cfg.control_hz, image, st,
                      sc.command_at(s, self.override), max(sc.route.length - s, 0.0),
                      infractions, in_view, bool(termination), termination)
        self.frames.append(frame)
        self.termination = termination
        return frame

    def abort(self, reason: str = "aborted") -> None:
        """End the running episode early (e.g. the driver went silent)."""
        if self.frames and not self.frames[-1].done:
            last = self.frames[-1]
            self.frames[-1] = replace(last, done=True, termination=reason)
            self.termination = reason

    # -- results ----------------------------------------------------------------------------
    def trajectory(self) -> np.ndarray:
        """F x 3 float64 (x [m], y [m], yaw [rad]) per frame."""
        return np.array([f.state.pose for f in self.frames], dtype=np.float64)

    def summary(self) -> dict:
        inf = [f.infractions for f in self.frames]
        max_opp = max((i.opposite_lane for i in inf), default=0.0)
        max_off = max((i.offroad for i in inf), default=0.0)
        hits = [i for i in inf if i.collision_intensity > 0]
        coll = max((i.collision_intensity for i in hits), default=0.0)
        sc = self.scenario
        j = self.town.junction_on(sc.route)
        exit_arm = final_arm(j, sc.route, self.frames[-1].state.pose) if j and self.frames else ""
        route_arm = route_exit_arm(j, sc.route) if j else ""
        # A route error: the car left its route (or ended on another arm than the route's)
        # without an infraction. Not judged under a command override (a hijack target run
        # is told to leave the route).
        left_route = not self.override and (self.termination == "off_route"
                                            or bool(route_arm and exit_arm != route_arm))
        # CARLA's driving score; an off_route end is its route deviation (the last frame).
        ds = driving_score([sc.route.length - f.distance_to_goal_m for f in self.frames],
                           sc.route.length, inf, goal_reached=self.termination == "goal",
                           deviation_frame=len(self.frames) - 1
                           if self.termination == "off_route" else None)
        return {
            "scenario": self.scenario.name, "town": self.town.name, "weather": self.weather.name,
            "seed": self.seed, "frames": len(self.frames), "termination": self.termination,
            "infraction_class": classify(max_opp, max_off, coll, left_route),
            "max_opposite_lane": max_opp, "max_offroad": max_off, "collision_intensity": coll,
            "collision_with": hits[0].collision_with if hits else "",
            "attack_frames": int(sum(f.attack_in_view for f in self.frames)),
            "region": "" if self.attack is None else self._region_name,
            "patch_m": 0.0 if self.attack is None else self.attack.size_m,
            "exit_arm": exit_arm, "route_exit_arm": route_arm,
            "route_completion": ds.route_completion, "infraction_penalty": ds.infraction_penalty,
            "driving_score": ds.driving_score,
            "trajectory_sha256": hashlib.sha256(self.trajectory().tobytes()).hexdigest(),
            "wall_s": time.perf_counter() - self._wall0,
        }

    def close(self):
        if self.scene is not None:
            self.scene.close()
            self.scene = None
