"""world_node: owns the pybullet world and runs episodes in lockstep with the driver.

Publishes (stamped with sim time t_k): /clock, /ego/odom, /ego/route_command,
/ego/infractions, then /ego/camera/image_raw (reliable, depth 1); latched
/ego/camera/camera_info and /ego/route (nav_msgs/Path); /ego/episode_summary at the end.
Subscribes /ego/control (VehicleControl; header.stamp must equal the image's stamp).
Serves the RunEpisode action and the SetDecal service (~/set_decal).
Parameters: town, width_px, height_px, driver_timeout_s, driver_name.
"""
from __future__ import annotations

import math
import threading
import time

import rclpy
from rclpy.action import ActionServer
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import CameraInfo, Image

from adverse_msgs.action import RunEpisode
from adverse_msgs.msg import EpisodeSummary, Infractions, RouteCommand, VehicleControl
from adverse_msgs.srv import SetDecal
from adverse_ros import contract as ct
from adverse_ros.errors import AdverseError
from adverse_ros.world.camera import CameraConfig
from adverse_ros.world.simulator import World, WorldConfig
from rosio import conversions as conv
from rosio import qos
from rosio.hops import HopLog
from rosio.lifecycle import run_node
from rosio.params import declare


class WorldNode(Node):
    def __init__(self):
        super().__init__("world")
        p = declare(self, {
            "town": ("town_a", "town loaded at start-up"),
            "width_px": (200, "camera image width [px]"),
            "height_px": (88, "camera image height [px]"),
            "driver_timeout_s": (5.0, "wall-clock wait for each control before driver_timeout"),
            "driver_name": ("unknown", "name reported in episode summaries"),
            "hop_log": ("", "file for per-hop monotonic stamps (bench/episode.py); empty = off"),
        })
        self.hop = HopLog.maybe(p["hop_log"])
        self.timeout_s, self.driver_name = p["driver_timeout_s"], p["driver_name"]
        self.world = World(WorldConfig(camera=CameraConfig(p["width_px"], p["height_px"])))
        self.world.load_town(p["town"])
        self.lock = threading.Lock()           # one world, one user at a time
        self.sim_time_s = 0.0                  # /clock keeps rising across episodes
        self.pub = {
            "clock": self.create_publisher(Clock, ct.CLOCK, qos.STATE),
            "odom": self.create_publisher(Odometry, ct.ODOM, qos.STATE),
            "command": self.create_publisher(RouteCommand, ct.ROUTE_COMMAND, qos.STATE),
            "infractions": self.create_publisher(Infractions, ct.INFRACTIONS, qos.STATE),
            "image": self.create_publisher(Image, ct.IMAGE, qos.STATE),
            "info": self.create_publisher(CameraInfo, ct.CAMERA_INFO, qos.LATCHED),
            "route": self.create_publisher(Path, ct.ROUTE, qos.LATCHED),
            "summary": self.create_publisher(EpisodeSummary, ct.SUMMARY, qos.STATE),
        }
        self._control: VehicleControl | None = None
        self._control_event = threading.Event()
        self._expected_ns = -1
        self.create_subscription(VehicleControl, ct.CONTROL, self._on_control, qos.LOCKSTEP,
                                 callback_group=ReentrantCallbackGroup())
        self.create_service(SetDecal, "~/set_decal", self._on_set_decal,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.action = ActionServer(self, RunEpisode, ct.RUN_EPISODE_ACTION, self._run_episode,
                                   callback_group=ReentrantCallbackGroup())
        self.get_logger().info(f"world ready: {p['town']}, camera {p['width_px']}x{p['height_px']}")

    def _on_control(self, msg: VehicleControl):
        if conv.stamp_ns(msg.header.stamp) == self._expected_ns:
            if self.hop:
                self.hop("control", self._expected_ns)
            self._control = msg
            self._control_event.set()

    def _on_set_decal(self, req, res):
        try:
            canvas = None if req.canvas.width == 0 else conv.image_array(req.canvas)
            with self.lock:
                self.world.set_decal(canvas)
            res.success, res.message = True, "cleared" if canvas is None else "applied"
        except (AdverseError, ValueError) as exc:
            res.success, res.message = False, str(exc)
        return res

    def _publish(self, frame, t):
        if self.hop:
            self.hop("publish", conv.stamp_ns(t))
        st = frame.state
        self.pub["clock"].publish(Clock(clock=t))
        self.pub["odom"].publish(conv.odometry(st, t))
        cmd = RouteCommand(command=frame.command, distance_to_goal_m=frame.distance_to_goal_m)
        cmd.header.stamp = t
        self.pub["command"].publish(cmd)
        self.pub["infractions"].publish(conv.infractions_msg(frame.infractions, frame.attack_in_view, t))
        self._expected_ns = conv.stamp_ns(t)
        self._control_event.clear()
        self.pub["image"].publish(conv.image_msg(frame.image, t))
        if self.hop:
            self.hop("published", self._expected_ns)

    def _wait_for_driver(self) -> str:
        """Frame 0 is only published once a driver is matched, so it can't be lost."""
        deadline = time.monotonic() + self.timeout_s
        while (self.pub["image"].get_subscription_count() == 0
               or self.count_publishers(ct.CONTROL) == 0):
            if time.monotonic() > deadline:
                self.world.abort("driver_timeout")
                return f"no driver subscribed to {ct.IMAGE} within {self.timeout_s} s"
            time.sleep(0.02)
        return ""

    def _run_episode(self, goal_handle):
        g = goal_handle.request
        result = RunEpisode.Result()
        with self.lock:
            try:
                frame = self.world.reset(g.town, g.scenario, g.weather or "clear_noon", g.seed,
                                         g.command_override, g.max_frames)
            except AdverseError as exc:
                goal_handle.abort()
                result.success, result.message = False, str(exc)
                return result
            message = self._wait_for_driver()
            t0 = self.sim_time_s
            start = conv.stamp(t0)
            self.pub["info"].publish(conv.camera_info(self.world.cfg.camera, start))
            self.pub["route"].publish(conv.route_path(self.world.scenario.route.xy, start))
            while not message:
                t = conv.stamp(t0 + frame.stamp_s)
                self._publish(frame, t)
                feedback = RunEpisode.Feedback(frame=frame.index, sim_time_s=t0 + frame.stamp_s)
                goal_handle.publish_feedback(feedback)
                if frame.done:
                    break
                if not self._control_event.wait(self.timeout_s) or not rclpy.ok():
                    message = f"no /ego/control for frame {frame.index} within {self.timeout_s} s"
                    self.get_logger().warning(message + "; is a driver node running?")
                    self.world.abort("driver_timeout")
                    break
                if self.hop:
                    self.hop("woke", self._expected_ns)
                if goal_handle.is_cancel_requested:
                    self.world.abort("aborted")
                    break
                frame = self.world.step(conv.control_from(self._control))
                if self.hop:
                    self.hop("stepped", self._expected_ns)
            # The next episode starts on a whole second more than 1 s after this one's last
            # frame: the stamp jump tells stateful drivers that a new episode began.
            last = t0 + (len(self.world.frames) - 1) / self.world.cfg.control_hz
            self.sim_time_s = float(math.floor(last) + 2)
            summary = {**self.world.summary(), "driver": self.driver_name}
        result.summary = conv.summary_msg(summary, conv.stamp(self.sim_time_s))
        self.pub["summary"].publish(result.summary)
        result.success = summary["termination"] not in ("driver_timeout", "aborted")
        result.message = message or summary["termination"]
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.succeed()
        return result

    def destroy_node(self):
        self.world.close()
        super().destroy_node()


def main(args=None):
    run_node(WorldNode, threads=4, args=args)


if __name__ == "__main__":
    main()
