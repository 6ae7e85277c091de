"""RosEpisodeRunner: the campaign's EpisodeRunner over ROS (record, paint, drive, finish the
bag). The attacker node and ``run_graph.py rerun`` both drive episodes through it."""
from __future__ import annotations

import time

from rclpy.node import Node

from adverse_ros.attack.config import AttackConfig
from adverse_ros.errors import AdverseError
from rosio import conversions as conv
from rosio.episode_client import EpisodeClient
from rosio.recorder import Recorder


class RosEpisodeRunner:
    """Paints through the injector, runs the world's action, records every topic."""

    def __init__(self, node: Node, cfg: AttackConfig, guard=None, settle_s: float = 5.0,
                 recorder=Recorder):
        """settle_s: [s] how long a bag may wait for its last frames before it counts as
        incomplete (IncompleteBag: discarded, the campaign re-runs the episode)."""
        self.cfg, self.settle_s = cfg, settle_s
        self.client = EpisodeClient(node, guard)
        self.recorder = recorder(node)
        self.client.wait_ready(timeout_s=90.0, injector=True)

    def run(self, pattern, bag_path, metadata, command_override=0, region=None) -> dict:
        """region: the episode's attack region (None: the config's; '' = the default)."""
        t0 = time.perf_counter()
        self.recorder.start(bag_path, metadata)
        try:
            self.client.paint(conv.pattern_msg(pattern))
            t1 = time.perf_counter()
            s = self.client.run(self.cfg.scenario, self.cfg.town, self.cfg.weather, self.cfg.seed,
                                command_override, region=self.cfg.region if region is None
                                else region, patch_m=self.cfg.patch_m)
            t2 = time.perf_counter()
            if s["termination"] in ("driver_timeout", "aborted"):
                raise AdverseError(f"episode ended with {s['termination']}: {s['message']}")
            self.recorder.finish(s["frames"], self.settle_s)
            # [s] where an episode's wall time goes; bench/campaign.py reports it
            self.timing = {"paint": t1 - t0, "episode": t2 - t1,
                           "finalize": time.perf_counter() - t2, "world": s["wall_s"]}
        except BaseException:
            self.recorder.abort()            # no half-written bag poses as a good one
            raise
        return s
