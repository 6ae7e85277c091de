"""pattern_injector_node: paints attack patterns on the road through the world's decal.

Services: ~/apply_pattern (adverse_msgs/ApplyPattern; family "empty" clears) and ~/clear
(std_srvs/Trigger). Both answer only once the world has applied the decal, or with the
world's reason when it refused (a decal never changes during an episode).
Publishes the canvas on /attack/decal_canvas (sensor_msgs/Image rgba8) and the pattern on
/attack/pattern, both latched (reliable, transient local). The canvas is stamped in sim time,
like every stamp of the graph: the node always runs on the world's /clock (use_sim_time), so
a canvas painted between episodes carries the last frame's time (0 before any episode).
Parameters: world_service, timeout_s.
"""
from __future__ import annotations

from adverse_msgs.msg import AttackPattern
from adverse_msgs.srv import ApplyPattern, SetDecal
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image
from std_srvs.srv import Trigger

from adverse_ros import contract as ct
from adverse_ros.errors import AdverseError
from adverse_ros.patterns.canvas import render
from adverse_ros.patterns.families import Pattern
from rosio import conversions as conv
from rosio import qos
from rosio.lifecycle import run_node
from rosio.params import declare


class PatternInjectorNode(Node):
    def __init__(self):
        super().__init__("pattern_injector")
        # Timeouts here are wall-clock (threading waits); only stamps follow /clock.
        self.set_parameters([Parameter("use_sim_time", value=True)])
        p = declare(self, {"world_service": (ct.WORLD_SERVICE_SET_DECAL, "the world's SetDecal service"),
                           "timeout_s": (10.0, "wait for the world to apply a decal [s]")})
        self.timeout_s = p["timeout_s"]
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Reentrant: a service awaiting the world's answer must not hold the group the
        # answer (and the timeout timer) are dispatched in.
        group = ReentrantCallbackGroup()
        self.world = self.create_client(SetDecal, p["world_service"], callback_group=group)
        self.canvas_pub = self.create_publisher(Image, ct.CANVAS, qos.LATCHED)
        self.pattern_pub = self.create_publisher(AttackPattern, ct.PATTERN, qos.LATCHED)
        self.create_service(ApplyPattern, "~/apply_pattern", self._on_apply, callback_group=group)
        self.create_service(Trigger, "~/clear", self._on_clear, callback_group=group)

    async def _call_world(self, req: SetDecal.Request):
        """The world's answer, or None after timeout_s (wall clock). A coroutine, so one
        thread serves the services, the world's answer and /clock: a multi-threaded executor
        cost 5 ms of CPU per frame waking for /clock alone (bench/campaign_path.py)."""
        future = self.world.call_async(req)
        timer = self.create_timer(self.timeout_s, future.cancel, callback_group=self.world.callback_group,
                                  clock=self.steady)
        try:
            return await future
        finally:
            self.destroy_timer(timer)

    async def _paint(self, pattern: Pattern) -> tuple[bool, str]:
        canvas = render(pattern)
        if not self.world.wait_for_service(timeout_sec=self.timeout_s):
            return False, f"world service {self.world.srv_name} is not available"
        req = SetDecal.Request()
        if canvas[..., 3].any():
            req.canvas = conv.image_msg(canvas, self.get_clock().now().to_msg(), "decal", "rgba8")
        res = await self._call_world(req)
        if res is None:
            return False, f"world did not apply the decal within {self.timeout_s} s"
        if not res.success:
            return False, f"world rejected the decal: {res.message}"
        t = self.get_clock().now().to_msg()
        self.canvas_pub.publish(conv.image_msg(canvas, t, "decal", "rgba8"))
        self.pattern_pub.publish(conv.pattern_msg(pattern))
        return True, res.message

    async def _on_apply(self, req, res):
        try:
            res.success, res.message = await self._paint(conv.pattern_from(req.pattern))
        except AdverseError as exc:
            res.success, res.message = False, str(exc)
        return res

    async def _on_clear(self, _req, res):
        res.success, res.message = await self._paint(Pattern.empty())
        return res


def main(args=None):
    run_node(PatternInjectorNode, args=args)


if __name__ == "__main__":
    main()
