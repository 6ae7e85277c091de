"""The driver interface: one observation in, one control out, once per lockstep frame.

The types it speaks (Control, Observation, route-command codes) are the contract's, in
``adverse_ros.contract``.
"""
from __future__ import annotations

from abc import ABC, abstractmethod

from ..contract import Control, Observation


class Driver(ABC):
    """Base of every driver. Subclasses set ``name`` and implement ``act``."""

    name: str = "driver"
    uses_ground_truth: bool = False

    def reset(self) -> None:
        """Forget per-episode state. Called before each episode."""

    @abstractmethod
    def act(self, obs: Observation) -> Control:
        """Return the control for this frame."""
