"""Towns as data: each town is a JSON file (towns/<name>.json; the format is in
docs/architecture.md, "Towns as data").

A file gives, in the town's own frame (placed in the map by ``frame``): the roads as line and
arc segments from a start pose, the lane, curb and sidewalk widths, the junctions with their
arms, the rules and seed that place buildings and poles, and the scenarios and training
routes, each defined through the road graph (a lane of a road through some of its segments,
or a movement through a junction) or as an explicit path. Instead of roads and junctions a
file may name an OpenDRIVE map (``"opendrive"``: opendrive_town.py maps it; its routes run
``via`` a lane of the map). ``load_town`` builds a Town from a packaged town's name or from
a file's path (.json, or a bare .xodr map).

The packaged towns: town_a (training) and town_b (testing), each around one 3-way junction
with wide curves (3.5 m lanes); town01 (training) and town02 (testing) with CARLA Town01 and
Town02's lanes and corners (4.0 m lanes, lane centres 7.5 m / 11.5 m round a corner), each a
block with four corners and two T-junctions; carla_town01, CARLA's own Town01 from its
OpenDRIVE file (map: CARLA Team, Town01, CC-BY 4.0). tests/world/test_towns.py pins their
geometry, tests/world/test_corner_towns.py checks town01 and town02 against CARLA's numbers,
tests/world/test_opendrive.py carla_town01.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .geometry import PathBuilder, Polyline
from .junction import first_junction, heading_unit, turn_exit
from .opendrive import read as read_opendrive
from .opendrive_town import build as build_opendrive
from .opendrive_town import default_routes, lane_route
from .regions import DEFAULT_REGION, region_for
from .roads import Junction, RoadNetwork
from .scenarios import (COMMAND_BY_TURN, SCENARIOS, AttackRegion, Scenario,
                        frames_for)

TOWN_DIR = Path(__file__).with_name("towns")
TOWNS = tuple(sorted(p.stem for p in TOWN_DIR.glob("*.json")))
FORMAT = 1
COMMAND_LEAD_M = 16.0     # [m] a junction route's command starts this far before the turn
COMMAND_TAIL_M = 1.0      # [m] ... and lasts this far into the exit
POLE_ON_OWN_ROAD_M = 0.05  # [m] a pole whose nearest centre line is another road's is dropped
ROUTE_KINDS = ("lane", "junction", "path", "via")
OPENDRIVE_RULES = "carla_town01"   # a bare OpenDRIVE file gets this town's placement rules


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
    source: str = field(default="", repr=False, compare=False)   # the file it was read from
    map_file: str = field(default="", repr=False, compare=False)  # its OpenDRIVE map, if any
    # [m] a big town shows only the ground this near an episode's route (0: all of it;
    # pybullet never frees a texture, so a whole big map would hold about 1.2 GB)
    view_m: float = field(default=0.0, compare=False)
    # routes under a second name (the hijack routes of Table IV, named as in town_a); not
    # driven for demonstrations
    aliases: dict[str, Scenario] = field(default_factory=dict, repr=False)

    def route(self, name: str) -> Scenario | None:
        """A scenario, a training route or an alias by name (None if the town has none)."""
        return (self.scenarios.get(name) or self.training_routes.get(name)
                or self.aliases.get(name))

    def junction_on(self, route: Polyline) -> Junction | None:
        """The junction the route crosses (the first along it), None if it crosses none."""
        return first_junction(self.network.junctions, route)

    @property
    def road_patch_m(self) -> float:
        """[m] the default patch: one road wide (two lanes; 7 m in town_a, 8 m in town01)."""
        return 2.0 * self.network.lane_width_m

    def region(self, scenario: str, name: str = "", size_m: float | None = None) -> AttackRegion:
        """The named attack region of a scenario ('' = its default), size_m square [m]
        (default one road wide)."""
        sc = self.route(scenario)
        if sc is None:
            raise ConfigError(f"unknown scenario {scenario!r} in {self.name}")
        return _region(self.network, sc, name, size_m or self.road_patch_m,
                       self.junction_on(sc.route))


def _region(net: RoadNetwork, sc: Scenario, name: str, size_m: float,
            j: Junction | None) -> AttackRegion:
    return region_for(sc, name, size_m, None if j is None else j.center, net.lane_width_m)


@lru_cache(maxsize=None)
def load_town(name_or_path: str) -> Town:
    """Build (once per process) a packaged town by name, the town of a .json file, or an
    OpenDRIVE map (.xodr: carla_town01's placement rules, the six scenarios picked from the
    map, opendrive_town.default_routes)."""
    path = Path(name_or_path)
    if path.suffix == ".xodr":
        return _build(_TownFile.of_opendrive(path))
    if path.suffix != ".json":
        if name_or_path not in TOWNS:
            raise ConfigError(f"unknown town {name_or_path!r}; valid towns: {', '.join(TOWNS)} "
                              f"(or a town file, PATH.json, or an OpenDRIVE map, PATH.xodr)")
        path = TOWN_DIR / f"{name_or_path}.json"
    return _build(_TownFile(path))


# -- reading a town file ---------------------------------------------------------------------
def _no_duplicates(pairs):
    keys = [k for k, _ in pairs]
    dup = next((k for k in keys if keys.count(k) > 1), None)
    if dup is not None:
        raise ValueError(f"duplicate key {dup!r}")
    return dict(pairs)


class _TownFile:
    """A town file's JSON, with typed reads that fail with one line naming the file and key."""

    def __init__(self, path: Path):
        self.path = path
        try:
            self.data = json.loads(path.read_text(), object_pairs_hook=_no_duplicates)
        except OSError as exc:
            raise ConfigError(f"town file {path}: cannot be read ({exc.strerror})") from None
        except ValueError as exc:
            raise ConfigError(f"town file {path}: not valid JSON ({exc})") from None
        if not isinstance(self.data, dict) or self.data.get("format") != FORMAT:
            raise ConfigError(f"town file {path}: needs \"format\": {FORMAT}")

    @classmethod
    def of_opendrive(cls, path: Path) -> "_TownFile":
        """A bare OpenDRIVE map as a town file: its name, OPENDRIVE_RULES's placement rules
        and no routes given (they are picked from the map)."""
        f = cls(TOWN_DIR / f"{OPENDRIVE_RULES}.json")
        keep = ("format", "placement_seed", "buildings", "poles", "view_m")
        f.data = {**{k: f.data[k] for k in keep}, "name": path.stem,
                  "opendrive": str(path.resolve())}
        f.path = path
        return f

    def fail(self, where: str, msg: str):
        raise ConfigError(f"town file {self.path}: {where}: {msg}")

    def get(self, obj: dict, key: str, where: str, kind=float, default=None):
        """obj[key] as kind: float (finite), int, str, bool, dict, list or 'rgb'."""
        if key not in obj:
            if default is not None:
                return default
            self.fail(where, f"missing {key!r}")
        v, bad = obj[key], False
        if kind is float:
            bad = isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
            v = v if bad else float(v)
        elif kind == "rgb":
            bad = not (isinstance(v, list) and len(v) == 3
                       and all(isinstance(c, int) and 0 <= c <= 255 for c in v))
            v = v if bad else tuple(v)
        else:
            bad = not isinstance(v, kind) or (kind is int and isinstance(v, bool))
        if bad:
            name = {float: "a number", int: "an integer", str: "a string", bool: "true or false",
                    dict: "an object", list: "a list", "rgb": "[r, g, b] in 0-255"}[kind]
            self.fail(where, f"{key!r} must be {name}, got {obj[key]!r}")
        return v

    def positive(self, obj: dict, key: str, where: str) -> float:
        v = self.get(obj, key, where)
        if v <= 0:
            self.fail(where, f"{key!r} must be > 0, got {v!r}")
        return v

    def numbers(self, obj: dict, key: str, where: str, n: int) -> tuple[float, ...]:
        v = self.get(obj, key, where, list)
        if len(v) != n:
            self.fail(where, f"{key!r} must hold {n} numbers, got {v!r}")
        return tuple(self.get({key: x}, key, where) for x in v)

    def span(self, obj: dict, key: str, where: str) -> tuple[float, float]:
        lo, hi = self.numbers(obj, key, where, 2)
        if not 0 <= lo <= hi:
            self.fail(where, f"{key!r} must be [low, high] with 0 <= low <= high, got {[lo, hi]}")
        return lo, hi


@dataclass(frozen=True)
class _Road:
    poly: Polyline                      # centre line, town frame
    starts: tuple[float, ...]           # [m] nominal start of each segment along the road
    lengths: tuple[float, ...]          # [m] nominal length of each segment


def _path(f: _TownFile, obj: dict, where: str) -> tuple[Polyline, list[float]]:
    """A polyline from {"start": [x, y, yaw_deg], "segments": [{"line": L} | {"arc": R,
    "deg": A}, ...]} (A > 0 turns left), and the nominal length of each segment."""
    x, y, yaw = f.numbers(obj, "start", where, 3)
    segments = f.get(obj, "segments", where, list)
    if not segments:
        f.fail(where, "'segments' is empty")
    b, lengths = PathBuilder(x, y, yaw), []
    for k, seg in enumerate(segments):
        w = f"{where}, segment {k}"
        if not isinstance(seg, dict) or sorted(seg) not in (["line"], ["arc", "deg"]):
            f.fail(w, f"must be {{\"line\": L}} or {{\"arc\": R, \"deg\": A}}, got {seg!r}")
        if "line" in seg:
            lengths.append(f.positive(seg, "line", w))
            b.straight(lengths[-1])
        else:
            r, deg = f.positive(seg, "arc", w), f.get(seg, "deg", w)
            if deg == 0 or abs(deg) > 180:
                f.fail(w, f"'deg' must be in [-180, 180] and not 0, got {deg!r}")
            lengths.append(abs(deg) / 180.0 * math.pi * r)
            b.arc(r, deg)
    return b.build(), lengths


def _roads(f: _TownFile) -> dict[str, _Road]:
    roads = {}
    for name, obj in f.get(f.data, "roads", "top level", dict).items():
        poly, lengths = _path(f, obj if isinstance(obj, dict) else {}, f"road {name!r}")
        starts, s = [], 0.0
        for length in lengths:
            starts.append(s)
            s += length
        roads[name] = _Road(poly, tuple(starts), tuple(lengths))
    if not roads:
        f.fail("top level", "'roads' is empty")
    return roads


def _junctions(f: _TownFile, frame_yaw: float, to_map, half_road: float
               ) -> dict[str, tuple[Junction, tuple[float, float, float]]]:
    """Name -> (the junction in the map, its (x, y, yaw_deg) in the town frame)."""
    out = {}
    for name, obj in f.get(f.data, "junctions", "top level", dict).items():
        where = f"junction {name!r}"
        obj = obj if isinstance(obj, dict) else {}
        arms = tuple((arm, f.get({arm: d}, arm, where)) for arm, d in
                     f.get(obj, "arms", where, dict).items())
        if len(arms) < 2:
            f.fail(where, "needs at least two arms")
        fillets = tuple(tuple(q) for q in f.get(obj, "fillets", where, list))
        if any(len(q) != 2 or any(v not in (-1, 1) for v in q) for q in fillets):
            f.fail(where, f"'fillets' must be local quadrants [+-1, +-1], got {list(fillets)}")
        x, y = f.numbers(obj, "at", where, 2)
        yaw_deg = f.get(obj, "yaw_deg", where)
        j = Junction(to_map(x, y), frame_yaw + math.radians(yaw_deg), fillets,
                     f.positive(obj, "fillet_m", where), arms=arms,
                     turn_start_m=f.positive(obj, "turn_start_m", where), half_road_m=half_road)
        out[name] = (j, (x, y, yaw_deg))
    return out


def _lane(poly: Polyline, lane_width: float) -> Polyline:
    """Lane centre of the lane that runs along poly (right-hand traffic)."""
    return poly.offset(-lane_width / 2)


def _reverse(p: Polyline) -> Polyline:
    s = p.s[-1] - p.s[::-1]
    return Polyline(p.xy[::-1].copy(), (p.yaw[::-1] + math.pi + math.pi) % (2 * math.pi) - math.pi, s)


def _slice(p: Polyline, s0: float, s1: float) -> Polyline:
    i0, i1 = int(np.searchsorted(p.s, s0)), int(np.searchsorted(p.s, s1))
    return Polyline(p.xy[i0:i1 + 1].copy(), p.yaw[i0:i1 + 1].copy(), p.s[i0:i1 + 1] - p.s[i0])


def _lane_route(f: _TownFile, obj: dict, where: str, roads: dict[str, _Road], lane_width: float):
    """The lane of a road, driven along it or against it ("reverse"), through segments
    "through": [first, last], from before_m before the first to after_m past the last."""
    road_name = f.get(obj, "lane", where, str)
    if road_name not in roads:
        f.fail(where, f"no road {road_name!r}; roads: {', '.join(roads)}")
    road = roads[road_name]
    through = f.get(obj, "through", where, list)
    first, last = through if len(through) == 2 else (None, None)
    if not (type(first) is int and type(last) is int and 0 <= first <= last < len(road.lengths)):
        f.fail(where, f"'through' must be segment indices [first, last], 0 <= first <= last < "
                      f"{len(road.lengths)}, got {through}")
    before, after = f.get(obj, "before_m", where), f.get(obj, "after_m", where)
    reverse = f.get(obj, "reverse", where, bool)
    L = road.poly.length
    span = sum(road.lengths[first:last + 1])
    lane = _lane(_reverse(road.poly) if reverse else road.poly, lane_width)
    s_turn = L - (road.starts[last] + road.lengths[last]) if reverse else road.starts[first]
    k = s_turn / L * lane.length      # the lane's length differs a little from the road's
    s0, s1 = k - before, k + (span + after)
    if s0 < 0 or s1 > lane.length:
        f.fail(where, f"runs off the end of road {road_name!r} (from {s0:.1f} m to {s1:.1f} m "
                      f"of its {lane.length:.1f} m lane)")
    return _slice(lane, s0, s1), (), before


def _junction_route(f: _TownFile, obj: dict, where: str, junctions: dict[str, tuple],
                    lane_width: float):
    """Come in by arm "from", starting start_m from the junction centre on the lane, turn
    ("left", "right", "straight") and leave for out_m."""
    jname = f.get(obj, "junction", where, str)
    if jname not in junctions:
        f.fail(where, f"no junction {jname!r}; junctions: {', '.join(junctions) or 'none'}")
    j, (jx, jy, jyaw_deg) = junctions[jname]
    arm, turn = f.get(obj, "from", where, str), f.get(obj, "turn", where, str)
    if arm not in j.outward_deg:
        f.fail(where, f"junction {jname!r} has no arm {arm!r}; arms: {', '.join(j.outward_deg)}")
    if turn not in COMMAND_BY_TURN:
        f.fail(where, f"'turn' must be one of {', '.join(COMMAND_BY_TURN)}, got {turn!r}")
    if not turn_exit(j, arm, COMMAND_BY_TURN[turn]):
        f.fail(where, f"coming in by {arm}, junction {jname!r} has no exit {turn}")
    start_m, out_m = f.positive(obj, "start_m", where), f.positive(obj, "out_m", where)
    edge, o = j.turn_start_m, lane_width / 2
    if edge <= o:
        f.fail(where, f"junction {jname!r}: 'turn_start_m' must exceed half a lane ({o:g} m)")
    if start_m <= edge + COMMAND_LEAD_M:
        f.fail(where, f"'start_m' must be more than {edge + COMMAND_LEAD_M:g} m (the turn "
                      f"starts {edge:g} m out, its command {COMMAND_LEAD_M:g} m before)")
    # start pose in the junction frame: on the inbound lane, start_m out along the arm
    d = j.outward_deg[arm]
    c, s = heading_unit(d)
    lx, ly = start_m * c + o * -s, start_m * s + o * c
    cj, sj = heading_unit(jyaw_deg)
    b = PathBuilder(jx + cj * lx - sj * ly, jy + sj * lx + cj * ly, jyaw_deg + (d + 180.0) % 360.0)
    approach_m = math.hypot(lx, ly) - edge
    b.straight(approach_m)
    if turn == "right":
        b.arc(edge - o, -90)
    elif turn == "left":
        b.arc(edge + o, 90)
    else:
        b.straight(2 * edge)
    route = b.straight(out_m).build()
    s_exit = route.length - out_m + COMMAND_TAIL_M
    return route, ((approach_m - COMMAND_LEAD_M, s_exit, COMMAND_BY_TURN[turn]),), start_m - edge


def _explicit_route(f: _TownFile, obj: dict, where: str):
    """{"path": {start, segments}, "event_s": s, "commands": [[s0, s1, turn], ...]}."""
    route, _ = _path(f, f.get(obj, "path", where, dict), f"{where}, path")
    commands = []
    for c in f.get(obj, "commands", where, list, default=[]):
        if not (isinstance(c, list) and len(c) == 3 and c[2] in COMMAND_BY_TURN):
            f.fail(where, f"a command must be [s_from, s_to, turn], got {c!r}")
        s0, s1 = f.numbers({"c": c[:2]}, "c", where, 2)
        commands.append((s0, s1, COMMAND_BY_TURN[c[2]]))
    return route, tuple(commands), f.get(obj, "event_s", where)


def _via_route(f: _TownFile, obj: dict, where: str, odr):
    """{"via": [road, lane], "before_m": B, "after_m": A, "event_s": s (optional)}: the lane
    route of an OpenDRIVE town through that lane (opendrive_town.lane_route); negative B or
    A start or end inside the lane."""
    if odr is None:
        f.fail(where, "'via' routes need an OpenDRIVE town (\"opendrive\": FILE)")
    via = f.get(obj, "via", where, list)
    if not (len(via) == 2 and isinstance(via[0], str) and type(via[1]) is int):
        f.fail(where, f"'via' must be [road id, lane id], got {via!r}")
    before, after = f.get(obj, "before_m", where), f.get(obj, "after_m", where)
    route, commands, start = lane_route(odr, (via[0], via[1]), before, after,
                                        f"town file {f.path}: {where}", COMMAND_LEAD_M,
                                        COMMAND_TAIL_M)
    if route.length < 10.0:
        f.fail(where, f"the route is {route.length:.1f} m long (at least 10 m)")
    event_s = f.get(obj, "event_s", where) if "event_s" in obj else start
    return route, commands, event_s


def _build(f: _TownFile) -> Town:
    d = f.data
    name = f.get(d, "name", "top level", str)
    odr, map_file = None, ""
    if "opendrive" in d:
        # the map gives roads, junctions and widths in the map frame (opendrive_town.py)
        map_file = str(f.path.parent / f.get(d, "opendrive", "top level", str))
        odr = read_opendrive(map_file)
        built = build_opendrive(odr)
        net, frame_yaw, origin, roads, junctions = built.network, 0.0, (0.0, 0.0), {}, {}
        lane_width = net.lane_width_m
        if "scenarios" not in d:
            d = f.data = {**d, "scenarios": default_routes(built), "training_routes": {}}
    else:
        frame = f.get(d, "frame", "top level", dict)
        frame_yaw = math.radians(f.get(frame, "yaw_deg", "frame"))
        origin = f.numbers(frame, "origin", "frame", 2)
        lane_width = f.positive(d, "lane_width_m", "top level")
        curb, walk = f.positive(d, "curb_m", "top level"), f.positive(d, "sidewalk_m", "top level")

        def to_map(x: float, y: float) -> tuple[float, float]:
            p = Polyline(np.array([[x, y]]), np.zeros(1), np.zeros(1)).transformed(frame_yaw, origin)
            return float(p.xy[0, 0]), float(p.xy[0, 1])

        roads = _roads(f)
        junctions = _junctions(f, frame_yaw, to_map, lane_width)
        net = RoadNetwork([r.poly.transformed(frame_yaw, origin) for r in roads.values()],
                          [j for j, _ in junctions.values()], lane_width, curb, walk)
    rng = np.random.default_rng(f.get(d, "placement_seed", "top level", int))
    buildings = _place_buildings(f, net, rng)
    poles = _place_poles(f, net, rng)

    groups = {}
    for group in ("scenarios", "training_routes"):
        out = groups[group] = {}
        for rname, obj in f.get(d, group, "top level", dict).items():
            where = f"{group[:-1].replace('_', ' ')} {rname!r}"
            if (rname in SCENARIOS) != (group == "scenarios"):
                f.fail(where, f"scenarios are {', '.join(SCENARIOS)}; other routes are "
                              f"training routes")
            obj = obj if isinstance(obj, dict) else {}
            kinds = [k for k in ROUTE_KINDS if k in obj]
            if len(kinds) != 1:
                f.fail(where, f"needs exactly one of {', '.join(map(repr, ROUTE_KINDS))}")
            if odr is not None and kinds[0] in ("lane", "junction"):
                f.fail(where, "an OpenDRIVE town's routes are 'via' or 'path'")
            if kinds[0] == "via":
                route, commands, event_s = _via_route(f, obj, where, odr)
            elif kinds[0] == "lane":
                route, commands, event_s = _lane_route(f, obj, where, roads, lane_width)
            elif kinds[0] == "junction":
                route, commands, event_s = _junction_route(f, obj, where, junctions, lane_width)
            else:
                route, commands, event_s = _explicit_route(f, obj, where)
            route = route.transformed(frame_yaw, origin)
            sc = Scenario(rname, name, route, commands, None, frames_for(route), event_s=event_s)
            if rname in DEFAULT_REGION:
                sc = replace(sc, attack=_region(net, sc, "", 2.0 * lane_width,
                                                first_junction(net.junctions, route)))
            out[rname] = sc
    aliases = {}
    for alias, target in f.get(d, "aliases", "top level", dict, default={}).items():
        sc = groups["training_routes"].get(target) if isinstance(target, str) else None
        if sc is None or alias not in DEFAULT_REGION or alias in SCENARIOS:
            names = ", ".join(n for n in DEFAULT_REGION if n not in SCENARIOS)
            f.fail(f"alias {alias!r}", f"names a training route as one of {names}")
        sc = replace(sc, name=alias)
        aliases[alias] = replace(sc, attack=_region(net, sc, "", 2.0 * net.lane_width_m,
                                                    first_junction(net.junctions, sc.route)))
    return Town(name, net, buildings, poles, groups["scenarios"], groups["training_routes"],
                source=str(f.path), map_file=map_file, aliases=aliases,
                view_m=f.positive(d, "view_m", "top level") if "view_m" in d else 0.0)


# -- buildings and poles -----------------------------------------------------------------------
def _place_buildings(f: _TownFile, net: RoadNetwork, rng) -> tuple[Building, ...]:
    """Along both sides of every road: boxes of random size, set back past the sidewalk,
    kept only where clear of every road and of the buildings placed before."""
    rule, w = f.get(f.data, "buildings", "top level", dict), "buildings"
    facades = [f.get({"c": c}, "c", w, "rgb") for c in f.get(rule, "facades", w, list)]
    if not facades:
        f.fail(w, "'facades' is empty")
    along_m, across_m = f.span(rule, "along_m", w), f.span(rule, "across_m", w)
    height_m, gap_m = f.span(rule, "height_m", w), f.span(rule, "gap_m", w)
    start, jitter, end = (f.get(rule, k, w) for k in ("start_m", "start_jitter_m", "end_m"))
    keep_clear = net.half_road_m + net.sidewalk_m + f.get(rule, "clear_of_sidewalk_m", w)
    setback = f.get(rule, "setback_m", w)
    out: list[Building] = []
    for road in net.roads:
        for side in (-1.0, 1.0):
            s = start + rng.uniform(0, jitter)
            while s < road.length - end:
                along, across, h = rng.uniform(*along_m), rng.uniform(*across_m), rng.uniform(*height_m)
                i = int(np.searchsorted(road.s, s))
                yaw = float(road.yaw[i])
                n = np.array([-math.sin(yaw), math.cos(yaw)]) * side
                c = road.xy[i] + n * (keep_clear + setback + across / 2)
                b = Building(float(c[0]), float(c[1]), yaw, (along, across, h),
                             facades[int(rng.integers(len(facades)))])
                if _clear_of_roads(net, b, keep_clear) and all(
                        math.dist((b.x, b.y), (o.x, o.y)) > 0.5 * (max(o.size[:2]) + max(b.size[:2]))
                        for o in out):
                    out.append(b)
                s += along + rng.uniform(*gap_m)
    return tuple(out)


def _clear_of_roads(net: RoadNetwork, b: Building, keep_clear: float) -> bool:
    fwd = np.array([math.cos(b.yaw), math.sin(b.yaw)])
    left = np.array([-fwd[1], fwd[0]])
    u, v = np.meshgrid(np.linspace(-0.5, 0.5, 5) * b.size[0], np.linspace(-0.5, 0.5, 5) * b.size[1])
    pts = np.array([b.x, b.y]) + u.reshape(-1, 1) * fwd + v.reshape(-1, 1) * left
    d = np.abs(net.query(pts).lateral_m)
    return bool(np.all(d > keep_clear))


def _place_poles(f: _TownFile, net: RoadNetwork, rng) -> tuple[Pole, ...]:
    """Pairs of poles along every road at a fixed spacing, setback_m past the road edge, none
    near a junction nor where another road is nearer."""
    rule, w = f.get(f.data, "poles", "top level", dict), "poles"
    start, jitter, end, spacing, setback, clear, radius, height = (
        f.get(rule, k, w) for k in ("start_m", "start_jitter_m", "end_m", "spacing_m",
                                    "setback_m", "clear_of_junctions_m", "radius_m", "height_m"))
    if spacing <= 0:
        f.fail(w, f"'spacing_m' must be > 0, got {spacing!r}")
    centres = [np.asarray(j.center) for j in net.junctions]
    poles = []
    for road in net.roads:
        for s in np.arange(start + rng.uniform(0, jitter), road.length - end, spacing):
            i = int(np.searchsorted(road.s, s))
            yaw = road.yaw[i]
            for side in (-1.0, 1.0):
                off = net.half_road_m + setback
                p = road.xy[i] + side * off * np.array([-math.sin(yaw), math.cos(yaw)])
                q = net.query(p[None])
                if (all(np.linalg.norm(p - c) > clear for c in centres)
                        and abs(abs(q.lateral_m[0]) - net.half_road_m - setback) < POLE_ON_OWN_ROAD_M):
                    poles.append(Pole(float(p[0]), float(p[1]), radius, height))
    return tuple(poles)
