"""driver_node: wraps any driver class (expert, CIL, PilotNet, package.module:Class).

Subscribes /ego/camera/image_raw (reliable, depth 1), /ego/odom, /ego/route_command and the
latched /ego/route; publishes /ego/control (reliable, depth 1) stamped with the image stamp.
It answers a frame once it holds that frame's image, odometry and route command, and resets
the driver when the stamps jump to a new episode (adverse_ros.contract.is_new_episode). Only
a ground-truth driver (the expert) subscribes to the route, and waits for each episode's.
Parameters: driver (spec), hop_log. It needs no sim time (/clock): stamps come
with the frames.
"""
from __future__ import annotations

from rclpy.node import Node
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import Image

from adverse_msgs.msg import RouteCommand, VehicleControl
from adverse_ros import contract as ct
from adverse_ros.drivers.feed import DriverFeed
from adverse_ros.drivers.registry import make_driver
from rosio import conversions as conv
from rosio import qos
from rosio.hops import HopLog
from rosio.lifecycle import run_node
from rosio.params import declare


class DriverNode(Node):
    def __init__(self):
        super().__init__("driver")
        p = declare(self, {"driver": ("expert", "driver spec: expert, cil, pilotnet or module:Class"),
                           "hop_log": ("", "file for per-hop monotonic stamps (bench/episode.py); "
                                           "empty = off")})
        self.hop = HopLog.maybe(p["hop_log"])
        self.driver = make_driver(p["driver"])
        self.feed = DriverFeed(self.driver)
        self.route, self.route_stamp_ns = None, None
        self.pending: dict[int, dict] = {}        # stamp [ns] -> parts of that frame
        self.waiting: dict | None = None          # a frame that came before the route
        self.pub = self.create_publisher(VehicleControl, ct.CONTROL, qos.STATE,
                                         event_callbacks=qos.QUIET_PUB)
        if self.feed.ground_truth:
            # The route first: rclpy runs ready callbacks in subscription order. Only a
            # ground-truth driver reads it (parsing ~600 poses costs ~30 ms an episode).
            self.create_subscription(Path, ct.ROUTE, self._on_route, qos.LATCHED)
        # The image last: the world sends frame 0 once it sees an image reader, and readers are
        # announced in creation order, so odometry and command (volatile) are matched by then.
        # Image first lost frame 0's odometry under load: a frame_0 driver_timeout.
        for cls, topic, key, profile in ((Odometry, ct.ODOM, "odom", qos.STATE),
                                         (RouteCommand, ct.ROUTE_COMMAND, "command", qos.STATE),
                                         (Image, ct.IMAGE, "image", qos.LOCKSTEP)):
            self.create_subscription(cls, topic, lambda m, k=key: self._part(m, k), profile,
                                     event_callbacks=qos.QUIET_SUB)
        self.get_logger().info(f"driver ready: {self.driver.name}")

    def _on_route(self, msg: Path):
        self.route, self.route_stamp_ns = conv.path_array(msg), conv.stamp_ns(msg.header.stamp)
        if self.waiting is not None:
            parts, self.waiting = self.waiting, None
            self._act(parts)

    def _part(self, msg, key: str):
        t = conv.stamp_ns(msg.header.stamp)
        if self.hop and key == "image":
            self.hop("image", t)
        parts = self.pending.setdefault(t, {})
        parts[key] = msg
        if len(parts) == 3:
            del self.pending[t]
            for old in [k for k in self.pending if k < t]:   # frames that will never complete
                del self.pending[old]
            self._act(parts)

    def _act(self, parts: dict):
        stamp = parts["image"].header.stamp
        t = conv.stamp_ns(stamp)
        self.feed.start_frame(t)
        if self.feed.ground_truth and self.route_stamp_ns != self.feed.episode_start_ns:
            self.waiting = parts               # the world stamps the route with frame 0's stamp
            return
        if self.hop:
            self.hop("act", t)
        x, y, yaw, speed = conv.odom_pose(parts["odom"])
        control = self.feed.act(conv.image_array(parts["image"]), speed,
                                parts["command"].command, t, (x, y, yaw), self.route)
        if self.hop:
            self.hop("acted", t)
        self.pub.publish(conv.control_msg(control, stamp))


def main(args=None):
    run_node(DriverNode, args=args)


if __name__ == "__main__":
    main()
