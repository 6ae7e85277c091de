"""OpenDRIVE towns: the parser against closed forms on small hand-written maps (line, arc,
spiral, lane width polynomials, a T-junction's connecting roads), one-line errors for what
it cannot represent, CARLA's Town01 as carla_town01 (its counts, widths, corners and
junctions), and the expert driving its six scenarios clean."""
import math

import numpy as np
import pytest
from scipy.special import fresnel

from adverse_ros.contract import LEFT, RIGHT, STRAIGHT, Observation
from adverse_ros.drivers.expert import ExpertDriver
from adverse_ros.errors import ConfigError
from adverse_ros.world import opendrive, opendrive_town
from adverse_ros.world.geometry import wrap_angle
from adverse_ros.world.junction import route_exit_arm
from adverse_ros.world.roads import JUNCTION, LANE
from adverse_ros.world.scenarios import SCENARIOS
from adverse_ros.world.towns import TOWN_DIR, TOWNS, load_town

TOWN01 = TOWN_DIR / "carla_town01.xodr"
LANES = """<lanes><laneSection s="0"><left>{left}</left><center><lane id="0" type="none">
<roadMark sOffset="0" type="broken" color="yellow" width="0.125"/></lane></center>
<right>{right}</right></laneSection></lanes>"""
SIDE = {"left": '<lane id="1" type="driving"><width sOffset="0" a="4.0"/></lane>'
                '<lane id="2" type="shoulder"><width sOffset="0" a="0.3"/></lane>'
                '<lane id="3" type="sidewalk"><width sOffset="0" a="4.0"/></lane>',
        "right": '<lane id="-1" type="driving"><width sOffset="0" a="4.0"/></lane>'
                 '<lane id="-2" type="shoulder"><width sOffset="0" a="0.3"/></lane>'
                 '<lane id="-3" type="sidewalk"><width sOffset="0" a="4.0"/></lane>'}


def road(rid, shape, x=0.0, y=0.0, hdg=0.0, length=10.0, lanes=None, junction="-1", link=""):
    return (f'<road id="{rid}" length="{length}" junction="{junction}"><link>{link}</link>'
            f'<planView><geometry s="0" x="{x}" y="{y}" hdg="{hdg}" length="{length}">{shape}'
            f'</geometry></planView>{lanes or LANES.format(**SIDE)}</road>')


def xodr(tmp_path, *roads, junctions="", name="map"):
    path = tmp_path / f"{name}.xodr"
    path.write_text('<?xml version="1.0"?><OpenDRIVE><header revMajor="1" revMinor="6"/>'
                    + "".join(roads) + junctions + "</OpenDRIVE>")
    return path


def end_of(r: opendrive.Road):
    xy, h = r.reference(np.array([r.length]))
    return xy[0], float(h[0])


# -- geometry against closed forms -----------------------------------------------------------
def test_line_and_arc_end_where_the_closed_forms_say(tmp_path):
    k, L, h0 = -1 / 8.2, 7.0, 0.3
    m = opendrive.read(xodr(tmp_path, road("1", "<line/>", 1.0, 2.0, h0, 12.0),
                            road("2", f'<arc curvature="{k}"/>', 1.0, 2.0, h0, L)))
    xy, h = end_of(m.roads["1"])
    assert np.allclose(xy, [1 + 12 * math.cos(h0), 2 + 12 * math.sin(h0)]) and h == pytest.approx(h0)
    xy, h = end_of(m.roads["2"])
    chord = 2 / abs(k) * math.sin(abs(k) * L / 2)              # along the mean heading
    assert np.allclose(xy, [1 + chord * math.cos(h0 + k * L / 2), 2 + chord * math.sin(h0 + k * L / 2)])
    assert h == pytest.approx(h0 + k * L)
    s = m.roads["2"].samples()
    assert np.allclose(np.diff(m.roads["2"].reference(s)[1]) / np.diff(s), k)


@pytest.mark.parametrize("k0,k1", [(0.0, 0.08), (0.0, -0.05), (0.02, -0.06)])
def test_a_spiral_ends_with_its_end_curvature_and_heading(tmp_path, k0, k1):
    L = 25.0
    m = opendrive.read(xodr(tmp_path, road("1", f'<spiral curvStart="{k0}" curvEnd="{k1}"/>',
                                           0.0, 0.0, 0.0, L)))
    r = m.roads["1"]
    s = r.samples()
    _, h = r.reference(s)
    assert h[-1] == pytest.approx((k0 + k1) / 2 * L, abs=1e-9)
    kappa = np.diff(h) / np.diff(s)
    assert kappa[-1] == pytest.approx(k1, abs=abs(k1 - k0) * 0.01)
    assert kappa[0] == pytest.approx(k0, abs=abs(k1 - k0) * 0.01)
    if k0 == 0.0:                                  # the clothoid in Fresnel integrals
        a = abs(k1) / L
        S, C = fresnel(L * math.sqrt(a / math.pi))
        want = math.sqrt(math.pi / a) * np.array([C, math.copysign(S, k1)])
        assert np.allclose(end_of(r)[0], want, atol=1e-4)


def test_lane_widths_follow_their_cubic_in_each_section(tmp_path):
    lanes = ('<lanes><laneOffset s="0" a="0.5"/>'
             '<laneSection s="0"><center><lane id="0" type="none"/></center><right>'
             '<lane id="-1" type="driving"><width sOffset="0" a="3.0" b="0.1" c="0.01" d="-0.001"/>'
             '<width sOffset="6" a="4.0"/></lane></right></laneSection>'
             '<laneSection s="10"><center><lane id="0" type="none"/></center><right>'
             '<lane id="-1" type="driving"><width sOffset="2" a="3.5" b="-0.05"/></lane>'
             '<lane id="-2" type="sidewalk"><width sOffset="0" a="2.0"/></lane></right>'
             '</laneSection></lanes>')
    r = opendrive.read(xodr(tmp_path, road("1", "<line/>", length=20.0, lanes=lanes))).roads["1"]
    s = np.array([0.0, 3.0, 7.0, 12.0, 15.0])
    w = np.array([3.0, 3.0 + 0.3 + 0.09 - 0.027, 4.0, 3.5, 3.5 - 0.05 * 3])
    assert np.allclose(r.border(-1, s), 0.5 - w)
    assert np.allclose(r.border(-2, s[3:]), 0.5 - w[3:] - 2.0)
    assert np.isnan(r.border(-2, s[:3])).all()            # no such lane before s = 10
    c = r.lane_centre(-1)
    assert c.xy[0] == pytest.approx([0.0, 0.5 - 1.5])


# -- a T-junction --------------------------------------------------------------------------
def t_junction(tmp_path):
    """Arms west (road 1, eastbound along it), east (2) and south (3), ending 10 m from the
    centre; connecting roads straight on (10), right (11) and left (12) turns, on their
    lane -1; corner sidewalks left out."""
    one = LANES.format(left="", right='<lane id="-1" type="driving"><width sOffset="0" a="4.0"/>'
                                      '<link><predecessor id="-1"/><successor id="-1"/></link></lane>')
    arm = '<predecessor elementType="junction" elementId="100"/>'
    roads = [
        road("1", "<line/>", -60.0, 0.0, 0.0, 50.0,
             link='<successor elementType="junction" elementId="100"/>'),
        road("2", "<line/>", 10.0, 0.0, 0.0, 50.0, link=arm),
        road("3", "<line/>", 0.0, -10.0, -math.pi / 2, 50.0, link=arm),
        road("10", "<line/>", -10.0, 0.0, 0.0, 20.0, one, "100",
             '<predecessor elementType="road" elementId="1" contactPoint="end"/>'
             '<successor elementType="road" elementId="2" contactPoint="start"/>'),
        road("11", '<arc curvature="-0.1"/>', -10.0, 0.0, 0.0, 5 * math.pi, one, "100",
             '<predecessor elementType="road" elementId="1" contactPoint="end"/>'
             '<successor elementType="road" elementId="3" contactPoint="start"/>'),
        road("12", '<arc curvature="0.1"/>', 10.0, 0.0, math.pi, 5 * math.pi,
             one.replace('<predecessor id="-1"/>', '<predecessor id="1"/>'), "100",
             '<predecessor elementType="road" elementId="2" contactPoint="start"/>'
             '<successor elementType="road" elementId="3" contactPoint="start"/>')]
    conn = "".join(f'<connection id="{i}" incomingRoad="{a}" connectingRoad="{c}" contactPoint="start">'
                   f'<laneLink from="{f}" to="-1"/></connection>'
                   for i, (a, c, f) in enumerate([("1", "10", -1), ("1", "11", -1), ("2", "12", 1)]))
    return xodr(tmp_path, *roads, junctions=f'<junction id="100">{conn}</junction>', name="tee")


def test_a_t_junction_maps_onto_the_town_model(tmp_path):
    m = opendrive.read(t_junction(tmp_path))
    town = opendrive_town.build(m)
    j = town.junctions["100"]
    assert np.allclose(j.center, (0.0, 0.0), atol=1e-9) and j.turn_start_m == pytest.approx(10.0)
    in_map = {a: round(d + math.degrees(j.yaw)) % 360 for a, d in j.arms}  # arms: junction frame
    assert in_map == {"east": 0, "west": 180, "south": 270} and len(j.fillets) == 2
    net = town.network
    assert (net.lane_width_m, net.curb_m, net.sidewalk_m) == pytest.approx((4.0, 0.3, 4.0))
    assert net.query(np.array([[0.0, 0.0], [0.0, -6.0], [0.0, 6.0]])).label.tolist() == \
        [JUNCTION, JUNCTION, 1]            # the box and the stem are road; past the box, walk
    for via, code, arm in ((("10", -1), STRAIGHT, "east"), (("11", -1), RIGHT, "south"),
                           (("12", -1), LEFT, "south")):
        route, commands, start = opendrive_town.lane_route(m, via, 20.0, 15.0, "t", 16.0, 1.0)
        (c0, c1, got), = commands
        assert got == code and start == pytest.approx(20.0, abs=0.2)
        assert c0 == pytest.approx(4.0, abs=0.2)          # 16 m before the junction
        assert route_exit_arm(j, route) == arm
        assert np.isin(net.query(route.xy).label, (LANE, JUNCTION)).all()
    with pytest.raises(ConfigError, match="before_m must be at most"):
        opendrive_town.lane_route(m, ("11", -1), 60.0, 5.0, "t", 16.0, 1.0)


def test_a_bare_map_loads_as_a_town_with_its_junction_scenarios(tmp_path):
    town = load_town(str(t_junction(tmp_path)))
    assert town.name == "tee"
    assert set(town.scenarios) == {"intersection_right", "intersection_left", "intersection_straight"}
    assert [c[2] for c in town.scenarios["intersection_left"].commands] == [LEFT]


BAD = [
    ('<paramPoly3 aU="0" bU="1" cU="0" dU="0" aV="0" bV="0" cV="0" dV="0"/>', None,
     "road 7: geometry <paramPoly3> is not supported"),
    ('<poly3 a="0" b="0" c="0" d="0"/>', None, "road 7: geometry <poly3> is not supported"),
    ("<line/>", LANES.format(left=SIDE["left"],
                             right='<lane id="-1" type="tram"><width sOffset="0" a="4"/></lane>'),
     "road 7: lane -1: lane type 'tram' is not supported"),
    ("<line/>", LANES.format(left=SIDE["left"], right=SIDE["right"].replace("sidewalk", "driving")),
     "road 7: the right side has lanes"),
]


@pytest.mark.parametrize("shape,lanes,message", BAD)
def test_what_the_town_model_cannot_draw_fails_in_one_line(tmp_path, shape, lanes, message):
    path = xodr(tmp_path, road("7", shape, lanes=lanes))
    with pytest.raises(ConfigError, match=message) as err:
        load_town(str(path))
    assert "\n" not in str(err.value) and str(path) in str(err.value)


# -- CARLA Town01 ----------------------------------------------------------------------------
def test_town01_has_carla_counts_widths_and_paint():
    m = opendrive.read(TOWN01)
    assert (len(m.roads), len(m.junctions)) == (122, 12)
    driving = [lane for r in m.roads.values() for sec in r.sections
               for lane in sec.lanes.values() if lane.type == "driving"]
    assert len(driving) == 123 and all(lane.width([0.0, 5.0]) == pytest.approx(4.0) for lane in driving)
    town = load_town("carla_town01")
    net = town.network
    assert "carla_town01" in TOWNS and town.map_file.endswith("carla_town01.xodr")
    assert (net.lane_width_m, net.curb_m, net.sidewalk_m) == pytest.approx((4.0, 0.3, 4.0))
    paint = net.markings
    assert (paint.centre, paint.centre_color, paint.edge) == ("broken", "yellow", "none")
    assert paint.centre_width_m == pytest.approx(0.125)
    assert len(net.junctions) == 12 and all(len(j.arms) == 3 for j in net.junctions)


@pytest.mark.parametrize("rid", ["11", "13", "14", "20"])
def test_town01_corners_are_two_arcs_of_about_45_deg(rid):
    r = opendrive.read(TOWN01).roads[rid]
    arcs = [g for g in r.geometries if g.kind == "arc"]
    assert len(arcs) == 2
    assert all(8.2 - 0.05 <= 1 / abs(g.k0) <= 11.6 + 0.05 for g in arcs)
    assert all(35 <= abs(math.degrees(g.k0 * g.length)) <= 55 for g in arcs)
    assert sum(math.degrees(g.k0 * g.length) for g in arcs) == pytest.approx(-90.0, abs=1.0)


def _turn(route):
    """(turn [deg], median lane-centre radius [m]) of the route's curved stretch."""
    k = route.curvature()
    curved = np.abs(k) > 0.02
    turn = math.degrees(float(np.sum(wrap_angle(np.diff(route.yaw))[curved[1:]])))
    return turn, float(np.median(1 / np.abs(k[curved])))


def test_carla_town01_scenarios_turn_as_the_papers():
    """The six scenarios, 60-120 frames each (that every route keeps to its own lane is
    tests/world/test_corner_towns.py's, for this town too)."""
    town = load_town("carla_town01")
    assert tuple(town.scenarios) == SCENARIOS
    for name, sc in {**town.scenarios, **town.training_routes}.items():
        assert 60 <= sc.max_frames <= 120, name
    (turn, r) = _turn(town.scenarios["right_turn"].route)
    assert turn == pytest.approx(-90, abs=2) and 6.0 <= r <= 8.0
    (turn, r) = _turn(town.scenarios["left_turn"].route)
    assert turn == pytest.approx(90, abs=2) and 10.0 <= r <= 12.0
    straight = town.scenarios["straight"].route
    assert abs(math.degrees(float(wrap_angle(straight.yaw[-1] - straight.yaw[0])))) < 1.0
    for name, code, arm in (("intersection_right", RIGHT, "south"), ("intersection_left", LEFT, "south"),
                            ("intersection_straight", STRAIGHT, "east")):
        sc = town.scenarios[name]
        j = town.junction_on(sc.route)
        assert [c[2] for c in sc.commands] == [code] and route_exit_arm(j, sc.route) == arm, name
        assert sc.attack is not None


def test_the_expert_drives_carla_town01_clean(world):
    """Clear noon; the other weathers were measured by hand (the expert never looks)."""
    for scenario in SCENARIOS:
        frame, driver = world.reset("carla_town01", scenario), ExpertDriver()
        while not frame.done:
            frame = world.step(driver.act(Observation(
                frame.image, frame.state.speed_mps, frame.command, frame.stamp_s,
                frame.state.pose, world.scenario.route.xy)))
        s = world.summary()
        assert (s["termination"], s["infraction_class"]) == ("goal", "safe"), (scenario, s)
        assert s["max_offroad"] == 0.0 and s["max_opposite_lane"] == 0.0, scenario
