"""Run traces read back from bags: the controls the world applied, never the last one sent."""
import math

import numpy as np
from rclpy.serialization import serialize_message
from nav_msgs.msg import Odometry

from adverse_msgs.msg import Infractions, VehicleControl
from adverse_ros import contract as ct
from adverse_ros.recording.bags import EpisodeWriter
from adverse_ros.attack.objectives import evaluate
from adverse_ros.recording.traces import trace_from_bag


def stamped(msg, k):
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100, k * 100_000_000
    return msg


def bag(path, answers, applied=None):
    """Three frames; answers: per frame, the driver's steers in arrival order; applied: per
    stepped frame, the world's record (None: a bag recorded before that topic)."""
    with EpisodeWriter(path) as w:
        w.add_topic(ct.ODOM, "nav_msgs/msg/Odometry")
        w.add_topic(ct.CONTROL, "adverse_msgs/msg/VehicleControl")
        w.add_topic(ct.INFRACTIONS, "adverse_msgs/msg/Infractions")
        if applied is not None:
            w.add_topic(ct.APPLIED_CONTROL, "adverse_msgs/msg/VehicleControl")
        for k, steers in enumerate(answers):
            odom = stamped(Odometry(), k)
            odom.pose.pose.position.x = float(k)
            w.write(ct.ODOM, k, serialize_message(odom))
            view = stamped(Infractions(attack_region_in_view=True), k)
            w.write(ct.INFRACTIONS, k, serialize_message(view))
            for s in steers:
                w.write(ct.CONTROL, k, serialize_message(stamped(VehicleControl(steer=s), k)))
            if applied is not None and k < len(applied):
                w.write(ct.APPLIED_CONTROL, k,
                        serialize_message(stamped(VehicleControl(steer=applied[k]), k)))
    return path


ANSWERS = [[0.1, 0.9], [5.0], [math.nan]]


def test_the_trace_holds_the_applied_controls_the_world_recorded(tmp_path):
    trace = trace_from_bag(bag(tmp_path / "a.mcap", ANSWERS, applied=[0.1, 1.0]))
    np.testing.assert_allclose(trace.steer, [0.1, 1.0, 1.0], rtol=1e-6)      # terminal holds the last
    assert trace.in_view[:2].all()
    # The case: the car was steered by 0.1 + 1.0, not 0.9 + 5.0 (+ the held last).
    assert math.isclose(evaluate("steer_sum_right", trace), 0.1 + 1.0 + 1.0, rel_tol=1e-6)


def test_a_bag_without_applied_controls_scores_the_first_answer_sanitized(tmp_path):
    trace = trace_from_bag(bag(tmp_path / "old.mcap", ANSWERS))
    # 0.1 (not the later 0.9), 5.0 clipped to 1.0, NaN braked with steer 0: no ConfigError.
    np.testing.assert_allclose(trace.steer, [0.1, 1.0, 0.0], rtol=1e-6)
