import math

import numpy as np
import pytest

from adverse_ros.world.geometry import PathBuilder, project, wrap_angle


def test_straight_then_left_arc_ends_where_expected():
    p = PathBuilder(0, 0, 0).straight(10).arc(5, 90).build()
    assert p.xy[-1] == pytest.approx([15.0, 5.0], abs=1e-6)
    assert p.yaw[-1] == pytest.approx(math.pi / 2, abs=1e-9)
    assert p.length == pytest.approx(10 + 5 * math.pi / 2, rel=1e-3)


def test_right_arc_turns_clockwise_and_curvature_sign():
    p = PathBuilder(0, 0, 90).arc(10, -90).build()
    assert p.xy[-1] == pytest.approx([10.0, 10.0], abs=1e-6)
    assert np.all(p.curvature()[5:] < 0)
    assert p.curvature()[20] == pytest.approx(-0.1, rel=1e-2)


def test_offset_is_parallel_and_on_the_left():
    p = PathBuilder(0, 0, 0).straight(5).build().offset(2.0)
    assert np.allclose(p.xy[:, 1], 2.0)


def test_transformed_rotates_about_origin():
    p = PathBuilder(1, 0, 0).straight(1).build().transformed(math.pi / 2, (0, 0))
    assert p.xy[0] == pytest.approx([0, 1], abs=1e-12)
    assert p.yaw[0] == pytest.approx(math.pi / 2)


def test_project_finds_nearest_sample():
    p = PathBuilder(0, 0, 0).straight(20).build()
    i, d = project(p, 7.33, 1.5)
    assert p.xy[i, 0] == pytest.approx(7.3, abs=0.051)
    assert d == pytest.approx(1.5, abs=0.01)


def test_wrap_angle_range():
    a = wrap_angle(np.array([3 * math.pi, -3 * math.pi, 0.5]))
    assert np.all(a >= -math.pi) and np.all(a < math.pi)
    assert a[2] == pytest.approx(0.5)
