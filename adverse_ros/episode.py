"""Run one closed-loop episode in-process, with no ROS: the reference the graph is held to."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contract import Control
from .drivers.base import Driver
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
                perturb=None) -> EpisodeResult:
    """Drive one episode. perturb(k, control) -> control, if given, alters what is applied
    (noise injection for demonstrations) while the driver's own control is what is returned."""
    frame = world.reset(town, scenario, weather, seed, command_override, max_frames,
                        start_offset, route_name)
    driver.reset()
    route = world.scenario.route.xy if driver.uses_ground_truth else None
    controls = []
    while not frame.done:
        control = driver.act(frame.observation(route))
        controls.append(control)
        frame = world.step(perturb(len(controls) - 1, control) if perturb else control)
    summary = world.summary()
    summary["driver"] = driver.name
    return EpisodeResult(summary, list(world.frames), controls)
