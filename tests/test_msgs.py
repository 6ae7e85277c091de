"""adverse_msgs: the generated interface types, their CDR round trip, and a live rclpy graph.

Needs `make install` (it builds msgs_py/ into the venv). The live tests run on a private
ROS domain restricted to localhost, so parallel runs on one machine don't see each other.
"""

import os
import sys
import time

import pytest
import rclpy
from rclpy.serialization import deserialize_message, serialize_message

from adverse_msgs.action import RunEpisode
from adverse_msgs.msg import (
    AttackPattern,
    EpisodeSummary,
    Infractions,
    LineSegment,
    RouteCommand,
    VehicleControl,
)
from adverse_msgs.srv import ApplyPattern, SetDecal
from builtin_interfaces.msg import Time
from sensor_msgs.msg import Image
from std_msgs.msg import Header

WAIT_S = 10.0


def _header(frame_id="ego/camera", sec=12, nanosec=500_000_000):
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id)


def _line(i=0):
    # Values exactly representable in float32, so the comparison after the round trip is exact.
    return LineSegment(
        center_x_px=100.5 + i,
        center_y_px=40.25,
        rotation_deg=37.5,
        length_px=180.0,
        width_px=6.5,
        color=12 + i,
        opacity=0.75,
    )


def _pattern():
    return AttackPattern(
        family="two_lines",
        parameters=[0.1, -2.5, 3.141592653589793, 1e-9],
        lines=[_line(0), _line(1)],
    )


def _summary():
    return EpisodeSummary(
        header=_header("map"),
        scenario="right_turn",
        town="town_a",
        weather="clear_noon",
        driver="cil",
        seed=4_000_000_001,
        frames=321,
        termination="collision",
        infraction_class="opposite_lane",
        max_opposite_lane=0.5,
        max_offroad=0.125,
        collision_intensity=1250.0,
        collision_with="vehicle.parked_1",
        attack_frames=42,
        trajectory_sha256="ab" * 32,
        wall_s=3.25,
    )


def _canvas():
    w = h = 200
    data = bytes((i * 7) % 256 for i in range(w * h * 4))
    return Image(header=_header("decal"), height=h, width=w, encoding="rgba8",
                 is_bigendian=0, step=w * 4, data=data)


def _messages():
    return [
        VehicleControl(header=_header(), throttle=0.75, steer=-0.25, brake=0.0,
                       hand_brake=True, reverse=False),
        RouteCommand(header=_header(), command=RouteCommand.RIGHT, distance_to_goal_m=87.5),
        Infractions(header=_header(), opposite_lane=0.5, offroad=0.0625,
                    collision_intensity=12.5, collision_with="wall",
                    attack_region_in_view=True),
        _line(3),
        _pattern(),
        AttackPattern(family="empty"),
        _summary(),
        SetDecal.Request(canvas=_canvas()),
        SetDecal.Response(success=True, message="applied"),
        ApplyPattern.Request(pattern=_pattern()),
        ApplyPattern.Response(success=False, message="family unknown"),
        RunEpisode.Goal(scenario="left_turn", town="town_b", weather="wet_sunset",
                        seed=7, command_override=RouteCommand.LEFT, max_frames=600),
        RunEpisode.Result(success=True, message="ok", summary=_summary()),
        RunEpisode.Feedback(frame=17, sim_time_s=1.7000000000000002),
    ]


def _assert_fields_equal(a, b):
    assert type(a) is type(b)
    for name in a.get_fields_and_field_types():
        va, vb = getattr(a, name), getattr(b, name)
        if hasattr(va, "get_fields_and_field_types"):
            _assert_fields_equal(va, vb)
        elif isinstance(va, list) and va and hasattr(va[0], "get_fields_and_field_types"):
            assert len(va) == len(vb), name
            for x, y in zip(va, vb):
                _assert_fields_equal(x, y)
        else:
            assert va == vb, name


@pytest.mark.parametrize("msg", _messages(), ids=lambda m: type(m).__qualname__)
def test_serialize_round_trip(msg):
    raw = serialize_message(msg)
    assert isinstance(raw, bytes) and len(raw) > 4
    back = deserialize_message(raw, type(msg))
    assert back == msg
    _assert_fields_equal(msg, back)


def test_route_command_constants():
    assert RouteCommand.REACH_GOAL == 0
    assert RouteCommand.LANE_FOLLOW == 2
    assert RouteCommand.LEFT == 3
    assert RouteCommand.RIGHT == 4
    assert RouteCommand.STRAIGHT == 5


def test_field_types_follow_the_contract():
    assert VehicleControl.get_fields_and_field_types() == {
        "header": "std_msgs/Header", "throttle": "float", "steer": "float", "brake": "float",
        "hand_brake": "boolean", "reverse": "boolean"}
    assert AttackPattern.get_fields_and_field_types() == {
        "family": "string", "geometry": "string", "parameters": "sequence<double>",
        "lines": "sequence<adverse_msgs/LineSegment>"}
    assert LineSegment.get_fields_and_field_types()["color"] == "uint8"
    assert SetDecal.Request.get_fields_and_field_types() == {"canvas": "sensor_msgs/Image"}
    assert RunEpisode.Result.get_fields_and_field_types()["summary"] == \
        "adverse_msgs/EpisodeSummary"
    assert RunEpisode.Goal.get_fields_and_field_types()["command_override"] == "uint8"


def test_float32_fields_are_float32():
    # float32 on the wire: a value that is not a float32 comes back rounded.
    back = deserialize_message(serialize_message(VehicleControl(steer=0.1)), VehicleControl)
    assert back.steer != 0.1 and abs(back.steer - 0.1) < 1e-7


def test_installed_share_and_ament_index(monkeypatch):
    """share/adverse_msgs and the ament index marker sit in the environment root, like std_msgs."""
    from ament_index_python.packages import get_package_share_directory

    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix)
    share = get_package_share_directory("adverse_msgs")
    assert share == os.path.join(sys.prefix, "share", "adverse_msgs")
    for rel in ("package.xml", "msg/VehicleControl.msg", "msg/RouteCommand.msg",
                "srv/SetDecal.srv", "srv/ApplyPattern.srv", "action/RunEpisode.action"):
        assert os.path.isfile(os.path.join(share, rel)), rel
    assert get_package_share_directory("std_msgs") == os.path.join(sys.prefix, "share", "std_msgs")


# --- live rclpy graph ---------------------------------------------------------------------

@pytest.fixture
def ros_context(monkeypatch):
    domain_id = 150 + os.getpid() % 50
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        yield context
    finally:
        context.try_shutdown()


def _spin_until(executor, future, timeout=WAIT_S):
    executor.spin_until_future_complete(future, timeout_sec=timeout)
    assert future.done(), f"no answer within {timeout} s"
    return future.result()


def test_set_decal_service(ros_context):
    from rclpy.executors import SingleThreadedExecutor

    received = []

    def handle(request, response):
        received.append((request.canvas.width, request.canvas.height, request.canvas.encoding,
                         len(request.canvas.data)))
        response.success = request.canvas.width > 0
        response.message = f"decal {request.canvas.width}x{request.canvas.height}"
        return response

    server = rclpy.create_node("world_test", context=ros_context)
    client_node = rclpy.create_node("attacker_test", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    try:
        server.create_service(SetDecal, "world/set_decal", handle)
        client = client_node.create_client(SetDecal, "world/set_decal")
        executor.add_node(server)
        executor.add_node(client_node)
        deadline = time.monotonic() + WAIT_S
        while not client.service_is_ready():
            assert time.monotonic() < deadline, "SetDecal service never became ready"
            executor.spin_once(timeout_sec=0.1)

        response = _spin_until(executor, client.call_async(SetDecal.Request(canvas=_canvas())))
        assert response.success is True
        assert response.message == "decal 200x200"
        assert received == [(200, 200, "rgba8", 200 * 200 * 4)]

        response = _spin_until(executor, client.call_async(SetDecal.Request()))  # width 0: clear
        assert response.success is False
        assert response.message == "decal 0x0"
    finally:
        executor.shutdown(timeout_sec=1.0)
        client_node.destroy_node()
        server.destroy_node()


def test_topic_and_action(ros_context):
    from rclpy.action import ActionClient, ActionServer
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    node = rclpy.create_node("episode_test", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    got = []
    feedback = []

    def execute(goal_handle):
        goal = goal_handle.request
        for frame in range(3):
            goal_handle.publish_feedback(RunEpisode.Feedback(frame=frame, sim_time_s=0.05 * frame))
        goal_handle.succeed()
        return RunEpisode.Result(success=True, message=f"{goal.scenario}@{goal.town}",
                                 summary=EpisodeSummary(scenario=goal.scenario, seed=goal.seed,
                                                        frames=3, termination="goal"))

    try:
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        pub = node.create_publisher(VehicleControl, "ego/control", qos)
        node.create_subscription(VehicleControl, "ego/control", got.append, qos)
        ActionServer(node, RunEpisode, "world/run_episode", execute)
        client = ActionClient(node, RunEpisode, "world/run_episode")
        executor.add_node(node)

        deadline = time.monotonic() + WAIT_S
        while not got:
            assert time.monotonic() < deadline, "VehicleControl never arrived"
            pub.publish(VehicleControl(header=_header(), throttle=0.5, steer=0.25))
            executor.spin_once(timeout_sec=0.1)
        assert got[0].throttle == 0.5 and got[0].steer == 0.25

        deadline = time.monotonic() + WAIT_S
        while not client.server_is_ready():
            assert time.monotonic() < deadline, "RunEpisode server never became ready"
            executor.spin_once(timeout_sec=0.1)
        goal_handle = _spin_until(executor, client.send_goal_async(
            RunEpisode.Goal(scenario="right_turn", town="town_a", seed=9),
            feedback_callback=lambda fb: feedback.append(fb.feedback.frame)))
        assert goal_handle.accepted
        result = _spin_until(executor, goal_handle.get_result_async()).result
        assert result.success and result.message == "right_turn@town_a"
        assert result.summary.seed == 9 and result.summary.termination == "goal"
        assert set(feedback) <= {0, 1, 2}  # feedback is best effort next to the result
        client.destroy()
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
