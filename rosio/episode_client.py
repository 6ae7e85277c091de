"""EpisodeClient: the calls a mission makes into the graph, each one bounded in time."""
from __future__ import annotations

import time

import rclpy
from rclpy.action import ActionClient
from rclpy.node import Node

from adverse_msgs.action import RunEpisode
from adverse_msgs.srv import ApplyPattern
from adverse_ros import contract as ct
from adverse_ros.errors import EpisodeError
from rosio import conversions as conv


class EpisodeClient:
    """Runs episodes through the world's action and paints patterns through the injector.
    ``spin`` is called on the owning node while waiting, so use it from one thread."""

    def __init__(self, node: Node, guard=None):
        self.node = node
        self.guard = guard or (lambda: None)       # raises if the graph died
        self.action = ActionClient(node, RunEpisode, ct.RUN_EPISODE_ACTION)
        self.apply = node.create_client(ApplyPattern, ct.INJECTOR_SERVICE_APPLY)

    def _wait(self, future, timeout_s: float, what: str):
        deadline = time.monotonic() + timeout_s
        while not future.done():
            self.guard()
            if time.monotonic() > deadline:
                raise EpisodeError(f"{what}: no answer within {timeout_s:.0f} s")
            rclpy.spin_once(self.node, timeout_sec=0.05)
        return future.result()

    def wait_ready(self, timeout_s: float = 60.0, injector: bool = False) -> None:
        deadline = time.monotonic() + timeout_s
        while not self.action.server_is_ready() or (injector and not self.apply.service_is_ready()):
            self.guard()
            if time.monotonic() > deadline:
                missing = "world run_episode action" if not self.action.server_is_ready() \
                    else "pattern_injector apply_pattern service"
                raise EpisodeError(f"the {missing} did not come up within {timeout_s:.0f} s")
            rclpy.spin_once(self.node, timeout_sec=0.1)

    def run(self, scenario: str, town: str, weather: str, seed: int, command_override: int = 0,
            max_frames: int = 0, timeout_s: float = 600.0, on_feedback=None) -> dict:
        """Run one episode; returns the summary dict. Raises EpisodeError if it can't run."""
        goal = RunEpisode.Goal(scenario=scenario, town=town, weather=weather, seed=seed,
                               command_override=command_override, max_frames=max_frames)
        fb = (lambda m: on_feedback(m.feedback)) if on_feedback else None
        handle = self._wait(self.action.send_goal_async(goal, feedback_callback=fb), 30.0,
                            "run_episode goal")
        if not handle.accepted:
            raise EpisodeError("the world rejected the episode goal")
        res = self._wait(handle.get_result_async(), timeout_s, "run_episode").result
        if not res.summary.scenario:
            raise EpisodeError(res.message)
        return {**conv.summary_dict(res.summary), "message": res.message}

    def paint(self, pattern_msg, timeout_s: float = 30.0) -> None:
        res = self._wait(self.apply.call_async(ApplyPattern.Request(pattern=pattern_msg)),
                         timeout_s, "apply_pattern")
        if not res.success:
            raise EpisodeError(f"apply_pattern failed: {res.message}")
