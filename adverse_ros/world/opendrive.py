"""Reading OpenDRIVE (1.4-1.6) road networks: reference lines, lane sections, lane widths,
road marks, links and junction connections.

Supported: plan-view geometry made of ``line``, ``arc`` and ``spiral`` (a clothoid:
curvature linear in s); ``laneOffset`` and lane ``width`` cubic polynomials; several lane
sections per road; ``roadMark`` type, colour and width; road and lane links; junction
connections. The world is flat, so elevation and superelevation are read past. Anything
else that shapes the ground (``poly3``, ``paramPoly3``, lane ``border`` records, an unknown
lane type) raises ConfigError in one line naming the element and the road.

Coordinates: the file's inertial frame (x east, y north), as the map frame (REP-103).
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .geometry import STEP_M, Polyline, wrap_angle

GEOMETRIES = ("line", "arc", "spiral")
# OpenDRIVE 1.4-1.6 lane types, and which of them the town model can draw ("none" and the
# others in IGNORED lie outside the road surface and are not drawn).
DRIVING = ("driving",)
EDGE = ("shoulder", "border", "curb")
WALK = ("sidewalk", "walking")
IGNORED = ("none",)
LANE_TYPES = DRIVING + EDGE + WALK + IGNORED
SUBSTEP_M = 0.01                  # [m] integration step of a spiral


def fail(path, road: str, msg: str):
    where = f"road {road}: " if road else ""
    raise ConfigError(f"OpenDRIVE file {path}: {where}{msg}")


@dataclass(frozen=True)
class Cubic:
    """a + b ds + c ds^2 + d ds^3, ds from s0 [m]."""

    s0: float
    a: float
    b: float = 0.0
    c: float = 0.0
    d: float = 0.0

    def __call__(self, s):
        ds = np.asarray(s, dtype=np.float64) - self.s0
        return self.a + ds * (self.b + ds * (self.c + ds * self.d))


def _piecewise(polys: tuple[Cubic, ...], s) -> np.ndarray:
    """Evaluate a list of cubics, each valid from its s0 to the next one's."""
    s = np.asarray(s, dtype=np.float64)
    if not polys:
        return np.zeros_like(s)
    starts = np.array([p.s0 for p in polys])
    k = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(polys) - 1)
    out = np.empty_like(s)
    for i, p in enumerate(polys):
        m = k == i
        out[m] = p(s[m])
    return out


@dataclass(frozen=True)
class Geometry:
    """One plan-view record: start s, pose and length; curvature k0 at its start, k1 at its
    end (line: 0, 0; arc: k, k; spiral: curvStart, curvEnd) [1/m], positive = left."""

    s: float
    x: float
    y: float
    hdg: float
    length: float
    kind: str
    k0: float = 0.0
    k1: float = 0.0

    def sample(self, ds) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x, y, heading at distances ds (0 <= ds <= length) from the start."""
        ds = np.asarray(ds, dtype=np.float64)
        if self.kind == "line" or (self.kind == "arc" and self.k0 == 0.0):
            h = np.full_like(ds, self.hdg)
            return self.x + ds * math.cos(self.hdg), self.y + ds * math.sin(self.hdg), h
        if self.kind == "arc":
            k, h = self.k0, self.hdg + self.k0 * ds
            return (self.x + (np.sin(h) - math.sin(self.hdg)) / k,
                    self.y - (np.cos(h) - math.cos(self.hdg)) / k, h)
        # spiral: integrate the heading exactly, the position by midpoints on a fine grid
        n = max(1, int(math.ceil(self.length / SUBSTEP_M)))
        t = np.linspace(0.0, self.length, n + 1)
        rate = (self.k1 - self.k0) / self.length
        mid = 0.5 * (t[1:] + t[:-1])
        hm = self.hdg + self.k0 * mid + 0.5 * rate * mid ** 2
        step = np.diff(t)
        xs = np.concatenate([[self.x], self.x + np.cumsum(step * np.cos(hm))])
        ys = np.concatenate([[self.y], self.y + np.cumsum(step * np.sin(hm))])
        return (np.interp(ds, t, xs), np.interp(ds, t, ys),
                self.hdg + self.k0 * ds + 0.5 * rate * ds ** 2)


@dataclass(frozen=True)
class RoadMark:
    s0: float                 # [m] along the road, where it starts
    type: str                 # solid, broken, "solid solid", curb, none, ...
    color: str
    width: float              # [m]; 0 where the file gives none


@dataclass(frozen=True)
class Lane:
    id: int                   # > 0 left of the centre lane, < 0 right of it
    type: str
    widths: tuple[Cubic, ...]        # s0 of each relative to the road start
    marks: tuple[RoadMark, ...]
    predecessor: int | None = None
    successor: int | None = None

    def width(self, s) -> np.ndarray:
        return np.maximum(_piecewise(self.widths, s), 0.0)


@dataclass(frozen=True)
class LaneSection:
    s: float
    lanes: dict[int, Lane]           # every lane but the centre one
    centre_marks: tuple[RoadMark, ...]

    def side(self, sign: int) -> list[Lane]:
        """The lanes on one side (+1 left, -1 right), from the centre outward."""
        return [self.lanes[i] for i in sorted(self.lanes, key=abs) if (i > 0) == (sign > 0)]


@dataclass(frozen=True)
class Link:
    element: str              # "road" or "junction"
    id: str
    contact: str = ""         # "start" or "end" for a road


@dataclass(frozen=True)
class Road:
    id: str
    length: float
    junction: str             # "-1" outside junctions
    geometries: tuple[Geometry, ...]
    offsets: tuple[Cubic, ...]
    sections: tuple[LaneSection, ...]
    predecessor: Link | None = None
    successor: Link | None = None

    @property
    def in_junction(self) -> bool:
        return self.junction != "-1"

    def samples(self) -> np.ndarray:
        """Arc lengths [m] at which the road is sampled: STEP_M apart, every geometry's
        start and the road's end included."""
        s = np.concatenate([np.arange(g.s, g.s + g.length, STEP_M) for g in self.geometries]
                           + [[self.length]])
        return np.unique(np.clip(s, 0.0, self.length))

    def reference(self, s) -> tuple[np.ndarray, np.ndarray]:
        """N x 2 positions [m] and headings [rad] of the reference line at arc lengths s."""
        s = np.asarray(s, dtype=np.float64)
        starts = np.array([g.s for g in self.geometries])
        k = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(starts) - 1)
        xy, hdg = np.empty((len(s), 2)), np.empty(len(s))
        for i, g in enumerate(self.geometries):
            m = k == i
            x, y, h = g.sample(np.clip(s[m] - g.s, 0.0, g.length))
            xy[m, 0], xy[m, 1], hdg[m] = x, y, h
        return xy, hdg

    def section_at(self, s: float) -> LaneSection:
        starts = [sec.s for sec in self.sections]
        return self.sections[max(0, int(np.searchsorted(starts, s, side="right")) - 1)]

    def border(self, lane_id: int, s) -> np.ndarray:
        """Lateral position [m] (positive = left of the reference line) of a lane's outer
        border at arc lengths s; lane 0: the centre lane (the lane offset)."""
        s = np.atleast_1d(np.asarray(s, dtype=np.float64))
        t = _piecewise(self.offsets, s)
        if lane_id == 0:
            return t
        sign = 1 if lane_id > 0 else -1
        starts = [sec.s for sec in self.sections]
        k = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(starts) - 1)
        for i, sec in enumerate(self.sections):
            m = k == i
            side = sec.side(sign)
            if lane_id not in [lane.id for lane in side]:
                t[m] = np.nan              # the lane does not exist in this section
                continue
            for lane in side:
                t[m] += sign * lane.width(s[m])
                if lane.id == lane_id:
                    break
        return t

    def lateral(self, s, t) -> tuple[np.ndarray, np.ndarray]:
        """Points at arc lengths s, lateral offsets t [m] (left positive), and the
        reference headings there."""
        xy, h = self.reference(s)
        return xy + np.stack([-np.sin(h), np.cos(h)], 1) * np.asarray(t)[:, None], h

    def lane_centre(self, lane_id: int) -> Polyline:
        """The centre line of a lane in its driving direction (right lanes, id < 0, run
        along the road; left lanes against it)."""
        s = self.samples()
        inner = self.border(lane_id - (1 if lane_id > 0 else -1), s)
        outer = self.border(lane_id, s)
        ok = np.isfinite(outer)
        xy, h = self.lateral(s[ok], 0.5 * (inner[ok] + outer[ok]))
        if lane_id > 0:
            xy, h = xy[::-1], h[::-1] + math.pi
        seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        return Polyline(xy, wrap_angle(h), np.concatenate([[0.0], np.cumsum(seg)]))

    def end(self, contact: str) -> tuple[np.ndarray, float]:
        """Position of the lane offset line at the road's "start" or "end", and the heading
        [rad] pointing into the road from there."""
        s = 0.0 if contact == "start" else self.length
        xy, h = self.lateral(np.array([s]), _piecewise(self.offsets, [s]))
        return xy[0], float(h[0] + (0.0 if contact == "start" else math.pi))


@dataclass(frozen=True)
class Connection:
    incoming: str
    connecting: str
    contact: str                                  # where traffic enters the connecting road
    lane_links: tuple[tuple[int, int], ...]       # (from lane of incoming, to lane)


@dataclass(frozen=True)
class Junction:
    id: str
    connections: tuple[Connection, ...]


@dataclass(frozen=True)
class OpenDrive:
    path: str
    version: tuple[int, int]
    roads: dict[str, Road]
    junctions: dict[str, Junction]


# -- reading ---------------------------------------------------------------------------------
def _num(path, road: str, el, key: str, default=None) -> float:
    v = el.get(key)
    if v is None:
        if default is not None:
            return default
        fail(path, road, f"<{el.tag}> lacks {key!r}")
    try:
        x = float(v)
    except ValueError:
        x = math.nan
    if not math.isfinite(x):
        fail(path, road, f"<{el.tag}> {key}={v!r} is not a number")
    return x


def _cubic(path, road: str, el, s_key: str) -> Cubic:
    return Cubic(*(_num(path, road, el, k, 0.0 if k != s_key else None)
                   for k in (s_key, "a", "b", "c", "d")))


def _link(el) -> Link | None:
    if el is None:
        return None
    return Link(el.get("elementType", "road"), el.get("elementId", ""), el.get("contactPoint", ""))


def _geometry(path, road: str, g) -> Geometry:
    args = [_num(path, road, g, k) for k in ("s", "x", "y", "hdg", "length")]
    kids = list(g)
    if len(kids) != 1:
        fail(path, road, f"<geometry> at s={args[0]:g} needs exactly one shape element")
    shape = kids[0]
    if shape.tag not in GEOMETRIES:
        fail(path, road, f"geometry <{shape.tag}> is not supported (only "
                         f"{', '.join(GEOMETRIES)})")
    if args[4] <= 0:
        fail(path, road, f"<geometry> at s={args[0]:g} has length {args[4]:g}")
    if shape.tag == "arc":
        k = _num(path, road, shape, "curvature")
        return Geometry(*args, "arc", k, k)
    if shape.tag == "spiral":
        return Geometry(*args, "spiral", _num(path, road, shape, "curvStart"),
                        _num(path, road, shape, "curvEnd"))
    return Geometry(*args, "line")


def _marks(path, road: str, lane_el, s0: float) -> tuple[RoadMark, ...]:
    return tuple(RoadMark(s0 + _num(path, road, m, "sOffset", 0.0), m.get("type", "none"),
                          m.get("color", "standard"), _num(path, road, m, "width", 0.0))
                 for m in lane_el.findall("roadMark"))


def _lane(path, road: str, el, s0: float) -> Lane:
    try:
        lid = int(el.get("id", ""))
    except ValueError:
        fail(path, road, f"<lane> id={el.get('id')!r} is not an integer")
    kind = el.get("type", "none")
    if kind not in LANE_TYPES:
        fail(path, road, f"lane {lid}: lane type {kind!r} is not supported (only "
                         f"{', '.join(LANE_TYPES)})")
    if el.find("border") is not None:
        fail(path, road, f"lane {lid}: <border> is not supported (give lane widths)")
    widths = tuple(_cubic(path, road, w, "sOffset") for w in el.findall("width"))
    widths = tuple(Cubic(s0 + w.s0, w.a, w.b, w.c, w.d) for w in widths)
    if lid != 0 and not widths:
        fail(path, road, f"lane {lid}: has no <width>")
    link = el.find("link")
    pre = link.find("predecessor") if link is not None else None
    suc = link.find("successor") if link is not None else None
    return Lane(lid, kind, widths, _marks(path, road, el, s0),
                None if pre is None else int(pre.get("id")),
                None if suc is None else int(suc.get("id")))


def _road(path, el) -> Road:
    rid = el.get("id", "")
    if not rid:
        fail(path, "", "a <road> has no id")
    length = _num(path, rid, el, "length")
    pv = el.find("planView")
    geos = tuple(sorted((_geometry(path, rid, g) for g in
                         (pv.findall("geometry") if pv is not None else [])), key=lambda g: g.s))
    if not geos:
        fail(path, rid, "has no <planView> geometry")
    lanes_el = el.find("lanes")
    if lanes_el is None:
        fail(path, rid, "has no <lanes>")
    offsets = tuple(sorted((_cubic(path, rid, o, "s") for o in lanes_el.findall("laneOffset")),
                           key=lambda c: c.s0))
    sections = []
    for sec in lanes_el.findall("laneSection"):
        s0 = _num(path, rid, sec, "s")
        lanes, centre = {}, ()
        for side in ("left", "center", "right"):
            for ln in sec.findall(f"{side}/lane"):
                lane = _lane(path, rid, ln, s0)
                if lane.id == 0:
                    centre = lane.marks
                elif (lane.id > 0) != (side == "left"):
                    fail(path, rid, f"lane {lane.id} lies in <{side}>")
                else:
                    lanes[lane.id] = lane
        sections.append(LaneSection(s0, lanes, centre))
    if not sections:
        fail(path, rid, "has no <laneSection>")
    link = el.find("link")
    return Road(rid, length, el.get("junction", "-1"), geos, offsets,
                tuple(sorted(sections, key=lambda x: x.s)),
                _link(link.find("predecessor")) if link is not None else None,
                _link(link.find("successor")) if link is not None else None)


def _junction(path, el) -> Junction:
    jid = el.get("id", "")
    conns = []
    for c in el.findall("connection"):
        links = tuple((int(ll.get("from")), int(ll.get("to"))) for ll in c.findall("laneLink"))
        conns.append(Connection(c.get("incomingRoad", ""), c.get("connectingRoad", ""),
                                c.get("contactPoint", "start"), links))
    return Junction(jid, tuple(conns))


def read(path) -> OpenDrive:
    """Parse an OpenDRIVE file; ConfigError in one line for anything it cannot represent."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except OSError as exc:
        raise ConfigError(f"OpenDRIVE file {path}: cannot be read ({exc.strerror})") from None
    except ET.ParseError as exc:
        raise ConfigError(f"OpenDRIVE file {path}: not valid XML ({exc})") from None
    if root.tag != "OpenDRIVE":
        fail(path, "", f"the root element is <{root.tag}>, not <OpenDRIVE>")
    header = root.find("header")
    version = (1, 4)
    if header is not None:
        version = (int(header.get("revMajor", 1)), int(header.get("revMinor", 4)))
    if version[0] != 1 or not 4 <= version[1] <= 6:
        fail(path, "", f"OpenDRIVE {version[0]}.{version[1]} is not supported (1.4-1.6)")
    roads = {}
    for el in root.findall("road"):
        road = _road(path, el)
        if road.id in roads:
            fail(path, road.id, "appears twice")
        roads[road.id] = road
    if not roads:
        fail(path, "", "has no <road>")
    junctions = {}
    for el in root.findall("junction"):
        j = _junction(path, el)
        junctions[j.id] = j
        for c in j.connections:
            for rid in (c.incoming, c.connecting):
                if rid not in roads:
                    fail(path, "", f"junction {j.id}: a connection names road {rid!r}, "
                                   f"which the file lacks")
    return OpenDrive(str(path), version, roads, junctions)
