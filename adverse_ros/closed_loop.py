"""Run one closed-loop episode in-process, with no ROS: the reference the graph is held to."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contract import Control
from .drivers.base import Driver
from .drivers.feed import DriverFeed
from .world.simulator import Frame, World


@dataclass
class EpisodeResult:
    summary: dict
    frames: list[Frame]
    controls: list[Control]     # controls[k] answers frames[k]

    @property
    def steer(self) -> np.ndarray:
        return np.array([c.steer for c in self.controls])


def run_episode(world: World, driver: Driver, town: str, scenario: str, weather: str = "clear_noon",
                seed: int = 0, command_override: int = 0, max_frames: int = 0,
                start_offset: tuple[float, float] = (0.0, 0.0), route_name: str | None = None,
                perturb=None, region: str = "", patch_m: float = 0.0) -> EpisodeResult:
    """Drive one episode. perturb(k, control) -> control, if given, alters what is applied
    (noise injection for demonstrations) while the driver's own control is what is returned.
    region / patch_m: the attack region and its size [m] (World.reset)."""
    frame = world.reset(town, scenario, weather, seed, command_override, max_frames,
                        start_offset, route_name, region=region, patch_m=patch_m)
    feed = DriverFeed(driver)
    route = world.scenario.route.xy
    controls = []
    while not frame.done:
        stamp_ns = round(frame.stamp_s * 1e9)
        feed.start_frame(stamp_ns)
        control = feed.act(frame.image, frame.state.speed_mps, frame.command, stamp_ns,
                           frame.state.pose, route)
        controls.append(control)
        frame = world.step(perturb(len(controls) - 1, control) if perturb else control)
    summary = world.summary()
    summary["driver"] = driver.name
    return EpisodeResult(summary, list(world.frames), controls)
