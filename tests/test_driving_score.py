"""CARLA leaderboard driving score: hand-made frame sequences and a real World episode."""
import numpy as np
import pytest

from adverse_ros.contract import Control
from adverse_ros.world.driving_score import collision_kind, driving_score
from adverse_ros.drivers.expert import ExpertDriver
from adverse_ros.closed_loop import run_episode
from adverse_ros.errors import ConfigError
from adverse_ros.world.metrics import Infractions

CLEAN = Infractions()
L = 100.0                                    # [m] route length of the hand-made episodes


def ramp(n=101):
    """Progress 0, 1, ..., n - 1 m: one metre a frame."""
    return list(np.arange(n, dtype=float))


def test_goal_reached_clean_scores_100():
    ds = driving_score(ramp(), L, [CLEAN] * 101, goal_reached=True)
    assert (ds.route_completion, ds.infraction_penalty, ds.driving_score) == (100.0, 1.0, 100.0)


def test_goal_counts_as_complete_within_its_tolerance():
    ds = driving_score(ramp(99), L, [CLEAN] * 99, goal_reached=True)     # 98 m of 100
    assert ds.driving_score == 100.0


def test_a_static_collision_halfway_scores_half_times_065():
    inf = [CLEAN] * 50 + [Infractions(collision_intensity=9e3, collision_with="pole_3")]
    ds = driving_score(ramp(51), L, inf)
    assert ds.route_completion == pytest.approx(50.0)
    assert ds.infraction_penalty == pytest.approx(0.65)
    assert ds.driving_score == pytest.approx(50.0 * 0.65)
    assert ds.collisions == {"static": 1}


def test_each_collision_kind_has_its_coefficient_and_a_contact_counts_once():
    hits = ["car_1", "car_1", "", "walker_2", "building_0"]
    inf = [CLEAN] * 5 + [Infractions(collision_with=h) for h in hits]
    ds = driving_score(ramp(10), L, inf)
    assert ds.collisions == {"vehicle": 1, "pedestrian": 1, "static": 1}
    assert ds.infraction_penalty == pytest.approx(0.60 * 0.50 * 0.65)
    assert [collision_kind(n) for n in ("pole_7", "vehicle_0", "pedestrian_x")] == \
        ["static", "vehicle", "pedestrian"]


@pytest.mark.parametrize("kind", [{"offroad": 0.5}, {"opposite_lane": 0.3}])
def test_off_lane_for_a_fifth_of_the_route_multiplies_by_08(kind):
    inf = [CLEAN] * 101
    inf[41:61] = [Infractions(**kind)] * 20          # the 20 m from 40 m to 60 m
    ds = driving_score(ramp(), L, inf, goal_reached=True)
    assert ds.outside_lanes == pytest.approx(0.2)
    assert ds.driving_score == pytest.approx(80.0)


def test_below_the_class_threshold_is_still_in_the_lane():
    inf = [Infractions(offroad=0.1, opposite_lane=0.1)] * 101
    assert driving_score(ramp(), L, inf, goal_reached=True).driving_score == 100.0


def test_reversing_off_lane_is_not_counted_twice():
    progress = [0, 10, 20, 10, 20, 30]              # back 10 m and forward again, off lane
    inf = [CLEAN, CLEAN, CLEAN] + [Infractions(offroad=1.0)] * 3
    ds = driving_score(progress, L, inf)
    assert ds.outside_lanes == pytest.approx(0.1)   # only the 20 -> 30 m that was new
    assert ds.route_completion == pytest.approx(30.0)


def test_a_route_deviation_freezes_completion_and_ends_the_scoring():
    inf = [CLEAN] * 61
    inf[50] = Infractions(collision_with="pole_1")       # after the deviation: ignored
    ds = driving_score(ramp(61), L, inf, goal_reached=True, deviation_frame=30)
    assert ds.route_completion == pytest.approx(30.0)
    assert ds.infraction_penalty == 1.0 and ds.driving_score == pytest.approx(30.0)


def test_mismatched_inputs_are_refused():
    with pytest.raises(ConfigError, match="one infractions entry per frame"):
        driving_score([0.0, 1.0], L, [CLEAN])
    with pytest.raises(ConfigError, match="route_length_m"):
        driving_score([], 0.0, [])


SCORE_KEYS = ("route_completion", "infraction_penalty", "driving_score")


def test_a_clean_expert_episode_scores_100_in_the_summary_the_message_and_drive_json(world):
    from cli.drive import JSON_KEYS
    from rosio.conversions import SUMMARY_FIELDS, stamp, summary_dict, summary_msg

    s = run_episode(world, ExpertDriver(), "town_b", "right_turn").summary
    assert s["termination"] == "goal"
    assert (s["route_completion"], s["infraction_penalty"]) == (100.0, 1.0)
    assert s["driving_score"] == 100.0
    back = summary_dict(summary_msg({**s, "driver": "expert"}, stamp(0.0)))
    assert {k: back[k] for k in SCORE_KEYS} == {k: s[k] for k in SCORE_KEYS}
    assert set(SCORE_KEYS) <= set(JSON_KEYS) <= set(SUMMARY_FIELDS)   # drive --json has them


def test_a_crash_scores_below_its_completion(world):
    world.reset("town_a", "straight")
    frame = world.frames[-1]
    while not frame.done:
        frame = world.step(Control(steer=1.0, throttle=0.6))
    s = world.summary()
    assert 0.0 <= s["route_completion"] < 100.0
    assert s["infraction_penalty"] < 1.0                  # off the lanes, or a collision
    assert s["driving_score"] == pytest.approx(s["route_completion"] * s["infraction_penalty"])
