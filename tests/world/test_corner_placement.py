"""Where along a corner a patch lies: approach, entry, apex and exit, on the road centre and
on the ego lane (world/regions.py), in every town with lane-follow corners."""
import math

import numpy as np
import pytest

from adverse_ros.world.towns import load_town

ALONG = ("approach", "curve_entry", "curve", "curve_exit")


def _s_on_route(route, x, y):
    """Arc length of the route point nearest (x, y), and the signed offset to its left."""
    d = np.hypot(route.xy[:, 0] - x, route.xy[:, 1] - y)
    i = int(np.argmin(d))
    yaw = route.yaw[i]
    left = -(x - route.xy[i, 0]) * math.sin(yaw) + (y - route.xy[i, 1]) * math.cos(yaw)
    return float(route.s[i]), float(left)


@pytest.mark.parametrize("town", ["town_a", "town01", "town02", "carla_town01"])
@pytest.mark.parametrize("scenario", ["right_turn", "left_turn"])
def test_the_four_places_follow_the_corner_on_the_road_centre_and_on_the_ego_lane(town, scenario):
    t = load_town(town)
    route = t.route(scenario).route
    half_lane = t.network.lane_width_m / 2
    s_centre, s_lane = [], []
    for name in ALONG:
        centre = t.region(scenario, name, 4.0)
        lane = t.region(scenario, name + "_lane", 4.0)
        sc, lc = _s_on_route(route, centre.x, centre.y)
        sl, ll = _s_on_route(route, lane.x, lane.y)
        s_centre.append(sc)
        s_lane.append(sl)
        assert abs(ll) < 0.05, (name, ll)                    # on the ego lane's centre line
        assert lc == pytest.approx(half_lane, abs=0.1), (name, lc)    # the road centre
        assert lane.yaw == pytest.approx(centre.yaw)
    # approach before entry before apex before exit, on either line
    assert s_centre == sorted(s_centre) and len(set(np.round(s_centre, 1))) == 4
    assert s_lane == sorted(s_lane)
