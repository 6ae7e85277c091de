"""EpisodeClient: the calls a mission makes into the graph, each one bounded in time."""
from __future__ import annotations

import time
from dataclasses import dataclass

from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.node import Node

from adverse_msgs.action import RunEpisode
from adverse_msgs.srv import ApplyPattern
from adverse_ros import contract as ct
from adverse_ros.errors import EpisodeError
from rosio import conversions as conv
from rosio.lifecycle import node_executor

GUARD_PERIOD_S = 0.25          # how often a wait checks that the graph is still alive
STATUS_NAMES = {v: k.removeprefix("STATUS_").lower() for k, v in vars(GoalStatus).items()
                if k.startswith("STATUS_")}


@dataclass(frozen=True)
class Started:
    """An accepted episode goal: its handle and "town/scenario" for messages."""

    handle: object
    label: str


class EpisodeClient:
    """Runs episodes through the world's action and paints patterns through the injector.
    Waiting spins the node's one executor (see rosio.lifecycle.node_executor), so use it
    from one thread."""

    def __init__(self, node: Node, guard=None):
        self.node = node
        self.guard = guard or (lambda: None)       # raises if the graph died
        self.executor = node_executor(node)
        self.action = ActionClient(node, RunEpisode, ct.RUN_EPISODE_ACTION)
        self.apply = node.create_client(ApplyPattern, ct.INJECTOR_SERVICE_APPLY)

    def _wait(self, future, timeout_s: float, what: str):
        deadline = time.monotonic() + timeout_s
        while not future.done():
            self.guard()
            left = deadline - time.monotonic()
            if left <= 0:
                raise EpisodeError(f"{what}: no answer within {timeout_s:.0f} s")
            self.executor.spin_until_future_complete(future, min(GUARD_PERIOD_S, left))
        return future.result()

    def wait_ready(self, timeout_s: float = 60.0, injector: bool = False) -> None:
        deadline = time.monotonic() + timeout_s
        while not self.action.server_is_ready() or (injector and not self.apply.service_is_ready()):
            self.guard()
            if time.monotonic() > deadline:
                missing = "world run_episode action" if not self.action.server_is_ready() \
                    else "pattern_injector apply_pattern service"
                raise EpisodeError(f"the {missing} did not come up within {timeout_s:.0f} s")
            self.executor.spin_once(timeout_sec=0.1)

    def start(self, scenario: str, town: str, weather: str, seed: int, command_override: int = 0,
              max_frames: int = 0, on_feedback=None, *, region: str = "",
              patch_m: float = 0.0) -> "Started":
        """Send one episode goal and return once the world accepted it (it queues goals and
        runs them one after another). on_feedback(feedback) gets every 10th frame's feedback.
        region / patch_m: the attack region ('' = the scenario's default) and its size [m]."""
        goal = RunEpisode.Goal(scenario=scenario, town=town, weather=weather, seed=seed,
                               command_override=command_override, max_frames=max_frames,
                               region=region, patch_m=float(patch_m))
        fb = (lambda m: on_feedback(m.feedback)) if on_feedback else None
        handle = self._wait(self.action.send_goal_async(goal, feedback_callback=fb), 30.0,
                            "run_episode goal")
        if not handle.accepted:
            raise EpisodeError("the world rejected the episode goal")
        return Started(handle, f"{town}/{scenario}")

    def result(self, started: "Started", timeout_s: float = 600.0) -> dict:
        """Wait for an episode sent with start(); returns the summary dict (plus "message").
        Raises EpisodeError, naming what failed, if it could not run."""
        response = self._wait(started.handle.get_result_async(), timeout_s, "run_episode")
        res = response.result
        if not res.summary.scenario:
            raise EpisodeError(res.message or
                               f"run_episode {started.label} ended "
                               f"{STATUS_NAMES.get(response.status, response.status)} with an "
                               f"empty result (the world node's log says why)")
        return {**conv.summary_dict(res.summary), "message": res.message}

    def run(self, scenario: str, town: str, weather: str, seed: int, command_override: int = 0,
            max_frames: int = 0, timeout_s: float = 600.0, on_feedback=None, *,
            region: str = "", patch_m: float = 0.0) -> dict:
        """Run one episode; returns the summary dict. Raises EpisodeError if it can't run."""
        return self.result(self.start(scenario, town, weather, seed, command_override,
                                      max_frames, on_feedback, region=region, patch_m=patch_m),
                           timeout_s)

    def paint(self, pattern_msg, timeout_s: float = 30.0) -> None:
        res = self._wait(self.apply.call_async(ApplyPattern.Request(pattern=pattern_msg)),
                         timeout_s, "apply_pattern")
        if not res.success:
            raise EpisodeError(f"apply_pattern failed: {res.message}")
