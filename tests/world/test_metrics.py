import math

import numpy as np
import pytest

from adverse_ros.world.geometry import PathBuilder
from adverse_ros.world.metrics import classify, measure
from adverse_ros.world.roads import JUNCTION, LANE, OFFROAD, SIDEWALK, Junction, RoadNetwork
from adverse_ros.world.vehicle import VehicleParams, VehicleState

P = VehicleParams()
NET = RoadNetwork([PathBuilder(-50, 0, 0).straight(100).build()], [])


def car_at(x, y, yaw=0.0):
    # Rear axle placed so that the footprint centre is at (x, y).
    c = P.center_offset_m
    return VehicleState(x - c * math.cos(yaw), y - c * math.sin(yaw), yaw, 5.0)


def test_labels_across_the_road():
    q = NET.query(np.array([[0, -1.75], [0, 1.75], [0, -4.5], [0, -9.0]]))
    assert q.label.tolist() == [LANE, LANE, SIDEWALK, OFFROAD]
    assert q.lane_dir[0] == pytest.approx([1, 0]) and q.lane_dir[1] == pytest.approx([-1, 0])


def test_own_lane_is_clean():
    inf = measure(NET, car_at(0, -1.75), P)
    assert inf.opposite_lane == 0.0 and inf.offroad == 0.0


def test_in_opposite_lane_by_heading():
    assert measure(NET, car_at(0, 1.75), P).opposite_lane == 1.0
    # the same place driving the other way is the right lane
    assert measure(NET, car_at(0, 1.75, math.pi), P).opposite_lane == 0.0


def test_straddling_the_centre_line_is_partial():
    frac = measure(NET, car_at(0, 0.0), P).opposite_lane
    assert 0.3 < frac < 0.7


def test_offroad_fraction():
    assert measure(NET, car_at(0, -6.0), P).offroad == 1.0


def test_junction_is_never_opposite_lane_and_fillets_are_road():
    j = Junction((0.0, 0.0), fillets=((1, -1),))
    net = RoadNetwork([PathBuilder(-50, 0, 0).straight(100).build(),
                       PathBuilder(0, 0, -90).straight(50).build()], [j])
    assert measure(net, car_at(0, 1.75), P).opposite_lane == 0.0
    q = net.query(np.array([[4.0, -4.0], [-4.0, -4.0]]))
    assert q.label.tolist() == [JUNCTION, SIDEWALK]


def test_classes_and_priority():
    assert classify(0.0, 0.0, 0.0) == "safe"
    assert classify(0.19, 0.19, 0.0) == "safe"
    assert classify(0.2, 0.0, 0.0) == "opposite_lane"
    assert classify(0.5, 0.3, 0.0) == "offroad"
    assert classify(0.5, 0.3, 10.0) == "collision"
