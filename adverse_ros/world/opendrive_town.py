"""An OpenDRIVE map on the town model: roads, junctions, paint and lane routes.

What maps, and how:
- every road outside a junction becomes a centre line (its lane offset line) of the
  RoadNetwork; the town model has one lane each way, so each such road must have exactly
  one driving lane per side, all of one width (the town's lane width); the lanes beside
  them set the curb strip (shoulder, border, curb) and the sidewalk widths;
- every junction becomes a square Junction: its centre where the arms' centre lines meet,
  its arms the roads that end there (named by compass heading), turns beginning where the
  arms end; the rounded corners are fitted to the corner (sidewalk) roads inside the
  junction, and each arm's centre line runs on into the box so that the box is road.
  Junctions must be T or X junctions with arms at right angles (the Junction model);
- the paint: the most common centre road mark and driving-lane edge mark of the roads;
- routes follow the lane graph (road and lane links, junction connections) through a
  given lane: a junction's connecting lane gives the route its turn command.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from ..contract import LEFT, RIGHT, STRAIGHT
from ..errors import ConfigError
from .geometry import STEP_M, Polyline, wrap_angle
from .opendrive import DRIVING, EDGE, WALK, OpenDrive, Road
from .roads import CURB_M, SIDEWALK_M, Junction, Markings, RoadNetwork

WIDTH_TOL_M = 0.05          # [m] driving lanes this close to the town's lane width are it
ARM_TOL_DEG = 3.0           # arms this close to a right angle are one
TURN_DEG = 45.0             # a connecting lane turning more than this is a left or right turn
COMPASS = {0: "east", 90: "north", 180: "west", 270: "south"}
CORNER_TURN_DEG = (60.0, 120.0)   # a road outside junctions turning this much is a corner
STRAIGHT_DEG = 2.0                # ... and one turning less than this is straight


@dataclass(frozen=True)
class OpenDriveTown:
    odr: OpenDrive
    network: RoadNetwork
    junctions: dict[str, Junction]        # OpenDRIVE junction id -> its square


def _fail(odr: OpenDrive, msg: str):
    raise ConfigError(f"OpenDRIVE file {odr.path}: {msg}")


def _median(values, default: float) -> float:
    return float(np.median(values)) if len(values) else default


# -- widths and paint ------------------------------------------------------------------------
def _widths(odr: OpenDrive) -> tuple[float, float, float]:
    """(lane, curb strip, sidewalk) widths [m] of the roads outside junctions."""
    lanes, curbs, walks = [], [], []
    for road in odr.roads.values():
        if road.in_junction:
            continue
        s = road.samples()
        ends = [sec.s for sec in road.sections[1:]] + [road.length + 1.0]
        for sec, end in zip(road.sections, ends):
            m = s[(s >= sec.s) & (s < end)]
            if not len(m):
                continue
            for sign, side in ((-1, "right"), (1, "left")):
                kinds = [lane.type for lane in sec.side(sign)]
                if kinds.count("driving") != 1 or (kinds and kinds[0] != "driving"):
                    _fail(odr, f"road {road.id}: the {side} side has lanes {kinds or 'none'} "
                               f"from s={sec.s:g}; the town model needs one driving lane "
                               f"each way, next to the centre line")
                lanes_out = sec.side(sign)
                lanes.append((road.id, lanes_out[0].id, lanes_out[0].width(m)))
                edge = [lane for lane in lanes_out[1:] if lane.type in EDGE]
                walk = [lane for lane in lanes_out[1:] if lane.type in WALK]
                if edge:
                    curbs.append(float(sum(lane.width(m[:1])[0] for lane in edge)))
                if walk:
                    walks.append(float(walk[0].width(m[:1])[0]))
    lane_w = _median(np.concatenate([w for _, _, w in lanes]), 0.0)
    for rid, lid, w in lanes:
        if np.abs(w - lane_w).max() > WIDTH_TOL_M:
            _fail(odr, f"road {rid}: driving lane {lid} is {w.min():.2f}-{w.max():.2f} m wide; "
                       f"the town model needs every lane {lane_w:.2f} m wide")
    return lane_w, _median(curbs, CURB_M), _median(walks, SIDEWALK_M)


def _markings(odr: OpenDrive) -> Markings:
    centre, edge = Counter(), Counter()
    for road in odr.roads.values():
        if road.in_junction:
            continue
        for sec in road.sections:
            for m in sec.centre_marks:
                centre[(m.type, m.color, m.width)] += 1
            for lane in sec.lanes.values():
                if lane.type in DRIVING:
                    edge.update(m.type for m in lane.marks)
    kind, color, width = centre.most_common(1)[0][0] if centre else ("none", "white", 0.0)
    kind = {"solid solid": "double", "broken broken": "double"}.get(kind, kind)
    if kind not in ("double", "solid", "broken", "none"):
        kind = "solid"                       # e.g. "solid broken": drawn as one line
    edge_kind = edge.most_common(1)[0][0] if edge else "none"
    return Markings(centre=kind, centre_color=color, centre_width_m=width or 0.12,
                    edge="solid" if edge_kind in ("solid", "broken") else "none")


# -- roads and junctions ---------------------------------------------------------------------
def centre_line(road: Road) -> Polyline:
    """The road's lane offset line (between its two driving lanes), along the road."""
    s = road.samples()
    xy, h = road.lateral(s, road.border(0, s))
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    return Polyline(xy, wrap_angle(h), np.concatenate([[0.0], np.cumsum(seg)]))


def _straight(x: float, y: float, yaw: float, length: float) -> Polyline:
    n = max(1, int(round(length / STEP_M)))
    d = np.linspace(0.0, length, n + 1)
    xy = np.stack([x + d * math.cos(yaw), y + d * math.sin(yaw)], 1)
    return Polyline(xy, np.full(n + 1, float(wrap_angle(yaw))), d)


def _arms(odr: OpenDrive, jid: str) -> list[tuple[str, np.ndarray, float]]:
    """(road id, end point, outward heading [rad]) of each road ending at the junction."""
    arms = []
    for road in odr.roads.values():
        if road.in_junction:
            continue
        for link, contact in ((road.predecessor, "start"), (road.successor, "end")):
            if link is not None and link.element == "junction" and link.id == jid:
                p, h = road.end(contact)
                arms.append((road.id, p, h))
    return arms


def _junction(odr: OpenDrive, jid: str, half: float) -> tuple[Junction, list[Polyline]]:
    """The square junction, and the arms' centre lines run on into its box."""
    arms = _arms(odr, jid)
    if len(arms) not in (3, 4):
        _fail(odr, f"junction {jid}: {len(arms)} roads end there; the town model's junctions "
                   f"are T- or X-junctions (3 or 4 arms)")
    yaw = arms[0][2]
    local = []
    for rid, _, h in arms:
        d = math.degrees(float(wrap_angle(h - yaw)))
        q = round(d / 90.0) * 90
        if abs(d - q) > ARM_TOL_DEG:
            _fail(odr, f"junction {jid}: road {rid} leaves at {d:.1f} deg to road {arms[0][0]}; "
                       f"the town model's junctions have arms at right angles")
        local.append(q % 360)
    if len(set(local)) != len(local):
        _fail(odr, f"junction {jid}: two roads leave it the same way")
    # the centre: the point nearest every arm's centre line (least squares)
    a, b = np.zeros((2, 2)), np.zeros(2)
    for _, p, h in arms:
        n = np.array([-math.sin(h), math.cos(h)])
        a += np.outer(n, n)
        b += np.outer(n, n) @ p
    centre = np.linalg.solve(a, b)
    names = {}
    for (rid, _, h), q in zip(arms, local):
        names[q] = COMPASS[round(math.degrees(float(h)) / 90.0) % 4 * 90]
    if len(set(names.values())) != len(names):
        names = {q: f"road_{rid}" for (rid, _, _), q in zip(arms, local)}
    reach = [float(np.dot(p - centre, [math.cos(h), math.sin(h)])) for _, p, h in arms]
    turn_start = min(reach)
    if turn_start <= half:
        _fail(odr, f"junction {jid}: an arm ends {turn_start:.1f} m from its centre, inside "
                   f"the box of the crossing road ({half:g} m)")
    fillets = [(q, (q + 90) % 360) for q in local if (q + 90) % 360 in local]
    quads = [(int(round(math.cos(math.radians(q1)) + math.cos(math.radians(q2)))),
              int(round(math.sin(math.radians(q1)) + math.sin(math.radians(q2)))))
             for q1, q2 in fillets]
    j = Junction((float(centre[0]), float(centre[1])), float(wrap_angle(yaw)), tuple(quads),
                 _fillet_m(odr, jid, centre, yaw, quads, half, turn_start),
                 arms=tuple((names[q], float(q if q <= 180 else q - 360)) for q in local),
                 turn_start_m=turn_start, half_road_m=half)
    stubs = []
    for (_, p, h), q, r in zip(arms, local, reach):
        through = (q + 180) % 360 in local          # an arm across the box meets this one
        stubs.append(_straight(float(p[0]), float(p[1]), h + math.pi, r - (0.0 if through else half)))
    return j, stubs


def _fillet_m(odr: OpenDrive, jid: str, centre, yaw: float, quads, half: float,
              turn_start: float) -> float:
    """Corner radius [m] fitted to the corner roads (no driving lane) of the junction: the
    nearest of their lane borders to each box corner lies (sqrt 2 - 1) r from it."""
    c, s = math.cos(yaw), math.sin(yaw)
    radii = []
    corners = [r for r in odr.roads.values() if r.junction == jid
               and not any(lane.type in DRIVING for sec in r.sections for lane in sec.lanes.values())]
    for road in corners:
        st = road.samples()
        ids = {0} | {i for sec in road.sections for i in sec.lanes}
        pts = np.concatenate([road.lateral(st, road.border(i, st))[0] for i in ids])
        pts = pts[np.isfinite(pts).all(1)] - centre
        loc = np.stack([c * pts[:, 0] + s * pts[:, 1], -s * pts[:, 0] + c * pts[:, 1]], 1)
        for sx, sy in quads:
            m = (sx * loc[:, 0] > half) & (sy * loc[:, 1] > half)
            if m.any():
                d = np.hypot(sx * loc[m, 0] - half, sy * loc[m, 1] - half).min()
                radii.append(d / (math.sqrt(2.0) - 1.0))
    # no corner roads: a corner from the box to where the arms begin
    return float(max(_median(radii, turn_start - half), 0.5))


def build(odr: OpenDrive) -> OpenDriveTown:
    lane_w, curb, walk = _widths(odr)
    roads = [centre_line(r) for r in odr.roads.values() if not r.in_junction]
    junctions = {}
    for jid in odr.junctions:
        j, stubs = _junction(odr, jid, lane_w)
        junctions[jid] = j
        roads += stubs
    net = RoadNetwork(roads, list(junctions.values()), lane_w, curb, walk, _markings(odr))
    return OpenDriveTown(odr, net, junctions)


# -- the lane graph and routes -------------------------------------------------------------
Key = tuple[str, int]                     # (road id, lane id)


def _lane(road: Road, lane_id: int, at_start: bool):
    sec = road.sections[0 if at_start else -1]
    return sec.lanes.get(lane_id)


def _driving(odr: OpenDrive, key: Key) -> Key:
    road = odr.roads.get(key[0])
    if road is None or not any(key[1] in sec.lanes and sec.lanes[key[1]].type in DRIVING
                               for sec in road.sections):
        _fail(odr, f"road {key[0]} has no driving lane {key[1]}")
    return key


def _linked(odr: OpenDrive, key: Key, forward: bool) -> list[Key]:
    """The lanes a car on lane ``key`` drives into next (forward) or came from."""
    road = odr.roads[key[0]]
    lid = key[1]
    at_end = (lid < 0) == forward                  # which end of the road this side is
    link = road.successor if at_end else road.predecessor
    lane = _lane(road, lid, at_start=not at_end)
    if link is None or lane is None:
        return []
    nxt = lane.successor if at_end else lane.predecessor
    if link.element == "road":
        other = odr.roads.get(link.id)
        if other is None or nxt is None:
            return []
        # entering the other road at its start means driving along it (a right lane)
        along = (link.contact == "start") == forward
        return [(other.id, nxt)] if (nxt < 0) == along and nxt != 0 else []
    j = odr.junctions.get(link.id)
    if j is None:
        return []
    out = []
    for road2 in odr.roads.values():          # connecting lanes that link to this lane
        if road2.junction != j.id:
            continue
        for sec in road2.sections[:1]:
            for lane2 in sec.lanes.values():
                if lane2.type in DRIVING and key in _linked(odr, (road2.id, lane2.id), not forward):
                    out.append((road2.id, lane2.id))
    return out


def lane_route(odr: OpenDrive, via: Key, before_m: float, after_m: float, where: str,
               lead_m: float, tail_m: float):
    """The route through lane ``via``: from before_m before its start to after_m past its
    end, along the lanes linked to it (they must be unique: a junction ahead is the end of
    the line unless ``via`` is a lane of it). Returns the route, its turn commands (for each
    junction lane on it, from lead_m before to tail_m past) and where ``via`` starts [m]."""
    _driving(odr, via)
    chain = [via]
    for forward, need in ((True, after_m), (False, before_m)):
        got, key = 0.0, via
        while got < need:
            nxt = _linked(odr, key, forward)
            if len(nxt) != 1:
                what = "ends" if not nxt else f"meets a junction ({len(nxt)} ways on)"
                raise ConfigError(f"{where}: the lane {'after' if forward else 'before'} road "
                                  f"{via[0]} lane {via[1]} {what} after {got:.1f} m; "
                                  f"{'after_m' if forward else 'before_m'} must be at most that")
            key = nxt[0]
            got += odr.roads[key[0]].length
            if forward:
                chain.append(key)
            else:
                chain.insert(0, key)
    pieces = [odr.roads[k[0]].lane_centre(k[1]) for k in chain]
    xy, yaw, bounds, s0 = [], [], [], 0.0
    for k, p in zip(chain, pieces):
        skip = 1 if xy and np.hypot(*(p.xy[0] - xy[-1][-1])) < 0.05 else 0
        xy.append(p.xy[skip:])
        yaw.append(p.yaw[skip:])
        bounds.append((k, s0, s0 + p.length))
        s0 += p.length
    xy, yaw = np.concatenate(xy), np.concatenate(yaw)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    start = next(b for k, b, _ in bounds if k == via)
    end = next(e for k, _, e in bounds if k == via)
    lo, hi = start - before_m, end + after_m
    i0, i1 = int(np.searchsorted(s, lo)), int(np.searchsorted(s, hi))
    route = Polyline(xy[i0:i1 + 1].copy(), yaw[i0:i1 + 1].copy(), s[i0:i1 + 1] - s[i0])
    commands = []
    for (rid, _), b0, b1 in bounds:
        if not odr.roads[rid].in_junction:
            continue
        m = (s >= b0) & (s <= b1)
        turn = math.degrees(float(wrap_angle(yaw[m][-1] - yaw[m][0])))
        code = LEFT if turn > TURN_DEG else RIGHT if turn < -TURN_DEG else STRAIGHT
        c0, c1 = max(b0 - lead_m - s[i0], 0.0), min(b1 + tail_m - s[i0], route.length)
        if c1 > c0:
            commands.append((float(c0), float(c1), code))
    return route, tuple(commands), float(start - s[i0])


# -- scenarios picked from the map -----------------------------------------------------------
def _turn_deg(road: Road) -> float:
    return math.degrees(sum(0.5 * (g.k0 + g.k1) * g.length for g in road.geometries))


def _order(rid: str):
    return (0, int(rid)) if rid.lstrip("-").isdigit() else (1, rid)


def default_routes(town: OpenDriveTown) -> dict[str, dict]:
    """Route specs ({"via": [road, lane], "before_m", "after_m"}) for the paper's six
    scenarios where the map has their places: the first corner road (by id) both ways, the
    longest straight road, the first T-junction's movements into its stem."""
    odr, out = town.odr, {}
    plain = sorted((r for r in odr.roads.values() if not r.in_junction), key=lambda r: _order(r.id))
    lo, hi = CORNER_TURN_DEG
    corner = next((r for r in plain if lo <= abs(_turn_deg(r)) <= hi), None)
    if corner is not None:
        right_lane = -1 if _turn_deg(corner) < 0 else 1      # a right lane turns as the road
        for name, lane in (("right_turn", right_lane), ("left_turn", -right_lane)):
            out[name] = {"via": [corner.id, lane], "before_m": 20.0, "after_m": 10.0}
    straight = [r for r in plain if abs(_turn_deg(r)) < STRAIGHT_DEG and r.length >= 80.0]
    if straight:
        r = max(straight, key=lambda r: r.length)
        out["straight"] = {"via": [r.id, -1], "before_m": -20.0,
                           "after_m": 72.0 - r.length, "event_s": 32.0}
    for jid in sorted(town.junctions, key=_order):
        arms = _arms(odr, jid)
        if len(arms) != 3:
            continue
        stem = next(rid for rid, _, h in arms if not any(
            abs(math.degrees(float(wrap_angle(h - h2 - math.pi)))) < ARM_TOL_DEG for _, _, h2 in arms))
        moves = _movements(odr, jid)
        turns = {code: (a, via) for (a, b, code), via in moves.items() if b == stem}
        right = turns.get(RIGHT)
        ahead = right and next((v for (a, _, c), v in moves.items()
                                if a == right[0] and c == STRAIGHT), None)
        if right and LEFT in turns and ahead:
            for name, via in (("intersection_right", right[1]), ("intersection_left", turns[LEFT][1]),
                              ("intersection_straight", ahead)):
                out[name] = {"via": list(via), "before_m": 22.0, "after_m": 14.0}
            break
    return out


def _movements(odr: OpenDrive, jid: str) -> dict[tuple[str, str, int], Key]:
    """(arm in, arm out, turn) -> the connecting lane of each movement through a junction."""
    out = {}
    arms = {rid for rid, _, _ in _arms(odr, jid)}
    for road in odr.roads.values():
        if road.junction != jid:
            continue
        for lid, lane in road.sections[0].lanes.items():
            if lane.type not in DRIVING:
                continue
            back, ahead = _linked(odr, (road.id, lid), False), _linked(odr, (road.id, lid), True)
            if len(back) != 1 or len(ahead) != 1 or back[0][0] not in arms or ahead[0][0] not in arms:
                continue
            c = road.lane_centre(lid)
            turn = math.degrees(float(wrap_angle(c.yaw[-1] - c.yaw[0])))
            code = LEFT if turn > TURN_DEG else RIGHT if turn < -TURN_DEG else STRAIGHT
            out[(back[0][0], ahead[0][0], code)] = (road.id, lid)
    return out
