"""Towns as data: the packaged town files build the towns pinned by town_fingerprints.json
(recorded from the code-built towns they replaced, which matched them to the bit and to the
pixel), a town with two junctions gives each route its own junction, and broken town files
fail in one line.

After a deliberate change of a town: ``.venv/bin/python tests/world/test_towns.py --record``.
"""
import copy
import hashlib
import json
import math
import sys
import tomllib
from dataclasses import astuple
from pathlib import Path

import numpy as np
import pytest

from adverse_ros.contract import STRAIGHT, Control
from adverse_ros.errors import ConfigError
from adverse_ros.world.junction import exit_after, route_exit_arm
from adverse_ros.world.regions import DEFAULT_REGION, regions_of
from adverse_ros.world.roads import JUNCTION, LANE, ground_colors
from adverse_ros.world.simulator import World
from adverse_ros.world.towns import TOWN_DIR, TOWNS, load_town

HERE = Path(__file__).resolve().parent
FINGERPRINTS = HERE / "town_fingerprints.json"
FRAMES = ("right_turn", "intersection_left")     # start frames rendered per town
TOL_M = 1e-9


def _arr(a) -> dict:
    """A float array as its length, column sums and a dozen rows: exact data would pin the
    last bit, which numpy's trigonometry may change from one CPU to another."""
    a = np.asarray(a, dtype=np.float64).reshape(len(a), -1)
    rows = np.linspace(0, len(a) - 1, 12).round().astype(int) if len(a) else []
    return {"n": len(a), "sum": a.sum(0).tolist(), "rows": a[rows].tolist()}


def _sha(a) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def _region(r) -> list:
    return None if r is None else [r.x, r.y, r.yaw, r.size_m]


def fingerprint(town) -> dict:
    net = town.network
    routes = {}
    for group in ("scenarios", "training_routes"):
        for name, sc in getattr(town, group).items():
            routes[name] = {"group": group, "town": sc.town, "xy": _arr(sc.route.xy),
                            "yaw": _arr(sc.route.yaw), "s": _arr(sc.route.s),
                            "commands": [list(c) for c in sc.commands], "attack": _region(sc.attack),
                            "max_frames": sc.max_frames, "start_speed_mps": sc.start_speed_mps,
                            "event_s": sc.event_s}
    x0, y0, x1, y1 = net.bounds(10.0)
    rng = np.random.default_rng(0)
    pts = np.stack([rng.uniform(x0, x1, 20000), rng.uniform(y0, y1, 20000)], 1)
    q = net.query(pts)
    return {
        "name": town.name,
        "widths": [net.lane_width_m, net.curb_m, net.sidewalk_m],
        "roads": [{"xy": _arr(r.xy), "yaw": _arr(r.yaw), "s": _arr(r.s)} for r in net.roads],
        "junctions": [[*j.center, j.yaw, [list(f) for f in j.fillets], j.fillet_m,
                       j.markings_half_m, j.scoring_half_m, [list(a) for a in j.arms],
                       j.turn_start_m] for j in net.junctions],
        "buildings": _arr([[b.x, b.y, b.yaw, *b.size, *b.color] for b in town.buildings]),
        "poles": _arr([astuple(p) for p in town.poles]),
        "routes": routes,
        "regions": {f"{sc}/{name}/{size:g}": _region(town.region(sc, name, size))
                    for sc in DEFAULT_REGION if town.route(sc) for name in regions_of(sc)
                    for size in (3.0, 7.0, 12.0)},
        "ground": {"label": _sha(q.label), "in_junction": _sha(q.in_junction),
                   "lateral_m": _arr(np.where(np.isfinite(q.lateral_m), q.lateral_m, 0.0)),
                   "lane_dir": _arr(q.lane_dir), "colors": _sha(ground_colors(net, pts[:5000]))},
    }


def start_frames(world, town: str) -> dict:
    return {sc: _sha(world.reset(town, sc).image) for sc in FRAMES}


def _diff(want, got, path="") -> list[str]:
    """Where got differs from want: floats to TOL_M (column sums to TOL_M per row summed)."""
    if isinstance(want, dict):
        if set(want) != set(got):
            return [f"{path}: keys {sorted(set(want) ^ set(got))}"]
        tol = TOL_M * max(want.get("n", 1), 1) if "n" in want else TOL_M
        return [d for k in want for d in _diff(want[k], got[k], f"{path}/{k}")
                if not (k == "sum" and np.allclose(want[k], got[k], rtol=0, atol=tol))]
    if isinstance(want, list):
        if not isinstance(got, list) or len(want) != len(got):
            return [f"{path}: {want!r} != {got!r}"]
        return [d for i, (w, g) in enumerate(zip(want, got)) for d in _diff(w, g, f"{path}[{i}]")]
    if isinstance(want, float) and isinstance(got, (int, float)):
        return [] if math.isclose(want, got, rel_tol=0, abs_tol=TOL_M) else [f"{path}: {want} != {got}"]
    return [] if want == got else [f"{path}: {want!r} != {got!r}"]


def _json(obj):
    """Tuples as lists, as the recorded file holds them."""
    return json.loads(json.dumps(obj))


@pytest.fixture(scope="module")
def recorded():
    return json.loads(FINGERPRINTS.read_text())


def test_the_packaged_towns_are_the_town_files():
    assert TOWNS == ("carla_town01", "town01", "town02", "town_a", "town_b")
    for name in TOWNS:
        assert load_town(name).source == str(TOWN_DIR / f"{name}.json")


@pytest.mark.parametrize("name", TOWNS)
def test_town_geometry_matches_its_fingerprint(name, recorded):
    diffs = _diff(recorded[name]["geometry"], _json(fingerprint(load_town(name))))
    assert diffs == [], diffs[:10]


@pytest.mark.parametrize("name", TOWNS)
def test_start_frames_match_their_fingerprint(name, recorded, world):
    assert start_frames(world, name) == recorded[name]["frames"]


def test_a_path_loads_the_same_town_as_its_name(world):
    path = str(TOWN_DIR / "town_b.json")
    by_path, by_name = load_town(path), load_town("town_b")
    assert by_path is not by_name and by_path.name == "town_b"
    assert _diff(_json(fingerprint(by_name)), _json(fingerprint(by_path))) == []
    world.reset(path, "right_turn")
    assert world.town is by_path
    scene = world.scene
    world.reset(path, "intersection_left")
    assert world.scene is scene                 # the same file: no scene rebuild per episode


def test_town_files_ship_with_the_package():
    cfg = tomllib.loads((HERE.parents[1] / "pyproject.toml").read_text())
    globs = cfg["tool"]["setuptools"]["package-data"]["adverse_ros.world"]
    shipped = {p for g in globs for p in (HERE.parents[1] / "adverse_ros" / "world").glob(g)}
    assert shipped and set(TOWN_DIR.glob("*.json")) <= shipped


# -- a town with two junctions ---------------------------------------------------------------
def _t_junction(x: float) -> dict:
    return {"at": [x, 0.0], "yaw_deg": 0.0, "arms": {"east_arm": 0.0, "west_arm": 180.0, "stem": -90.0},
            "fillets": [[-1, -1], [1, -1]], "fillet_m": 4.0, "turn_start_m": 8.5}


def two_junction_town() -> dict:
    """A main road west to east with a T-junction at x = 0 and one at x = 60, each with a
    stem to the south; town_a's widths and placement rules."""
    d = json.loads((TOWN_DIR / "town_a.json").read_text())
    d.update(name="two_junctions", frame={"yaw_deg": 90.0, "origin": [5.0, -3.0]})
    d["roads"] = {"main": {"start": [-45.0, 0.0, 0.0], "segments": [{"line": 150.0}]},
                  "stem_w": {"start": [0.0, 0.0, -90.0], "segments": [{"line": 35.0}]},
                  "stem_e": {"start": [60.0, 0.0, -90.0], "segments": [{"line": 35.0}]}}
    d["junctions"] = {"west": _t_junction(0.0), "east": _t_junction(60.0)}
    east, west = {"junction": "east", "out_m": 14.0}, {"junction": "west", "out_m": 14.0}
    d["scenarios"] = {
        "straight": {"path": {"start": [-40.0, -1.75, 0.0], "segments": [{"line": 135.0}]},
                     "event_s": 32.0},                     # crosses both: the west one first
        "intersection_right": {**east, "from": "west_arm", "start_m": 30.0, "turn": "right"},
        "intersection_left": {**west, "from": "east_arm", "start_m": 30.0, "turn": "left"},
        "intersection_straight": {**east, "from": "east_arm", "start_m": 30.0, "turn": "straight"}}
    d["training_routes"] = {"stem_left": {**west, "from": "stem", "start_m": 30.0, "turn": "left"}}
    return d


@pytest.fixture(scope="module")
def two_junctions(tmp_path_factory):
    path = tmp_path_factory.mktemp("towns") / "two_junctions.json"
    path.write_text(json.dumps(two_junction_town()))
    return str(path)


def test_each_route_finds_its_own_junction(two_junctions):
    town = load_town(two_junctions)
    west, east = town.network.junctions
    assert np.allclose(west.center, (5.0, -3.0)) and not np.allclose(east.center, west.center)
    expect = {"intersection_right": (east, "stem"), "intersection_left": (west, "stem"),
              "intersection_straight": (east, "west_arm"), "stem_left": (west, "west_arm")}
    for name, (j, arm) in expect.items():
        route = town.route(name).route
        assert town.junction_on(route) is j, name
        assert route_exit_arm(j, route) == arm, name
        assert np.allclose(town.region(name, "junction").x, j.center[0]), name
        assert town.network.query(route.xy[:1]).label[0] == LANE       # starts on its lane
    assert town.junction_on(town.route("straight").route) is west     # the first along it
    assert exit_after(east, town.route("intersection_right").route, STRAIGHT) == "east_arm"
    assert town.region("intersection_right").x == pytest.approx(
        town.route("intersection_right").attack.x)
    for name in ("intersection_right", "intersection_left"):   # the default patch: on the turn
        r = town.region(name)
        assert town.network.query(np.array([[r.x, r.y]])).label[0] in (LANE, JUNCTION)


def test_the_world_judges_a_route_at_its_own_junction(two_junctions):
    """Straight on where the route turns right at the east junction: a route error onto the
    east junction's east arm (the west junction knows nothing of this route)."""
    w = World()
    try:
        frame = w.reset(two_junctions, "intersection_right")
        while not frame.done:
            frame = w.step(Control(steer=0.0, throttle=0.45 if frame.state.speed_mps < 6 else 0.0))
        s = w.summary()
    finally:
        w.close()
    assert (s["infraction_class"], s["exit_arm"], s["route_exit_arm"]) == \
        ("route_error", "east_arm", "stem")


# -- broken files ------------------------------------------------------------------------------
def _broken(edit):
    d = copy.deepcopy(two_junction_town())
    edit(d)
    return d


BROKEN = [
    (lambda d: d.pop("frame"), "top level: missing 'frame'"),
    (lambda d: d.update(format=2), 'needs "format": 1'),
    (lambda d: d.update(lane_width_m=-3.5), "'lane_width_m' must be > 0"),
    (lambda d: d["roads"]["main"]["segments"].append({"arc": 10.0}), "segment 1: must be"),
    (lambda d: d["roads"]["main"]["segments"].append({"arc": 10.0, "deg": 0}), "'deg' must be"),
    (lambda d: d["junctions"]["west"]["arms"].pop("stem"), "no exit left"),
    (lambda d: d["scenarios"]["intersection_left"].update(junction="north"), "no junction 'north'"),
    (lambda d: d["scenarios"]["intersection_left"].update({"from": "north_arm"}), "no arm 'north_arm'"),
    (lambda d: d["scenarios"]["intersection_left"].update(start_m=20.0), "'start_m' must be more"),
    (lambda d: d["scenarios"].update(left_turn={"lane": "main", "reverse": False, "through": [0, 0],
                                                "before_m": 20.0, "after_m": 10.0}), "runs off the end"),
    (lambda d: d["scenarios"].update(u_turn=d["scenarios"]["straight"]), "other routes are training"),
    (lambda d: d["training_routes"]["stem_left"].update(path={}), "needs exactly one of"),
    (lambda d: d["buildings"].update(facades=[[300, 0, 0]]), "in 0-255"),
    (lambda d: d.update(aliases={"east_west": "nowhere"}), "alias 'east_west': names a training"),
    (lambda d: d.update(aliases={"straight": "stem_left"}), "alias 'straight': names a training"),
]


@pytest.mark.parametrize("edit,message", BROKEN)
def test_a_broken_town_file_fails_in_one_line(edit, message, tmp_path):
    path = tmp_path / "broken.json"
    path.write_text(json.dumps(_broken(edit)))
    with pytest.raises(ConfigError, match=message) as err:
        load_town(str(path))
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_duplicate_keys_and_unknown_names_are_refused(tmp_path):
    path = tmp_path / "dup.json"
    path.write_text('{"format": 1, "roads": {"a": 1, "a": 2}}')
    with pytest.raises(ConfigError, match="duplicate key 'a'"):
        load_town(str(path))
    with pytest.raises(ConfigError, match="valid towns: carla_town01, town01, town02, town_a, town_b"):
        load_town("town_c")


def record():
    world = World()
    try:
        out = {name: {"geometry": _json(fingerprint(load_town(name))),
                      "frames": start_frames(world, name)} for name in TOWNS}
    finally:
        world.close()
    FINGERPRINTS.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {FINGERPRINTS}")


if __name__ == "__main__" and sys.argv[1:] == ["--record"]:
    record()
