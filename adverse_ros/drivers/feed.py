"""Frames in, controls out, the way the driver contract says: a driver is reset when the
stamps jump to a new episode, and only a ground-truth driver gets the pose and the route.

The driver node (live frames) and redrive (recorded frames) both feed drivers through it,
so a driver sees a recorded episode exactly as it saw the live one.
"""
from __future__ import annotations

import numpy as np

from ..contract import Control, Observation, is_new_episode


class DriverFeed:
    """Wraps one driver. ``start_frame(stamp_ns)`` once per frame, then ``act(...)``."""

    def __init__(self, driver):
        self.driver = driver
        self.ground_truth = bool(getattr(driver, "uses_ground_truth", False))
        self.last_stamp_ns: int | None = None
        self.episode_start_ns: int | None = None

    def start_frame(self, stamp_ns: int) -> bool:
        """Note a frame; reset the driver if it starts a new episode (returned True)."""
        if stamp_ns == self.last_stamp_ns:
            return False
        new = is_new_episode(self.last_stamp_ns, stamp_ns)
        if new:
            self.episode_start_ns = stamp_ns
            reset = getattr(self.driver, "reset", None)
            if reset:
                reset()
        self.last_stamp_ns = stamp_ns
        return new

    def act(self, image: np.ndarray, speed_mps: float, command: int, stamp_ns: int,
            pose: tuple[float, float, float], route: np.ndarray | None) -> Control:
        """The driver's control for one frame (image H x W x 3 uint8, pose (x, y, yaw))."""
        obs = Observation(image, float(speed_mps), int(command), stamp_ns * 1e-9, pose,
                          route if self.ground_truth else None)
        return self.driver.act(obs)
