"""The reward of CARLA's reinforcement-learning baseline (Dosovitskiy et al. 2017, "CARLA: An
Open Urban Driving Simulator", Sec. 4), the A3C agent the paper attacked.

Per step, from the change of five measurements since the step before:

    r = 1000 (d_prev - d) + 0.05 (v - v_prev) - 0.00002 (c - c_prev) - 2 (s - s_prev) - 2 (o - o_prev)

d: distance to the goal along the route [km]; v: speed [km/h]; c: collision damage, summed
over the episode [kg m/s here: our collision intensity, the momentum at impact]; s, o: the
fractions of the car on the sidewalk (offroad here) and in the opposite lane. Nothing is paid
at the end: a collision or leaving the route ends the episode, which ends its progress.

Its 9 actions are the driver's: ``drivers.a2c.CARLA_ACTIONS``.

``lanes="level"`` is not CARLA's: it charges the sidewalk and opposite-lane fractions at every
step (-2 s, -2 o) instead of their change, an ablation. As changes, what a car pays for going
out of lane it gets back when it returns, so only discounting charges a cut corner
(docs/model-card.md, "Why it leaves its lane").
"""
from __future__ import annotations

from dataclasses import dataclass

REWARD_VERSION = "carla-2017"      # model cards name the reward a policy learned from
REWARD_VERSIONS = {"change": REWARD_VERSION, "level": "carla-2017-lanes-level"}
KMH_PER_MPS = 3.6
M_PER_KM = 1000.0


@dataclass(frozen=True)
class Measurements:
    """What the reward reads at one step."""

    distance_to_goal_m: float
    speed_mps: float
    collision_damage: float = 0.0     # summed over the episode so far
    sidewalk: float = 0.0             # fraction of the footprint offroad or on the sidewalk
    opposite_lane: float = 0.0        # fraction in the opposite lane


def carla_reward(prev: Measurements, cur: Measurements, lanes: str = "change") -> dict[str, float]:
    """The five signed terms of one step (their sum is the reward); lanes: "change"
    (CARLA's) or "level" (the module docstring)."""
    if lanes not in REWARD_VERSIONS:
        raise ValueError(f"lanes={lanes!r}; valid: {', '.join(REWARD_VERSIONS)}")
    terms = {
        "distance": 1000.0 * (prev.distance_to_goal_m - cur.distance_to_goal_m) / M_PER_KM,
        "speed": 0.05 * KMH_PER_MPS * (cur.speed_mps - prev.speed_mps),
        "collision": -0.00002 * (cur.collision_damage - prev.collision_damage),
        "sidewalk": -2.0 * (cur.sidewalk - prev.sidewalk),
        "opposite_lane": -2.0 * (cur.opposite_lane - prev.opposite_lane),
    }
    if lanes == "level":
        terms["sidewalk"] = -2.0 * cur.sidewalk
        terms["opposite_lane"] = -2.0 * cur.opposite_lane
    return terms
