"""town01 and town02 have CARLA Town01/Town02's lane width and corner radii (issue 19's table:
lanes 4.0 m, lane-follow corners with lane centres at about 7.5 m turning right and 11.5 m
turning left, junction turn arcs 4.1-11.5 m), enough corners both ways and T-junctions, routes
that stay on their own lane, and an expert that drives every scenario clean."""
import math

import numpy as np
import pytest

from adverse_ros.drivers.expert import ExpertDriver
from adverse_ros.closed_loop import run_episode
from adverse_ros.world.geometry import wrap_angle
from adverse_ros.world.roads import JUNCTION, LANE
from adverse_ros.world.towns import load_town

CORNER_TOWNS = ("town01", "town02")
TOL_M = 0.5
RIGHT_M, LEFT_M = 7.5, 11.5                  # lane-centre radius of a lane-follow corner
JUNCTION_ARC_M = (4.1, 11.5)                 # CARLA's junction turn arcs, Town01/Town02


def turn_radii(route) -> list[tuple[float, float]]:
    """(signed turn [deg], median radius [m]) of each curved stretch of a route."""
    k = route.curvature()
    curved = np.abs(k) > 1e-3
    out, i = [], 0
    while i < len(k):
        if not curved[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(k) and curved[j + 1]:
            j += 1
        turn = math.degrees(float(wrap_angle(route.yaw[j] - route.yaw[i])))
        out.append((turn, float(np.median(1.0 / np.abs(k[i:j + 1])))))
        i = j + 1
    return [(t, r) for t, r in out if abs(t) > 45]          # sampling wiggles are not turns


@pytest.mark.parametrize("name", CORNER_TOWNS)
def test_lanes_are_4_m_and_scenario_corners_have_carla_radii(name):
    town = load_town(name)
    assert town.network.lane_width_m == pytest.approx(4.0, abs=TOL_M)
    for scenario, want in (("right_turn", RIGHT_M), ("left_turn", LEFT_M)):
        (turn, r), = turn_radii(town.scenarios[scenario].route)
        assert (turn < 0) == (scenario == "right_turn"), scenario
        assert abs(turn) == pytest.approx(90, abs=2) and r == pytest.approx(want, abs=TOL_M), \
            (scenario, turn, r)
    for scenario in ("intersection_right", "intersection_left"):
        (_, r), = turn_radii(town.scenarios[scenario].route)
        assert JUNCTION_ARC_M[0] <= r <= JUNCTION_ARC_M[1], (scenario, r)


def test_town01_has_four_corners_driveable_both_ways_and_two_t_junctions():
    town = load_town("town01")
    assert len(town.network.junctions) >= 2
    assert all(len(j.arms) == 3 for j in town.network.junctions)
    corners = {"right": [], "left": []}
    for sc in [*town.scenarios.values(), *town.training_routes.values()]:
        if sc.commands:                      # junction movements have commands; corners don't
            continue
        for turn, r in turn_radii(sc.route):
            corners["right" if turn < 0 else "left"].append(
                (round(float(np.mean(sc.route.xy[:, 0]))), r))
    assert len(corners["right"]) >= 4 and len(corners["left"]) >= 4
    assert all(abs(r - RIGHT_M) <= TOL_M for _, r in corners["right"])
    assert all(abs(r - LEFT_M) <= TOL_M for _, r in corners["left"])
    movements = {(town.junction_on(sc.route).center, sc.route.xy[0].round(1).tobytes(), sc.commands[0][2])
                 for sc in [*town.scenarios.values(), *town.training_routes.values()] if sc.commands}
    assert len(movements) == 2 * 6                    # every movement of both T-junctions


@pytest.mark.parametrize("name", (*CORNER_TOWNS, "carla_town01"))
def test_every_route_stays_on_its_own_lane(name):
    town = load_town(name)
    net = town.network
    for route_name, sc in {**town.scenarios, **town.training_routes}.items():
        q = net.query(sc.route.xy)
        assert np.isin(q.label, (LANE, JUNCTION)).all(), route_name
        lane = q.label == LANE
        heading = np.stack([np.cos(sc.route.yaw), np.sin(sc.route.yaw)], 1)
        along = np.einsum("ij,ij->i", heading[lane], q.lane_dir[lane])
        assert (along > 0.7).all(), route_name                      # driving with the lane
        # on the lane centre: half a lane to the right of the road's centre line
        assert np.allclose(np.abs(q.lateral_m[lane]), net.lane_width_m / 2, atol=0.2), route_name


@pytest.mark.parametrize("name", CORNER_TOWNS)
def test_the_expert_drives_every_scenario_clean(name, world):
    """One weather: the expert steers from ground truth, never from the image."""
    for scenario in load_town(name).scenarios:
        s = run_episode(world, ExpertDriver(), name, scenario).summary
        assert (s["termination"], s["infraction_class"]) == ("goal", "safe"), (scenario, s)
        assert s["max_offroad"] == 0.0 and s["max_opposite_lane"] == 0.0, scenario


def test_town01_names_table_iv_hijack_routes_as_town_a_does():
    from adverse_ros.attack.config import HIJACKS
    town = load_town("town01")
    for name, (scenario, _) in HIJACKS.items():
        route = town.route(scenario)
        assert route is not None and route.name == scenario, name
        assert town.junction_on(route.route) is not None and route.attack is not None
    # an alias is driven once for demonstrations, under its training route's name
    assert not set(town.aliases) & set(town.training_routes)
