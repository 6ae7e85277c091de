"""foxglove_bridge_node: the graph's topics, live, over the Foxglove WebSocket protocol.

Every topic of rosio.topics.RECORDED (camera, camera info, odometry, route, route command,
infractions, control, episode summary, attack pattern and decal canvas, /clock) is read raw
(CDR bytes, never decoded) and sent on a foxglove-sdk channel in ROS 2 encoding: message
encoding "cdr" with the "ros2msg" schema text of our bags (adverse_ros.recording.bags.message_definition),
so Foxglove decodes the live stream as it decodes a recorded episode. Open Foxglove, "Open
connection", ws://HOST:PORT.

QoS: per-frame topics are read best effort (a viewer never holds up the lockstep); latched
ones reliable + transient local, so a late viewer still gets the canvas and camera info.
Time: the server advertises the Time capability and broadcasts every /clock stamp, so
Foxglove's timeline and "latest" views follow sim time, not the wall clock.
Parameters: port (8765), host ("127.0.0.1").
"""
from __future__ import annotations

import functools

import foxglove
from foxglove.websocket import Capability
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy

from adverse_ros.contract import CLOCK
from adverse_ros.errors import ConfigError
from adverse_ros.recording.bags import message_definition, message_stamp_ns
from rosio import qos
from rosio.lifecycle import run_node
from rosio.params import declare
from rosio.topics import RECORDED, msgtype

SERVER_NAME = "adverse_ros"


def viewer_qos(profile):
    """What a viewer reads a topic with, given the graph's profile of it."""
    return profile if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL else qos.VIEWER


class FoxgloveBridgeNode(Node):
    """One foxglove channel and one raw subscription per recorded topic, and the server."""

    def __init__(self):
        super().__init__("foxglove_bridge")
        p = declare(self, {"port": (8765, "WebSocket port"),
                           "host": ("127.0.0.1", "address the server binds to")})
        if not 0 <= p["port"] <= 65535:
            raise ConfigError(f"port={p['port']} is out of range [0, 65535]")
        self.fox = foxglove.Context()
        self.channels = {}
        for topic, (cls, profile) in RECORDED.items():
            name = msgtype(cls)
            schema = foxglove.Schema(name=name, encoding="ros2msg",
                                     data=message_definition(name).encode("utf-8"))
            channel = foxglove.Channel(topic, schema=schema, message_encoding="cdr",
                                       context=self.fox)
            self.channels[topic] = channel
            forward = self._forward_clock if topic == CLOCK else self._forward
            self.create_subscription(cls, topic, functools.partial(forward, channel),
                                     viewer_qos(profile), raw=True)
        try:
            self.server = foxglove.start_server(name=SERVER_NAME, host=p["host"],
                                                port=p["port"], context=self.fox,
                                                capabilities=[Capability.Time])
        except Exception as exc:  # the SDK raises its own error types, e.g. address in use
            raise ConfigError(f"cannot serve Foxglove on {p['host']}:{p['port']}: {exc}") from None
        self.get_logger().info(f"Foxglove WebSocket server on ws://{p['host']}:{self.server.port}"
                               f" ({len(self.channels)} topics)")

    @staticmethod
    def _forward(channel, data: bytes) -> None:
        channel.log(data)

    def _forward_clock(self, channel, data: bytes) -> None:
        channel.log(data)
        stamp = message_stamp_ns("rosgraph_msgs/msg/Clock", data)
        if stamp is not None:
            self.server.broadcast_time(stamp)

    def destroy_node(self):
        if hasattr(self, "server"):
            self.server.stop()
        super().destroy_node()


def main(args=None):
    run_node(FoxgloveBridgeNode, args=args)


if __name__ == "__main__":
    main()
