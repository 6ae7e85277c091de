import math

import pytest

from adverse_ros.contract import Control
from adverse_ros.errors import ConfigError
from adverse_ros.world.vehicle import VehicleParams, VehicleState, footprint_points, step

P = VehicleParams()


def test_straight_constant_speed_without_drag():
    p = VehicleParams(drag_per_s=1e-9)
    s = step(VehicleState(0, 0, 0, 5.0), Control(), 1.0, p, substeps=100)
    assert s.x == pytest.approx(5.0, rel=1e-6) and s.y == pytest.approx(0.0)


def test_positive_steer_turns_right():
    s = step(VehicleState(0, 0, 0, 5.0), Control(steer=0.5), 0.5, P)
    assert s.yaw < 0 and s.y < 0


def test_turn_radius_matches_bicycle_geometry():
    """Golden value: yaw rate = v / L * tan(delta)."""
    p = VehicleParams(drag_per_s=1e-9)
    s = step(VehicleState(0, 0, 0, 4.0), Control(steer=-1.0), 0.1, p, substeps=1000)
    expected = 4.0 / p.wheelbase_m * math.tan(math.radians(p.max_steer_deg)) * 0.1
    assert s.yaw == pytest.approx(expected, rel=1e-3)


def test_throttle_accelerates_brake_stops_and_never_reverses():
    s = step(VehicleState(0, 0, 0, 0.0), Control(throttle=1.0), 1.0, P)
    assert 3.0 < s.speed_mps < 3.6
    s = step(s, Control(brake=1.0), 2.0, P)
    assert s.speed_mps == 0.0


def test_controls_are_clipped():
    a = step(VehicleState(0, 0, 0, 5.0), Control(steer=7.0), 0.5, P)
    b = step(VehicleState(0, 0, 0, 5.0), Control(steer=1.0), 0.5, P)
    assert a == b


def test_footprint_spans_the_car():
    pts = footprint_points(VehicleState(0, 0, 0, 0), P)
    assert pts[:, 0].min() == pytest.approx(-P.rear_overhang_m)
    assert pts[:, 0].max() == pytest.approx(P.length_m - P.rear_overhang_m)
    assert pts[:, 1].max() == pytest.approx(P.width_m / 2)


def test_bad_params_rejected():
    with pytest.raises(ConfigError, match="wheelbase_m"):
        VehicleParams(wheelbase_m=0)
