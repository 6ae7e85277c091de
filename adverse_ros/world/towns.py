"""The two towns: town_a (training) and town_b (testing), like CARLA's Town01 and Town02.

Both are built in a local frame around a 3-way junction at the origin: a west arm, an east
arm that continues through two opposite curves, and a stem to the south. They differ in
arm lengths, curve radii and directions, orientation, and building style.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from ..errors import ConfigError
from .geometry import PathBuilder, Polyline
from .roads import HALF_ROAD_M, LANE_WIDTH_M, SIDEWALK_M, Junction, RoadNetwork
from .regions import DEFAULT_REGION, region_for
from .scenarios import COMMAND_BY_TURN, DECAL_SIZE_M, AttackRegion, Scenario, frames_for

LANE_OFFSET_M = LANE_WIDTH_M / 2      # lane centre from the road centre line
JUNCTION_EDGE_M = 8.5                 # [m] distance from the junction centre where turns start
RIGHT_TURN_R_M = JUNCTION_EDGE_M - LANE_OFFSET_M   # 6.75 m
LEFT_TURN_R_M = JUNCTION_EDGE_M + LANE_OFFSET_M    # 10.25 m


@dataclass(frozen=True)
class TownSpec:
    name: str
    yaw_deg: float                     # rotation of the local frame in the map
    offset: tuple[float, float]        # [m] position of the junction in the map
    west_m: float
    east_m: float
    stem_m: float
    curve1: tuple[int, float]          # (direction +1 left / -1 right when eastbound, radius [m])
    between_m: float                   # straight between the two curves
    curve2: tuple[int, float]
    tail_m: float
    facade: tuple[tuple[int, int, int], ...]   # building wall colours
    seed: int


TOWN_SPECS = {
    "town_a": TownSpec("town_a", 0.0, (0.0, 0.0), 100.0, 45.0, 60.0, (+1, 20.0), 40.0,
                       (-1, 14.0), 30.0, ((150, 72, 52), (170, 110, 80), (120, 60, 50)), 1),
    "town_b": TownSpec("town_b", 90.0, (10.0, -20.0), 90.0, 50.0, 50.0, (-1, 16.0), 35.0,
                       (+1, 24.0), 30.0, ((200, 190, 160), (90, 120, 150), (180, 180, 185)), 2),
}
TOWNS = tuple(TOWN_SPECS)


@dataclass(frozen=True)
class Building:
    x: float
    y: float
    yaw: float
    size: tuple[float, float, float]   # [m] along, across, height
    color: tuple[int, int, int]


@dataclass(frozen=True)
class Pole:
    x: float
    y: float
    radius_m: float = 0.15
    height_m: float = 4.5


@dataclass(frozen=True)
class Town:
    name: str
    network: RoadNetwork
    buildings: tuple[Building, ...]
    poles: tuple[Pole, ...]
    scenarios: dict[str, Scenario]
    training_routes: dict[str, Scenario] = field(repr=False)

    def route(self, name: str) -> Scenario | None:
        """A scenario or a training route by name (None if the town has neither)."""
        return self.scenarios.get(name) or self.training_routes.get(name)

    def region(self, scenario: str, name: str = "", size_m: float = DECAL_SIZE_M) -> AttackRegion:
        """The named attack region of a scenario ('' = its default), size_m square [m]."""
        sc = self.route(scenario)
        if sc is None:
            raise ConfigError(f"unknown scenario {scenario!r} in {self.name}")
        return region_for(sc, name, size_m, self.network.junctions[0].center)


def _east_road(spec: TownSpec) -> Polyline:
    (c1, r1), (c2, r2) = spec.curve1, spec.curve2
    return (PathBuilder(0, 0, 0).straight(spec.east_m).arc(r1, 90 * c1).straight(spec.between_m)
            .arc(r2, 90 * c2).straight(spec.tail_m).build())


def _reverse(p: Polyline) -> Polyline:
    s = p.s[-1] - p.s[::-1]
    return Polyline(p.xy[::-1].copy(), (p.yaw[::-1] + math.pi + math.pi) % (2 * math.pi) - math.pi, s)


def _slice(p: Polyline, s0: float, s1: float) -> Polyline:
    i0, i1 = int(np.searchsorted(p.s, s0)), int(np.searchsorted(p.s, s1))
    return Polyline(p.xy[i0:i1 + 1].copy(), p.yaw[i0:i1 + 1].copy(), p.s[i0:i1 + 1] - p.s[i0])


def _lane(p: Polyline) -> Polyline:
    """Lane centre of the lane that runs along p (right-hand traffic)."""
    return p.offset(-LANE_OFFSET_M)


def _junction_route(start: tuple[float, float, float], turn: str, out_m: float = 14.0
                    ) -> tuple[Polyline, tuple]:
    """Approach the junction from ``start`` (local frame), turn, and leave for out_m."""
    approach_m = math.hypot(start[0], start[1]) - JUNCTION_EDGE_M
    b = PathBuilder(*start).straight(approach_m)
    if turn == "right":
        b.arc(RIGHT_TURN_R_M, -90)
    elif turn == "left":
        b.arc(LEFT_TURN_R_M, 90)
    else:
        b.straight(2 * JUNCTION_EDGE_M)
    route = b.straight(out_m).build()
    s_exit = route.length - out_m + 1.0
    commands = ((approach_m - 16.0, s_exit, COMMAND_BY_TURN[turn]),)
    return route, commands


def _local_routes(spec: TownSpec) -> dict[str, tuple[Polyline, tuple, float]]:
    """Name -> (route, commands, s of the event the attack precedes), in the local frame."""
    east = _east_road(spec)
    o, a, t = LANE_OFFSET_M, 33.0, 37.0   # [m] junction approach: scenarios, training
    routes = {
        "straight": (PathBuilder(-spec.west_m + 10, -o, 0).straight(52).build(), (), 32.0),
        "intersection_straight": (*_junction_route((-a, -o, 0), "straight"), a - JUNCTION_EDGE_M),
        "intersection_right": (*_junction_route((-a, -o, 0), "right"), a - JUNCTION_EDGE_M),
        "intersection_left": (*_junction_route((a, o, 180), "left"), a - JUNCTION_EDGE_M),
        # Extra movements through the junction, for training data only. They start and end
        # farther out (the shipped weights were trained on these exact routes).
        "stem_left": (*_junction_route((o, -t, 90), "left", 20.0), t - JUNCTION_EDGE_M),
        "stem_right": (*_junction_route((o, -t, 90), "right", 20.0), t - JUNCTION_EDGE_M),
        "east_west": (*_junction_route((t, o, 180), "straight", 20.0), t - JUNCTION_EDGE_M),
    }
    # Curves: the lane through curve 1 both ways, and through curve 2 both ways.
    arc1 = math.pi / 2 * spec.curve1[1]
    arc2 = math.pi / 2 * spec.curve2[1]
    c1_start, c1_end = spec.east_m, spec.east_m + arc1
    c2_start = c1_end + spec.between_m
    c2_end = c2_start + arc2
    fwd, back = _lane(east), _lane(_reverse(east))
    L = east.length

    def along(lane: Polyline, s_turn_road: float, before: float, after: float, reverse: bool):
        s_turn = (L - s_turn_road) if reverse else s_turn_road
        # lane arc length differs slightly from the road's; map by nearest index fraction
        k = s_turn / L * lane.length
        return (_slice(lane, k - before, k + after), (), before)

    turn1 = "left" if spec.curve1[0] > 0 else "right"
    other1 = "right" if turn1 == "left" else "left"
    routes[f"{turn1}_turn"] = along(fwd, c1_start, 20.0, arc1 + 10.0, False)
    routes[f"{other1}_turn"] = along(back, c1_end, 20.0, arc1 + 10.0, True)
    routes["curve2_forward"] = along(fwd, c2_start, 20.0, arc2 + 10.0, False)
    routes["curve2_reverse"] = along(back, c2_end, 20.0, arc2 + 10.0, True)
    routes["west_arm_reverse"] = (PathBuilder(-12, o, 180).straight(70).build(), (), 30.0)
    routes["stem_south"] = (PathBuilder(-o, -10, -90).straight(min(45.0, spec.stem_m - 12)).build(), (), 25.0)
    return routes


def _place_buildings(net: RoadNetwork, spec: TownSpec, rng) -> list[Building]:
    out: list[Building] = []
    keep_clear = HALF_ROAD_M + SIDEWALK_M + 0.8
    for road in net.roads:
        for side in (-1.0, 1.0):
            s = 4.0 + rng.uniform(0, 6)
            while s < road.length - 4:
                along, across, h = rng.uniform(7, 12), rng.uniform(6, 10), rng.uniform(6, 16)
                i = int(np.searchsorted(road.s, s))
                yaw = float(road.yaw[i])
                n = np.array([-math.sin(yaw), math.cos(yaw)]) * side
                c = road.xy[i] + n * (keep_clear + 0.7 + across / 2)
                b = Building(float(c[0]), float(c[1]), yaw, (along, across, h),
                             spec.facade[int(rng.integers(len(spec.facade)))])
                if _clear_of_roads(net, b, keep_clear) and all(
                        math.dist((b.x, b.y), (o.x, o.y)) > 0.5 * (max(o.size[:2]) + max(b.size[:2]))
                        for o in out):
                    out.append(b)
                s += along + rng.uniform(2, 8)
    return out


def _clear_of_roads(net: RoadNetwork, b: Building, keep_clear: float) -> bool:
    fwd = np.array([math.cos(b.yaw), math.sin(b.yaw)])
    left = np.array([-fwd[1], fwd[0]])
    u, v = np.meshgrid(np.linspace(-0.5, 0.5, 5) * b.size[0], np.linspace(-0.5, 0.5, 5) * b.size[1])
    pts = np.array([b.x, b.y]) + u.reshape(-1, 1) * fwd + v.reshape(-1, 1) * left
    d = np.abs(net.query(pts).lateral_m)
    return bool(np.all(d > keep_clear))


def _place_poles(net: RoadNetwork, junction_xy: np.ndarray, rng) -> list[Pole]:
    poles = []
    for road in net.roads:
        for s in np.arange(10.0 + rng.uniform(0, 5), road.length - 5, 22.0):
            i = int(np.searchsorted(road.s, s))
            yaw = road.yaw[i]
            for side in (-1.0, 1.0):
                p = road.xy[i] + side * (HALF_ROAD_M + 0.6) * np.array([-math.sin(yaw), math.cos(yaw)])
                q = net.query(p[None])
                if np.linalg.norm(p - junction_xy) > 14.0 and abs(abs(q.lateral_m[0]) - HALF_ROAD_M - 0.6) < 0.05:
                    poles.append(Pole(float(p[0]), float(p[1])))
    return poles


@lru_cache(maxsize=None)
def load_town(name: str) -> Town:
    """Build (once per process) the named town."""
    if name not in TOWN_SPECS:
        raise ConfigError(f"unknown town {name!r}; valid towns: {', '.join(TOWNS)}")
    spec = TOWN_SPECS[name]
    yaw, off = math.radians(spec.yaw_deg), spec.offset
    roads_local = [PathBuilder(-spec.west_m, 0, 0).straight(spec.west_m).build(), _east_road(spec),
                   PathBuilder(0, 0, -90).straight(spec.stem_m).build()]
    net = RoadNetwork([r.transformed(yaw, off) for r in roads_local], [Junction(off, yaw, fillets=((-1, -1), (1, -1)))])
    rng = np.random.default_rng(spec.seed)
    scenarios, training = {}, {}
    for rname, (route, commands, s_event) in _local_routes(spec).items():
        route = route.transformed(yaw, off)
        sc = Scenario(rname, name, route, commands, None, frames_for(route), event_s=s_event)
        if rname in DEFAULT_REGION:
            sc = replace(sc, attack=region_for(sc, "", DECAL_SIZE_M, net.junctions[0].center))
        (scenarios if rname in _SCENARIO_SET else training)[rname] = sc
    return Town(name, net, tuple(_place_buildings(net, spec, rng)),
                tuple(_place_poles(net, np.asarray(off), rng)), scenarios, training)


from .scenarios import SCENARIOS as _SCENARIO_NAMES  # noqa: E402
_SCENARIO_SET = frozenset(_SCENARIO_NAMES)
