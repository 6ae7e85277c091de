"""The driver interface: one observation in, one control out, once per lockstep frame."""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

# CARLA 0.8 high-level route commands, as the CIL network uses them.
REACH_GOAL, LANE_FOLLOW, LEFT, RIGHT, STRAIGHT = 0, 2, 3, 4, 5
COMMAND_NAMES = {REACH_GOAL: "reach_goal", LANE_FOLLOW: "follow", LEFT: "left",
                 RIGHT: "right", STRAIGHT: "straight"}


@dataclass(frozen=True)
class Control:
    """Vehicle command. steer [-1, 1] (positive = right), throttle [0, 1], brake [0, 1]."""

    steer: float = 0.0
    throttle: float = 0.0
    brake: float = 0.0

    def clipped(self) -> "Control":
        return Control(float(np.clip(self.steer, -1.0, 1.0)),
                       float(np.clip(self.throttle, 0.0, 1.0)),
                       float(np.clip(self.brake, 0.0, 1.0)))


@dataclass(frozen=True)
class Observation:
    """What a driver sees at one frame.

    image: H x W x 3 uint8 RGB camera frame. speed_mps: forward speed [m/s].
    command: route command code. pose: ground-truth (x [m], y [m], yaw [rad]) in the map
    frame, and route: N x 2 [m] lane-centre polyline; only the expert may use those two.
    """

    image: np.ndarray
    speed_mps: float
    command: int
    stamp_s: float = 0.0
    pose: tuple[float, float, float] | None = None
    route: np.ndarray | None = field(default=None, repr=False)


class Driver(ABC):
    """Base of every driver. Subclasses set ``name`` and implement ``act``."""

    name: str = "driver"
    uses_ground_truth: bool = False

    def reset(self) -> None:
        """Forget per-episode state. Called before each episode."""

    @abstractmethod
    def act(self, obs: Observation) -> Control:
        """Return the control for this frame."""
