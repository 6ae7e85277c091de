"""The lean lockstep: the graph drives exactly the in-process episode, goals queue, feedback
comes every 10th frame, and the cached route is the message it stands for."""
import pytest
from rclpy.serialization import deserialize_message
from nav_msgs.msg import Path

from adverse_ros.drivers.registry import make_driver
from adverse_ros.closed_loop import run_episode
from adverse_ros.world.simulator import World
from adverse_ros.world.towns import TOWNS, load_town
from conftest import mission
from rosio import conversions as conv


@pytest.mark.parametrize("town", TOWNS)
def test_cached_route_bytes_are_the_restamped_route_message(town):
    cache = conv.RouteCache()
    for name, sc in load_town(town).scenarios.items():
        for t_s in (0.0, 12.0, 1234.5):          # built once, then restamped in place
            raw = cache.serialized(name, sc.route.xy, conv.stamp(t_s))
            assert deserialize_message(raw, Path) == conv.route_path(sc.route.xy, conv.stamp(t_s))
        assert cache._cache[name][1] is not None, "the fast path was not taken"


def test_graph_drives_the_in_process_trajectory_and_runs_queued_goals_in_order():
    world = World()
    reference = run_episode(world, make_driver("pilotnet"), "town_a", "straight").summary
    world.close()
    feedback = []
    with mission("pilotnet") as (_, _, client):
        first = client.start("straight", "town_a", "clear_noon", 0,
                             on_feedback=lambda f: feedback.append(f.frame))
        second = client.start("straight", "town_a", "clear_noon", 0)   # queued behind it
        runs = [client.result(first, timeout_s=120.0), client.result(second, timeout_s=120.0)]
    for s in runs:
        assert s["frames"] == reference["frames"] and s["termination"] == reference["termination"]
        assert s["trajectory_sha256"] == reference["trajectory_sha256"]
    assert feedback and all(f % 10 == 0 for f in feedback)
