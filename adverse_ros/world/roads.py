"""Two-lane roads with right-hand traffic, and what lies at any point of the map.

Each road is a centre-line polyline; its right half is the lane that runs along the
polyline, its left half the lane that runs against it. Junctions are squares where the
roads meet: no markings there, and no opposite-lane scoring (as in CARLA).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .geometry import Polyline

# Defaults for a network built in code (a town file states its own, towns.py).
LANE_WIDTH_M = 3.5
HALF_ROAD_M = LANE_WIDTH_M            # two lanes
CURB_M = 0.2                          # [m] curb strip at the road edge
SIDEWALK_M = 2.5                      # [m] width of the sidewalk beyond the road edge

# Labels of the ground.
OFFROAD, SIDEWALK, LANE, JUNCTION = 0, 1, 2, 3
LABEL_NAMES = {OFFROAD: "offroad", SIDEWALK: "sidewalk", LANE: "lane", JUNCTION: "junction"}


@dataclass(frozen=True)
class Junction:
    """A square junction. markings_half_m: no paint inside; scoring_half_m: no lane scoring
    (both default from the road's half width). arms: (name, outward heading [deg] in the
    junction frame) of each road leaving it; turn_start_m: where turn arcs begin, from the
    centre along each arm."""

    center: tuple[float, float]
    yaw: float = 0.0                                 # [rad] of the junction's local frame
    fillets: tuple[tuple[int, int], ...] = ()        # local quadrants with a rounded corner
    fillet_m: float = 4.0                            # [m] corner (curb) radius
    markings_half_m: float | None = None
    scoring_half_m: float | None = None
    arms: tuple[tuple[str, float], ...] = (("east_arm", 0.0), ("west_arm", 180.0), ("stem", -90.0))
    turn_start_m: float = 8.5
    half_road_m: float = HALF_ROAD_M

    def __post_init__(self):
        if self.markings_half_m is None:
            object.__setattr__(self, "markings_half_m", self.half_road_m)
        if self.scoring_half_m is None:
            object.__setattr__(self, "scoring_half_m", self.half_road_m + 5.0)

    @property
    def outward_deg(self) -> dict[str, float]:
        """Arm name -> local heading [deg] of a car leaving by it."""
        return dict(self.arms)

    def local(self, xy: np.ndarray) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        d = xy - np.asarray(self.center)
        return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)

    def contains(self, xy: np.ndarray, half: float) -> np.ndarray:
        d = np.abs(self.local(xy))
        return (d[:, 0] < half) & (d[:, 1] < half)

    def in_fillet(self, xy: np.ndarray) -> np.ndarray:
        """Points of the rounded corners between two arms: road, not sidewalk."""
        loc, out = self.local(xy), np.zeros(len(xy), dtype=bool)
        half = self.half_road_m
        edge = half + self.fillet_m
        for sx, sy in self.fillets:
            lx, ly = sx * loc[:, 0], sy * loc[:, 1]
            box = (lx >= half) & (lx < edge) & (ly >= half) & (ly < edge)
            out |= box & ((lx - edge) ** 2 + (ly - edge) ** 2 > self.fillet_m ** 2)
        return out


@dataclass(frozen=True)
class Markings:
    """The paint of every road: the centre line ("double": two solid lines from double_m[0]
    to double_m[1] each side; "solid" or "broken": one line centre_width_m wide; "none") in
    its colour, and the edge lines ("solid" white, 0.15 m wide, 0.25 m inside the road
    edge, or "none"). The default is the hand-built towns' paint."""

    centre: str = "double"
    centre_color: str = "yellow"
    double_m: tuple[float, float] = (0.07, 0.19)  # [m] 12 cm lines, 14 cm apart
    centre_width_m: float = 0.125
    edge: str = "solid"
    dash_m: tuple[float, float] = (3.0, 6.0)      # [m] a broken line's dash and gap


@dataclass(frozen=True)
class GroundQuery:
    """Per point: label, signed lateral offset from the nearest centre line [m] (positive =
    left of it), travel direction of the lane there (unit 2-vector), and marking-free flag."""

    label: np.ndarray
    lateral_m: np.ndarray
    lane_dir: np.ndarray
    in_junction: np.ndarray
    along_m: np.ndarray = field(default=None, repr=False)   # [m] along the nearest road


class RoadNetwork:
    """Roads and junctions of a town, with fast point queries on a KD tree of centre lines.
    Every road has two lanes of lane_width_m, a curb strip curb_m wide at its edge and a
    sidewalk sidewalk_m wide beyond it [m]."""

    def __init__(self, roads: list[Polyline], junctions: list[Junction],
                 lane_width_m: float = LANE_WIDTH_M, curb_m: float = CURB_M,
                 sidewalk_m: float = SIDEWALK_M, markings: Markings = Markings()):
        self.roads = roads
        self.junctions = junctions
        self.lane_width_m, self.curb_m, self.sidewalk_m = lane_width_m, curb_m, sidewalk_m
        self.markings = markings
        self.half_road_m = lane_width_m            # two lanes
        self._xy = np.concatenate([r.xy for r in roads])
        self._s = np.concatenate([r.s for r in roads])
        yaw = np.concatenate([r.yaw for r in roads])
        self._tangent = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
        self._tree = cKDTree(self._xy)

    def bounds(self, margin_m: float = 0.0) -> tuple[float, float, float, float]:
        lo, hi = self._xy.min(axis=0) - margin_m, self._xy.max(axis=0) + margin_m
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def query(self, xy: np.ndarray) -> GroundQuery:
        """Classify M x 2 points [m]."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        half, walk = self.half_road_m, self.sidewalk_m
        dist, idx = self._tree.query(xy, distance_upper_bound=half + walk + 5.0)
        far = ~np.isfinite(dist)
        idx = np.where(far, 0, idx)
        tangent = self._tangent[idx]
        rel = xy - self._xy[idx]
        lateral = tangent[:, 0] * rel[:, 1] - tangent[:, 1] * rel[:, 0]
        lateral = np.where(far, np.inf, lateral)
        # Sampling error of the nearest vertex is below STEP_M^2 / 8 [m]: negligible.
        absd = np.where(far, np.inf, np.abs(lateral))
        label = np.full(len(xy), OFFROAD, dtype=np.uint8)
        label[absd < half + walk] = SIDEWALK
        on_road = absd < half
        label[on_road] = LANE
        in_markfree = np.zeros(len(xy), dtype=bool)
        lo, hi = (xy.min(axis=0), xy.max(axis=0)) if len(xy) else (np.zeros(2), np.zeros(2))
        for j in self.junctions:
            # a junction whose squares and corners lie clear of every point changes nothing
            reach = 1.5 * max(j.scoring_half_m, j.markings_half_m, j.half_road_m + j.fillet_m)
            if np.any(np.asarray(j.center) < lo - reach) or np.any(np.asarray(j.center) > hi + reach):
                continue
            label[j.in_fillet(xy)] = JUNCTION
            label[(label == JUNCTION) | (on_road & j.contains(xy, j.scoring_half_m))] = JUNCTION
            in_markfree |= j.contains(xy, j.markings_half_m)
        lane_dir = np.where((lateral < 0)[:, None], tangent, -tangent)
        return GroundQuery(label, lateral, lane_dir, in_markfree, self._s[idx])


def _value_noise(xy: np.ndarray, cell_m: float, seed: int) -> np.ndarray:
    """Deterministic per-cell noise in [-1, 1] from world coordinates."""
    ij = np.floor(xy / cell_m).astype(np.int64)
    h = (ij[:, 0] * 73856093) ^ (ij[:, 1] * 19349663) ^ (seed * 83492791)
    h = (h ^ (h >> 13)) * 1274126177
    return ((h & 0xFFFF).astype(np.float64) / 32767.5) - 1.0


# Ground colours (RGB, 0..255).
ASPHALT = np.array([84.0, 84.0, 88.0])
YELLOW = np.array([214.0, 180.0, 40.0])
WHITE = np.array([225.0, 225.0, 222.0])
CURB = np.array([190.0, 186.0, 178.0])
CONCRETE = np.array([160.0, 156.0, 150.0])
GRASS = np.array([72.0, 104.0, 58.0])
PAINT = {"yellow": YELLOW, "white": WHITE, "standard": WHITE}


def ground_colors(net: RoadNetwork, xy: np.ndarray, seed: int = 0) -> np.ndarray:
    """Paint of the ground at M x 2 points: M x 3 uint8 RGB. The same function paints the
    road tiles and the area under the decal, so an empty decal matches the road."""
    q = net.query(xy)
    half = net.half_road_m
    absd = np.abs(q.lateral_m)
    grain = _value_noise(xy, 0.06, seed)
    rgb = np.empty((len(xy), 3))
    rgb[:] = GRASS
    rgb += (grain * 10.0)[:, None]
    road = (q.label == LANE) | (q.label == JUNCTION)
    side = q.label == SIDEWALK
    with np.errstate(invalid="ignore"):
        slab_edge = (np.abs(np.sin(np.pi * (absd - half) / 1.25)) < 0.03)
    rgb[side] = CONCRETE + (grain[side] * 5.0)[:, None]
    rgb[side & slab_edge] = CONCRETE - 35.0
    rgb[side & (absd < half + net.curb_m)] = CURB
    rgb[road] = ASPHALT + (grain[road] * 6.0)[:, None]
    paint = road & ~q.in_junction
    m = net.markings
    if m.centre == "double":                                  # two lines, 0.14 m apart
        centre = paint & (absd > m.double_m[0]) & (absd < m.double_m[1])
    elif m.centre in ("solid", "broken"):
        centre = paint & (absd < m.centre_width_m / 2)
        if m.centre == "broken":
            centre &= np.mod(q.along_m, sum(m.dash_m)) < m.dash_m[0]
    else:
        centre = np.zeros(len(xy), dtype=bool)
    rgb[centre] = PAINT.get(m.centre_color, YELLOW)
    if m.edge == "solid":
        rgb[paint & (absd > half - 0.40) & (absd < half - 0.25)] = WHITE
    return np.clip(rgb, 0, 255).astype(np.uint8)


def tile_has_ground(net: RoadNetwork, x0: float, y0: float, size_m: float) -> bool:
    """Whether a square tile holds any road or sidewalk (tiles elsewhere stay grass)."""
    g = np.linspace(0, size_m, 9)
    xx, yy = np.meshgrid(x0 + g, y0 + g)
    pts = np.stack([xx.ravel(), yy.ravel()], axis=1)
    ground = net.half_road_m + net.sidewalk_m
    dist, _ = net._tree.query(pts, distance_upper_bound=ground + size_m)
    return bool(np.any(dist < ground + size_m * 0.75))
