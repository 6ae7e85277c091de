"""driver_node: wraps any driver class (expert, CIL, PilotNet, package.module:Class).

Subscribes /ego/camera/image_raw (reliable, depth 1), /ego/odom, /ego/route_command and the
latched /ego/route; publishes /ego/control (reliable, depth 1) stamped with the image stamp.
It answers a frame once it holds that frame's image, odometry and route command, and resets
the driver when the stamps jump by more than NEW_EPISODE_GAP_S (a new episode).
Parameters: driver (spec), use_sim_time.
"""
from __future__ import annotations

from rclpy.node import Node
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import Image

from adverse_msgs.msg import RouteCommand, VehicleControl
from adverse_ros.drivers.base import Observation
from adverse_ros.drivers.registry import make_driver
from nodes import conversions as cv
from nodes import qos
from nodes.lifecycle import run_node
from nodes.params import declare

NEW_EPISODE_GAP_S = 0.5


class DriverNode(Node):
    def __init__(self):
        super().__init__("driver")
        p = declare(self, {"driver": ("expert", "driver spec: expert, cil, pilotnet or module:Class")})
        self.driver = make_driver(p["driver"])
        self.route, self.route_stamp_ns = None, None
        self.last_stamp_ns = self.episode_start_ns = None
        self.pending: dict[int, dict] = {}        # stamp [ns] -> parts of that frame
        self.waiting: dict | None = None          # a frame that came before the route
        self.pub = self.create_publisher(VehicleControl, qos.CONTROL, qos.STATE)
        # The route first: rclpy runs ready callbacks in subscription order.
        self.create_subscription(Path, qos.ROUTE, self._on_route, qos.LATCHED)
        self.create_subscription(Image, qos.IMAGE, lambda m: self._part(m, "image"), qos.LOCKSTEP)
        self.create_subscription(Odometry, qos.ODOM, lambda m: self._part(m, "odom"), qos.STATE)
        self.create_subscription(RouteCommand, qos.ROUTE_COMMAND, lambda m: self._part(m, "command"),
                                 qos.STATE)
        self.get_logger().info(f"driver ready: {self.driver.name}")

    def _on_route(self, msg: Path):
        self.route, self.route_stamp_ns = cv.path_array(msg), cv.stamp_ns(msg.header.stamp)
        if self.waiting is not None:
            parts, self.waiting = self.waiting, None
            self._act(parts)

    def _part(self, msg, key: str):
        t = cv.stamp_ns(msg.header.stamp)
        parts = self.pending.setdefault(t, {})
        parts[key] = msg
        if len(parts) == 3:
            del self.pending[t]
            for old in [k for k in self.pending if k < t]:   # frames that will never complete
                del self.pending[old]
            self._act(parts)

    def _act(self, parts: dict):
        t = cv.stamp_ns(parts["image"].header.stamp)
        if self.last_stamp_ns is None or not 0 < t - self.last_stamp_ns <= NEW_EPISODE_GAP_S * 1e9:
            self.episode_start_ns = t
            reset = getattr(self.driver, "reset", None)
            if reset:
                reset()
        self.last_stamp_ns = t
        ground_truth = getattr(self.driver, "uses_ground_truth", False)
        if ground_truth and self.route_stamp_ns != self.episode_start_ns:
            self.waiting = parts               # the world stamps the route with frame 0's stamp
            return
        x, y, yaw, speed = cv.odom_pose(parts["odom"])
        obs = Observation(cv.image_array(parts["image"]), speed, parts["command"].command,
                          cv.stamp_ns(parts["image"].header.stamp) * 1e-9, (x, y, yaw),
                          self.route if ground_truth else None)
        self.pub.publish(cv.control_msg(self.driver.act(obs), parts["image"].header.stamp))


def main(args=None):
    run_node(DriverNode, args=args)


if __name__ == "__main__":
    main()
