"""world_node: owns the pybullet world and runs episodes in lockstep with the driver.

Publishes (stamped with sim time t_k): /clock, /tf (map -> base_link), /ego/odom,
/ego/route_command, /ego/infractions, then /ego/camera/image_raw (reliable) and
/ego/camera/camera_info with the image's header (reliable, transient local: a late joiner gets the latest); latched /ego/route
(nav_msgs/Path) and /tf_static (base_link -> camera_link -> camera_link_optical, the images'
frame) and /attack/patch_marker (visualization_msgs/Marker: the attack patch in the map
frame) at each episode's start; /ego/episode_summary at the end.
Subscribes /ego/control (VehicleControl; only the first whose header.stamp equals the image's
stamp is applied, clipped, NaN = full brake; every other one is ignored, none dropped unread)
and publishes what it applied on /ego/applied_control, stamped t_k: scoring reads that.
Serves the RunEpisode action (goals run one after another; feedback every 10th frame) and
~/set_decal (rejected while an episode runs).
Lockstep runs on one thread: the control callback steps the world and publishes the next
frame, and a steady-clock timer ends an episode whose driver is silent (driver_timeout).
Parameters: town, width_px, height_px, driver_timeout_s, driver_name, hop_log.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

from rclpy.action import ActionServer
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import CameraInfo, Image
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker

from adverse_msgs.action import RunEpisode
from adverse_msgs.msg import EpisodeSummary, Infractions, RouteCommand, VehicleControl
from adverse_msgs.srv import SetDecal
from adverse_ros import contract as ct
from adverse_ros.errors import AdverseError
from adverse_ros.world.camera import CameraConfig
from adverse_ros.world.simulator import Frame, World, WorldConfig
from rosio import conversions as conv
from rosio import qos
from rosio.topics import TF, TF_STATIC
from rosio.hops import HopLog
from rosio.lifecycle import run_node
from rosio.params import declare

FEEDBACK_EVERY = 10          # frames between RunEpisode feedback messages


@dataclass
class ActiveEpisode:
    goal: object                 # the RunEpisode ServerGoalHandle
    name: str                    # "town/scenario (weather, seed N)", for messages
    t0_s: float                  # sim time of frame 0 [s]
    frame: Frame                 # the frame published last, waiting for its control
    expected_ns: int = -1        # stamp of that frame; -1 while none is awaited
    match_deadline: float = 0.0  # [monotonic s] for a driver to appear
    ignored: int = 0             # controls whose stamp was not the awaited frame's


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
        self.timeout_s, self.driver_name = p["driver_timeout_s"], p["driver_name"]
        self.hop = HopLog.maybe(p["hop_log"])
        self.world = World(WorldConfig(camera=CameraConfig(p["width_px"], p["height_px"])))
        self.world.load_town(p["town"])
        self.sim_time_s = 0.0                  # /clock keeps rising across episodes
        outputs = {
            "clock": (ClockMsg, ct.CLOCK, qos.STATE),
            "odom": (Odometry, ct.ODOM, qos.STATE),
            "command": (RouteCommand, ct.ROUTE_COMMAND, qos.STATE),
            "infractions": (Infractions, ct.INFRACTIONS, qos.STATE),
            "image": (Image, ct.IMAGE, qos.STATE),
            "info": (CameraInfo, ct.CAMERA_INFO, qos.LATCHED_FRAMES),
            "route": (Path, ct.ROUTE, qos.LATCHED),
            "summary": (EpisodeSummary, ct.SUMMARY, qos.STATE),
            "applied": (VehicleControl, ct.APPLIED_CONTROL, qos.STATE),
            "tf": (TFMessage, TF, qos.STATE),
            "tf_static": (TFMessage, TF_STATIC, qos.LATCHED),
            "patch": (Marker, ct.PATCH_MARKER, qos.LATCHED),
        }
        self.pub = {key: self.create_publisher(cls, topic, profile, event_callbacks=qos.QUIET_PUB)
                    for key, (cls, topic, profile) in outputs.items()}
        self.routes = conv.RouteCache()
        self.episode: ActiveEpisode | None = None
        self.goals: deque = deque()
        self.create_subscription(VehicleControl, ct.CONTROL, self._on_control, qos.CONTROL_IN)
        self.create_service(SetDecal, "~/set_decal", self._on_set_decal)
        self.action = ActionServer(self, RunEpisode, ct.RUN_EPISODE_ACTION, self._result,
                                   handle_accepted_callback=self._on_goal)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.silence = self.create_timer(self.timeout_s, self._on_silence, clock=steady,
                                         autostart=False)
        self.match_poll = self.create_timer(0.02, self._start_frames, clock=steady, autostart=False)
        self.get_logger().info(f"world ready: {p['town']}, camera {p['width_px']}x{p['height_px']}")

    # -- episodes ---------------------------------------------------------------------------
    def _on_goal(self, goal_handle):
        self.goals.append(goal_handle)
        self._next_episode()

    def _next_episode(self):
        while self.episode is None and self.goals:
            goal = self.goals.popleft()
            g = goal.request
            name = f"{g.town}/{g.scenario} ({g.weather or 'clear_noon'}, seed {g.seed})"
            try:
                frame = self.world.reset(g.town, g.scenario, g.weather or "clear_noon", g.seed,
                                         g.command_override, g.max_frames,
                                         region=g.region, patch_m=g.patch_m)
            except AdverseError as exc:
                self._conclude(goal, RunEpisode.Result(success=False, message=str(exc)))
                continue
            except Exception as exc:               # noqa: BLE001 - reported, never silent
                self._conclude(goal, self._failure(f"reset {name}", exc))
                continue
            self.episode = ActiveEpisode(goal, name, self.sim_time_s, frame,
                                   match_deadline=time.monotonic() + self.timeout_s)
            self._start_frames()

    def _start_frames(self):
        """Frame 0 goes out only once a driver is matched, so it can't be lost."""
        ep = self.episode
        if ep is None:
            self.match_poll.cancel()
            return
        if (self.pub["image"].get_subscription_count() == 0
                or self.count_publishers(ct.CONTROL) == 0):
            if time.monotonic() < ep.match_deadline:
                if self.match_poll.is_canceled():
                    self.match_poll.reset()
                return
            self.match_poll.cancel()
            self.world.abort("driver_timeout")
            return self._end(f"no driver subscribed to {ct.IMAGE} within {self.timeout_s} s")
        self.match_poll.cancel()
        start = conv.stamp(ep.t0_s)
        try:
            sc = self.world.scenario
            self.pub["route"].publish(self.routes.serialized((self.world.town.name, sc.name),
                                                             sc.route.xy, start))
            # Per episode, like the route, so each episode's bag holds it.
            self.pub["tf_static"].publish(conv.tf_static(self.world.cfg.camera, start))
            self.pub["patch"].publish(conv.patch_marker(self.world.attack, start))
            self._publish(ep.frame)
        except Exception as exc:                 # noqa: BLE001 - reported, never silent
            self._end(failure=self._failure(f"publish frame 0 of {ep.name}", exc))

    def _publish(self, frame: Frame, applied: VehicleControl | None = None):
        """One frame out: /clock and the driver's inputs first (the driver acts once it holds
        odometry, command and image), then what only recorders and viewers read -- the
        previous frame's applied control, tf, infractions, camera info -- while it acts."""
        ep = self.episode
        t = conv.stamp(ep.t0_s + frame.stamp_s)
        t_ns = conv.stamp_ns(t)
        if self.hop:
            self.hop("publish", t_ns)
        self.pub["clock"].publish(ClockMsg(clock=t))
        self.pub["odom"].publish(conv.odometry(frame.state, t))
        self.pub["command"].publish(conv.route_command(frame.command, frame.distance_to_goal_m, t))
        ep.frame, ep.expected_ns = frame, t_ns
        image = conv.image_msg(frame.image, t)
        if self.hop:
            self.hop("image_out", t_ns)
        self.pub["image"].publish(image)
        if applied is not None:
            self.pub["applied"].publish(applied)
        self.pub["tf"].publish(conv.tf_pose(frame.state, t))
        self.pub["infractions"].publish(conv.infractions_msg(frame.infractions,
                                                             frame.attack_in_view, t))
        # Same header as the image (image_proc and rviz pair them by it).
        info = conv.camera_info(self.world.cfg.camera, t)
        info.header = image.header
        self.pub["info"].publish(info)
        if frame.index % FEEDBACK_EVERY == 0:
            ep.goal.publish_feedback(RunEpisode.Feedback(frame=frame.index,
                                                         sim_time_s=ep.t0_s + frame.stamp_s))
        if frame.done:
            return self._end("")
        self.silence.reset()                     # driver_timeout_s from now

    def _on_control(self, msg: VehicleControl):
        ep = self.episode
        if ep is None:
            return                               # e.g. the answer to an episode's last frame
        if conv.stamp_ns(msg.header.stamp) != ep.expected_ns:
            ep.ignored += 1
            return
        if self.hop:
            self.hop("control", ep.expected_ns)
        self.silence.cancel()
        ep.expected_ns = -1                      # a second control for this frame is stale
        try:
            applied = conv.control_from(msg)
            frame = self.world.step(applied)
            if self.hop:
                self.hop("stepped", conv.stamp_ns(msg.header.stamp))
            self._publish(frame, conv.control_msg(applied, msg.header.stamp))
        except Exception as exc:                 # noqa: BLE001 - reported, never silent
            self._end(failure=self._failure(f"step {ep.name} at frame {ep.frame.index}", exc))

    def _on_silence(self):
        self.silence.cancel()
        ep = self.episode
        if ep is None or ep.expected_ns < 0:
            return
        message = f"no /ego/control for frame {ep.frame.index} within {self.timeout_s} s"
        self.get_logger().warning(message + "; is a driver node running?")
        self.world.abort("driver_timeout")
        self._end(message)

    def _end(self, message: str = "", failure: RunEpisode.Result | None = None):
        """Finish the running episode: summary, result, then the next queued goal."""
        ep, self.episode = self.episode, None
        self.silence.cancel()
        if ep.ignored:
            self.get_logger().info(f"{ep.name}: ignored {ep.ignored} controls whose stamp was "
                                   f"not the awaited frame's")
        # The next episode starts on a whole second more than 1 s after this one's last
        # frame: the stamp jump tells stateful drivers that a new episode began.
        last = ep.t0_s + (len(self.world.frames) - 1) / self.world.cfg.control_hz
        self.sim_time_s = float(math.floor(last) + 2)
        result = failure
        if result is None:
            try:
                summary = {**self.world.summary(), "driver": self.driver_name}
                result = RunEpisode.Result(summary=conv.summary_msg(summary, conv.stamp(self.sim_time_s)))
                self.pub["summary"].publish(result.summary)
                result.success = summary["termination"] not in ("driver_timeout", "aborted")
                result.message = message or summary["termination"]
            except Exception as exc:             # noqa: BLE001
                result = self._failure(f"summarise {ep.name}", exc)
        self._conclude(ep.goal, result)
        self._next_episode()

    def _failure(self, what: str, exc: Exception) -> RunEpisode.Result:
        """A result without a summary whose message names what failed in the world."""
        message = f"world failed to {what}: {type(exc).__name__}: {exc}"
        self.get_logger().error(message)
        self.world.abort("aborted")
        return RunEpisode.Result(success=False, message=message)

    def _conclude(self, goal, result: RunEpisode.Result):
        goal.execute(lambda handle: self._result(handle, result))

    def _result(self, goal_handle, result: RunEpisode.Result | None = None):
        """The action's execute callback: runs once the episode is over."""
        if result is None:                     # only through _conclude
            result = RunEpisode.Result(success=False, message="world: episode was not run")
        (goal_handle.succeed if result.success else goal_handle.abort)()
        return result

    # -- decal ------------------------------------------------------------------------------
    def _on_set_decal(self, req, res):
        if self.episode is not None:
            res.success = False
            res.message = (f"episode {self.episode.name} is running; the decal can only change "
                           f"between episodes")
            return res
        try:
            canvas = None if req.canvas.width == 0 else conv.image_array(req.canvas)
            self.world.set_decal(canvas)
            res.success, res.message = True, "cleared" if canvas is None else "applied"
        except (AdverseError, ValueError) as exc:
            res.success, res.message = False, str(exc)
        return res

    def destroy_node(self):
        self.world.close()
        super().destroy_node()


def main(args=None):
    run_node(WorldNode, args=args)


if __name__ == "__main__":
    main()
