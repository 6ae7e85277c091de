"""The in-process world: determinism, termination, decal, attack-in-view, errors."""
import numpy as np
import pytest

from adverse_ros.contract import Control
from adverse_ros.drivers.expert import ExpertDriver
from adverse_ros.closed_loop import run_episode
from adverse_ros.errors import ConfigError
from adverse_ros.patterns.families import load_pattern
from adverse_ros.patterns.canvas import render


def test_same_inputs_same_trajectory_to_the_bit(world):
    a = run_episode(world, ExpertDriver(), "town_a", "intersection_left", "overcast_rain", seed=3)
    b = run_episode(world, ExpertDriver(), "town_a", "intersection_left", "overcast_rain", seed=3)
    assert a.summary["trajectory_sha256"] == b.summary["trajectory_sha256"]
    assert np.array_equal(a.frames[-1].image, b.frames[-1].image)


def test_expert_reaches_goal_safely(world):
    r = run_episode(world, ExpertDriver(), "town_b", "right_turn")
    assert r.summary["termination"] == "goal"
    assert r.summary["infraction_class"] == "safe"
    assert 60 <= r.summary["frames"] <= 120


def test_attack_region_comes_into_view_and_leaves(world):
    r = run_episode(world, ExpertDriver(), "town_a", "straight")
    seen = np.array([f.attack_in_view for f in r.frames])
    assert seen.any() and not seen[-1]
    first, last = np.flatnonzero(seen)[[0, -1]]
    assert seen[first:last + 1].all()          # one contiguous window F_l .. F_l+Delta


def test_full_steer_ends_offroad_or_in_a_collision(world):
    world.reset("town_a", "straight")
    frame = world.frames[-1]
    while not frame.done:
        frame = world.step(Control(steer=1.0, throttle=0.6))
    assert world.summary()["infraction_class"] in ("offroad", "collision")


def test_decal_changes_image_and_clearing_restores_it_bit_for_bit(world):
    world.reset("town_a", "straight")
    sc = world.scenario
    near = np.hypot(*(sc.route.xy - [sc.attack.x, sc.attack.y]).T).argmin()
    i = int(np.searchsorted(sc.route.s, sc.route.s[near] - 9.0))
    pose = (sc.route.xy[i, 0], sc.route.xy[i, 1], sc.route.yaw[i])
    shot = lambda: world.scene.render(world.camera, pose, world.weather)  # noqa: E731
    base = shot()
    world.set_decal(render(load_pattern("patterns/two_lines.json")))
    painted = shot()
    world.set_decal(None)
    assert (painted != base).any(axis=2).sum() > 50
    assert np.array_equal(shot(), base)


def test_bad_names_and_canvas_rejected(world):
    with pytest.raises(ConfigError, match="valid scenarios"):
        world.reset("town_a", "loop_the_loop")
    with pytest.raises(ConfigError, match="valid towns"):
        world.reset("town_z", "straight")
    with pytest.raises(ConfigError, match="200x200x4"):
        world.set_decal(np.zeros((10, 10, 4), np.uint8))


def test_a_later_start_begins_on_the_route_with_the_frame_limit_of_what_is_left(world):
    full = world.reset("town_a", "straight")
    sc = world.scenario
    later = world.reset("town_a", "straight", start_s=0.5 * sc.route.length)
    k = int(np.searchsorted(sc.route.s, 0.5 * sc.route.length))
    assert (later.state.x, later.state.y) == pytest.approx(tuple(sc.route.xy[k]))
    assert later.state.yaw == pytest.approx(sc.route.yaw[k])
    assert (full.state.x, full.state.y) == pytest.approx(tuple(sc.route.xy[0]))
    assert world.max_frames < sc.max_frames
    assert later.distance_to_goal_m < 0.6 * sc.route.length < full.distance_to_goal_m
    with pytest.raises(ConfigError, match="start_s=.* is not on route 'straight'"):
        world.reset("town_a", "straight", start_s=sc.route.length + 5.0)
