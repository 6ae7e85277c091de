"""Named attack regions: where on a scenario's route the square patch lies.

The paper painted its canvas "at the turns and intersections". Each scenario offers a few
named regions (all placed from the route, so they hold in both towns):

============  ==========================================================================
region        patch centre and orientation (yaw = driving direction there)
============  ==========================================================================
approach      on the road centre line, far edge 2 m before the scenario's event (the
              curve or the junction; for ``straight`` 32 m along): the original region
early         ``straight`` only: on the road centre line, near edge 8 m ahead of the start
              (in view from the first frame)
curve_entry   lane-follow turns: on the road centre line at the tangent point where the
              arc begins
curve         lane-follow turns: on the road centre line at the arc's midpoint (the apex)
curve_exit    lane-follow turns: on the road centre line where the arc ends
<name>_lane   lane-follow turns, each of the four above on the ego lane's centre instead of
              the road's (``approach_lane``, ``curve_entry_lane``, ``curve_lane``,
              ``curve_exit_lane``): along a corner, approach, entry, apex and exit
junction      junction routes: on the junction centre (the unmarked box), yaw of the
              approach
junction_turn junction routes: on the route's lane centre midway through the turn arc
              (straight through: the route point nearest the junction centre)
============  ==========================================================================

Defaults (``DEFAULT_REGION``) are where the paper would paint: the curve for the turns, the
turn arc for the junction turns, the junction box for straight through, the approach for
``straight``. The patch size is free (``size_m``); the canvas stays CANVAS_PX^2, so its
m/px changes. Painting is masked to the road surface (see scene.py), so a patch that
overhangs the curb never paints the sidewalk.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from .geometry import Polyline
from .roads import LANE_WIDTH_M
from .scenarios import DECAL_SIZE_M, AttackRegion, Scenario

LANE_FOLLOW_TURNS = ("right_turn", "left_turn")
JUNCTION_ROUTES = ("intersection_right", "intersection_left", "intersection_straight",
                   "east_west", "stem_left", "stem_right")
REGIONS_BY_KIND = {
    "turn": ("approach", "curve_entry", "curve", "curve_exit", "approach_lane",
             "curve_entry_lane", "curve_lane", "curve_exit_lane"),
    "straight": ("approach", "early"),
    "junction": ("approach", "junction", "junction_turn"),
}
DEFAULT_REGION = {"right_turn": "curve", "left_turn": "curve", "straight": "approach",
                  "intersection_right": "junction_turn", "intersection_left": "junction_turn",
                  "intersection_straight": "junction", "east_west": "junction",
                  "stem_left": "junction_turn", "stem_right": "junction_turn"}
ANY = "any"                      # the region is a search dimension (campaign.py)
PATCH_RANGE_M = (2.0, 14.0)      # [m] patch sizes accepted: 1-7 cm per canvas pixel
EARLY_AHEAD_M = 8.0              # [m] from the start to the near edge of ``early``
LANE_SUFFIX = "_lane"            # a turn region on the ego lane's centre, not the road's
EVENT_GAP_M = 2.0                # [m] from the far edge of ``approach`` to the event


def kind(scenario: str) -> str:
    """'turn', 'straight' or 'junction'; ConfigError for a route that has no regions."""
    if scenario in LANE_FOLLOW_TURNS:
        return "turn"
    if scenario == "straight":
        return "straight"
    if scenario in JUNCTION_ROUTES:
        return "junction"
    raise ConfigError(f"scenario {scenario!r} has no attack regions; scenarios with regions: "
                      f"{', '.join(DEFAULT_REGION)}")


def regions_of(scenario: str) -> tuple[str, ...]:
    """The region names of a scenario, the default first."""
    names = REGIONS_BY_KIND[kind(scenario)]
    default = DEFAULT_REGION[scenario]
    return (default, *(n for n in names if n != default))


def check_region(scenario: str, region: str, allow_any: bool = False) -> str:
    """The region name to use ('' = the scenario's default); ConfigError naming the valid
    ones otherwise."""
    valid = regions_of(scenario)
    if region == "":
        return valid[0]
    if allow_any and region == ANY:
        return region
    if region not in valid:
        extra = f", {ANY}" if allow_any else ""
        raise ConfigError(f"unknown region {region!r} for {scenario}; valid regions: "
                          f"{', '.join(valid)}{extra}")
    return region


def check_patch(size_m: float) -> float:
    lo, hi = PATCH_RANGE_M
    if not (isinstance(size_m, (int, float)) and math.isfinite(size_m) and lo <= size_m <= hi):
        raise ConfigError(f"patch_m={size_m!r} is out of range [{lo:g}, {hi:g}] m")
    return float(size_m)


def _arc_span(route: Polyline) -> tuple[int, int] | None:
    """(first, last) sample index of the route's first curved stretch, None if straight."""
    idx = np.flatnonzero(np.abs(route.curvature()) > 1e-3)
    if len(idx) == 0:
        return None
    breaks = np.flatnonzero(np.diff(idx) > 3)
    return int(idx[0]), int(idx[breaks[0]] if len(breaks) else idx[-1])


def _at(route: Polyline, i: int, size_m: float, left_m: float = 0.0) -> AttackRegion:
    """A patch centred left_m to the left of route sample i, turned with the route there."""
    yaw = float(route.yaw[i])
    x, y = route.xy[i]
    return AttackRegion(float(x - left_m * math.sin(yaw)), float(y + left_m * math.cos(yaw)),
                        yaw, size_m)


def _index_at(route: Polyline, s_m: float) -> int:
    return int(np.searchsorted(route.s, s_m))


def region_for(sc: Scenario, name: str, size_m: float = DECAL_SIZE_M,
               junction_xy: tuple[float, float] | None = None,
               lane_width_m: float = LANE_WIDTH_M) -> AttackRegion:
    """The named region of scenario ``sc`` ('' = its default), a size_m square [m].
    junction_xy: the centre [m] of the junction the route crosses (junction regions need
    it); lane_width_m: the town's lane width."""
    name = check_region(sc.name, name)
    size_m = check_patch(size_m)
    r, left = sc.route, lane_width_m / 2          # routes run on the lane centre
    if name.endswith(LANE_SUFFIX):                 # the same place on the ego lane
        name, left = name.removesuffix(LANE_SUFFIX), 0.0
    if name == "approach":
        s_c = max(sc.event_s - EVENT_GAP_M - size_m / 2, size_m / 2 + 8.0)
        return _at(r, _index_at(r, s_c), size_m, left)
    if name == "early":
        return _at(r, _index_at(r, EARLY_AHEAD_M + size_m / 2), size_m, left)
    span = _arc_span(r)
    if name in ("curve_entry", "curve", "curve_exit"):
        i0, i1 = span
        i = {"curve_entry": i0, "curve": (i0 + i1) // 2, "curve_exit": i1}[name]
        return _at(r, i, size_m, left)
    if junction_xy is None:
        raise ConfigError(f"region {name!r} needs the junction centre")
    jx, jy = junction_xy
    if name == "junction":
        return AttackRegion(float(jx), float(jy), float(r.yaw[0]), size_m)
    if span is None:                                      # straight through the junction
        i = int(np.argmin(np.hypot(r.xy[:, 0] - jx, r.xy[:, 1] - jy)))
    else:
        i = (span[0] + span[1]) // 2
    return _at(r, i, size_m)
