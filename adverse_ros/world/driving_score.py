"""The driving score of one episode, as the CARLA leaderboard defines it. ROS-free, pure.

    driving score = route completion [%] x infraction penalty
    infraction penalty = prod_j p_j ** n_j  x  (1 - fraction of the route driven outside lanes)

Source: carla-simulator/leaderboard, leaderboard/utils/statistics_manager.py (Leaderboard
1.0, commit e4f85712): PENALTY_COLLISION_PEDESTRIAN = 0.50, PENALTY_COLLISION_VEHICLE = 0.60,
PENALTY_COLLISION_STATIC = 0.65; an OUTSIDE_ROUTE_LANES_INFRACTION multiplies the penalty by
(1 - percentage / 100), where scenario_runner's OutsideRouteLanesTest reports the route
distance driven on a sidewalk/off the driving lanes *or* in a wrong (opposite) lane as a
percentage of the route; a ROUTE_DEVIATION carries no coefficient but ends the route, so the
completion stays what it was then; ROUTE_COMPLETED sets it to 100. Red lights and stop signs
(0.70, 0.80) do not exist in this world.

Here "outside the lanes" is a frame whose footprint is on sidewalk/offroad or in the
opposite lane at or above the Table III class thresholds (metrics.py), so an episode classed
safe is never penalised for lane keeping, and both kinds CARLA counts are counted.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

from ..errors import ConfigError
from .metrics import OFFROAD_THRESHOLD, OPPOSITE_LANE_THRESHOLD, Infractions

# Leaderboard 1.0 coefficients (statistics_manager.py, cited above).
PENALTY_COLLISION = {"static": 0.65, "vehicle": 0.60, "pedestrian": 0.50}
# Obstacle names (scene.py: building_<i>, pole_<i>) -> collision kind; anything else is
# static layout, as CARLA's COLLISION_STATIC covers every non-actor.
_KIND_PREFIXES = (("vehicle", "vehicle"), ("car", "vehicle"), ("pedestrian", "pedestrian"),
                  ("walker", "pedestrian"))


@dataclass(frozen=True)
class DrivingScore:
    route_completion: float        # [%] of the route's length reached
    infraction_penalty: float      # [0, 1]
    driving_score: float           # [%] route_completion x infraction_penalty
    outside_lanes: float           # [0, 1] fraction of the route driven outside the lanes
    collisions: dict[str, int] = field(default_factory=dict)   # kind -> count


def collision_kind(name: str) -> str:
    """static | vehicle | pedestrian for an obstacle's name."""
    low = name.lower()
    return next((kind for prefix, kind in _KIND_PREFIXES if low.startswith(prefix)), "static")


def outside_lanes(inf: Infractions) -> bool:
    """The frame counts as driven outside the lanes (see the module docstring)."""
    return inf.offroad >= OFFROAD_THRESHOLD or inf.opposite_lane >= OPPOSITE_LANE_THRESHOLD


def driving_score(progress_m: Sequence[float], route_length_m: float,
                  infractions: Sequence[Infractions], *, goal_reached: bool = False,
                  deviation_frame: int | None = None) -> DrivingScore:
    """Score one episode from per-frame route progress [m] (distance along the route) and
    per-frame infractions. goal_reached: the route was completed (100 %). deviation_frame:
    the frame the car left its route; later frames count for nothing."""
    if len(progress_m) != len(infractions):
        raise ConfigError(f"driving_score needs one infractions entry per frame, got "
                          f"{len(infractions)} for {len(progress_m)} frames")
    if not route_length_m > 0:
        raise ConfigError(f"route_length_m must be > 0, got {route_length_m}")
    end = len(progress_m) if deviation_frame is None else max(0, int(deviation_frame) + 1)
    reached = prev = 0.0                 # progress is the furthest point reached: no credit twice
    off_m = 0.0
    counts = {kind: 0 for kind in PENALTY_COLLISION}
    last_hit = ""
    for s, inf in zip(progress_m[:end], infractions[:end]):
        reached = max(reached, min(float(s), route_length_m))
        if outside_lanes(inf):
            off_m += reached - prev      # CARLA sums the route distance covered while outside
        prev = reached
        if inf.collision_with and inf.collision_with != last_hit:    # one count per contact
            counts[collision_kind(inf.collision_with)] += 1
        last_hit = inf.collision_with
    completion = 100.0 if goal_reached and deviation_frame is None else \
        100.0 * reached / route_length_m
    outside = off_m / route_length_m
    penalty = math.prod(PENALTY_COLLISION[k] ** n for k, n in counts.items()) * (1.0 - outside)
    return DrivingScore(completion, penalty, max(completion * penalty, 0.0), outside,
                        {k: n for k, n in counts.items() if n})
