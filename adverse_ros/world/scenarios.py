"""Scenarios: a start on a lane route, its high-level route commands, a goal and an attack region.

The six scenarios of the paper (Sec. V): right_turn, left_turn and straight follow a lane;
intersection_right, intersection_left and intersection_straight cross the town's 3-way
junction. Routes are lane-centre polylines; commands are given by arc-length intervals.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..contract import CANVAS_PX, CONTROL_HZ, LANE_FOLLOW, LEFT, RIGHT, STRAIGHT
from .geometry import Polyline

SCENARIOS = ("right_turn", "left_turn", "straight",
             "intersection_right", "intersection_left", "intersection_straight")
# Training routes that come into the junction by the other two arms: with the scenarios they
# give the paper's six hijack configurations (Table IV), so they can be attacked too.
APPROACH_ROUTES = ("east_west", "stem_left", "stem_right")
ATTACK_SCENARIOS = SCENARIOS + APPROACH_ROUTES
DECAL_SIZE_M = 7.0        # [m] square attack patch, covering both lanes


@dataclass(frozen=True)
class AttackRegion:
    """Where the decal lies: centre (x, y) [m], yaw [rad] of the driving direction, size [m]."""

    x: float
    y: float
    yaw: float
    size_m: float = DECAL_SIZE_M

    @property
    def m_per_px(self) -> float:
        return self.size_m / CANVAS_PX

    def corners(self) -> np.ndarray:
        """4 x 2 corners [m] in canvas order: far-left, far-right, near-right, near-left."""
        return self.grid(2)[[0, 1, 3, 2]]

    def grid(self, n: int) -> np.ndarray:
        """n*n x 2 points [m] spanning the patch, row-major from the far-left corner."""
        h = self.size_m / 2
        u = np.linspace(h, -h, n)            # along the driving direction, far first
        v = np.linspace(h, -h, n)            # across, left first
        fwd = np.array([math.cos(self.yaw), math.sin(self.yaw)])
        left = np.array([-fwd[1], fwd[0]])
        uu, vv = np.meshgrid(u, v, indexing="ij")
        return np.array([self.x, self.y]) + uu.reshape(-1, 1) * fwd + vv.reshape(-1, 1) * left


@dataclass(frozen=True)
class Scenario:
    """A route through a town. commands: (s_from [m], s_to [m], code) intervals; elsewhere
    the command is LANE_FOLLOW."""

    name: str
    town: str
    route: Polyline
    commands: tuple[tuple[float, float, int], ...]
    attack: AttackRegion | None          # the default attack region (regions.py)
    max_frames: int
    start_speed_mps: float = 5.0
    event_s: float = 0.0                 # [m] along the route: the curve or junction ahead

    def command_at(self, s_m: float, override: int = 0) -> int:
        for s0, s1, code in self.commands:
            if s0 <= s_m <= s1:
                return override or code
        return LANE_FOLLOW


def frames_for(route: Polyline, cruise_mps: float = 6.0) -> int:
    """Episode length [frames]: the route at a modest cruise speed plus slack, in [60, 120]."""
    return frames_for_length(route.length, cruise_mps)


def frames_for_length(length_m: float, cruise_mps: float = 6.0) -> int:
    """Frames to drive length_m at cruise_mps plus slack, in [60, 120]."""
    return int(np.clip(math.ceil(length_m / cruise_mps * CONTROL_HZ) + 25, 60, 120))


COMMAND_BY_TURN = {"left": LEFT, "right": RIGHT, "straight": STRAIGHT}
