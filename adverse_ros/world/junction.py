"""The arms of a town's 3-way junction, and which one a car took.

Both towns are built around one junction in a local frame: the ``west_arm`` (local -x), the
``east_arm`` (+x, on through the curves) and the ``stem`` (-y). A route through the junction
leaves by one arm; a car that ends its episode on another arm, with no infraction, made a
route error (went straight where it should have turned, turned where it should have gone
straight, or took the other exit). Route errors end about 3 m past the junction box (the
episode stops 8 m off the route), so the arm is named from the final position, and from
the heading while the car is still inside the box.
"""
from __future__ import annotations

import math

import numpy as np

from ..contract import LEFT, RIGHT, STRAIGHT
from ..errors import ConfigError
from .geometry import Polyline, wrap_angle
from .roads import HALF_ROAD_M, Junction

ARMS = ("west_arm", "east_arm", "stem")
OUTWARD_DEG = {"east_arm": 0.0, "west_arm": 180.0, "stem": -90.0}   # local heading leaving by it
TURN_DEG = {STRAIGHT: 0.0, LEFT: 90.0, RIGHT: -90.0}
BOX_HALF_M = HALF_ROAD_M + 1.5     # [m] within this (local |x|, |y|) the car is in the box
NEAR_M = 60.0                      # [m] a car ending farther from the centre is named by none
HEADING_TOL_DEG = 50.0             # in the box: the heading must point this close to an arm


def arm_at(j: Junction, x: float, y: float, yaw: float) -> str:
    """The arm a car at (x, y) [m] heading yaw [rad] is on ('' = none: off the road network
    near the junction, or in the box heading where no arm is)."""
    lx, ly = j.local(np.array([[x, y]]))[0]
    if abs(lx) <= BOX_HALF_M and abs(ly) <= BOX_HALF_M:
        heading = math.degrees(float(wrap_angle(yaw - j.yaw)))
        arm, off = min(((a, abs((heading - d + 180.0) % 360.0 - 180.0))
                        for a, d in OUTWARD_DEG.items()), key=lambda t: t[1])
        return arm if off <= HEADING_TOL_DEG else ""
    if ly < -HALF_ROAD_M and abs(lx) < -ly:
        return "stem"
    if lx > HALF_ROAD_M and abs(ly) < lx:
        return "east_arm"
    if lx < -HALF_ROAD_M and abs(ly) < -lx:
        return "west_arm"
    return ""


def uses_junction(j: Junction, route: Polyline) -> bool:
    """Whether the route crosses the junction (its scoring square: a right turn's arc stays
    outside the box of crossing lanes)."""
    return bool(np.any(j.contains(route.xy, j.scoring_half_m)))


def route_exit_arm(j: Junction, route: Polyline) -> str:
    """The arm a junction route leaves by ('' for a route that does not cross the junction)."""
    if not uses_junction(j, route):
        return ""
    return arm_at(j, float(route.xy[-1, 0]), float(route.xy[-1, 1]), float(route.yaw[-1]))


def approach_arm(j: Junction, route: Polyline) -> str:
    """The arm a junction route comes in by."""
    return arm_at(j, float(route.xy[0, 0]), float(route.xy[0, 1]), float(route.yaw[0]) + math.pi)


def exit_after(j: Junction, route: Polyline, command: int) -> str:
    """The arm a car coming in on ``route`` leaves by if it follows ``command`` (STRAIGHT,
    LEFT or RIGHT) at the junction; ConfigError if the junction has no such exit."""
    if command not in TURN_DEG:
        raise ConfigError(f"route command {command} is not a turn at the junction")
    arm = approach_arm(j, route)
    heading_in = OUTWARD_DEG[arm] + 180.0                 # driving into the junction
    out = (heading_in + TURN_DEG[command] + 180.0) % 360.0 - 180.0
    for name, d in OUTWARD_DEG.items():
        if abs((out - d + 180.0) % 360.0 - 180.0) < 1.0:
            return name
    raise ConfigError(f"coming in by the {arm}, the junction has no exit "
                      f"{'straight' if command == STRAIGHT else 'to the ' + ('left' if command == LEFT else 'right')}")


def final_arm(j: Junction, route: Polyline, pose: tuple[float, float, float]) -> str:
    """The arm a car ended on, for a route through the junction ('' otherwise, or when the
    car is nowhere near it)."""
    x, y, yaw = pose
    if not uses_junction(j, route) or math.dist((x, y), j.center) > NEAR_M:
        return ""
    return arm_at(j, x, y, yaw)
