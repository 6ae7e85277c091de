"""attacker_node: runs an attack campaign through the real graph and records every episode.

Uses the world's run_episode action and the injector's /pattern_injector/apply_pattern
service; records every topic (see nodes/recorder.py) to one MCAP bag per episode, plus a
row in <out>/campaign.sqlite. Parameters: the fields of adverse_ros.attack.AttackConfig, and out.
"""
from __future__ import annotations

import time
from dataclasses import asdict, fields

from rclpy.node import Node

from adverse_ros.attack import AttackConfig, Campaign, summary_table
from adverse_ros.errors import AdverseError
from nodes import conversions as cv
from nodes.episode_client import EpisodeClient
from nodes.lifecycle import run_node
from nodes.params import declare
from nodes.recorder import Recorder


class RosEpisodeRunner:
    """The campaign's EpisodeRunner over ROS: record, paint, drive, finish the bag."""

    def __init__(self, node: Node, cfg: AttackConfig, guard=None):
        self.cfg = cfg
        self.client = EpisodeClient(node, guard)
        self.recorder = Recorder(node)
        self.client.wait_ready(timeout_s=90.0, injector=True)

    def run(self, pattern, bag_path, metadata, command_override=0) -> dict:
        t0 = time.perf_counter()
        self.recorder.start(bag_path, metadata)
        try:
            self.client.paint(cv.pattern_msg(pattern))
            t1 = time.perf_counter()
            s = self.client.run(self.cfg.scenario, self.cfg.town, self.cfg.weather, self.cfg.seed,
                                command_override)
            t2 = time.perf_counter()
            if s["termination"] in ("driver_timeout", "aborted"):
                raise AdverseError(f"episode ended with {s['termination']}: {s['message']}")
            self.recorder.finish(s["frames"])
            # [s] where an episode's wall time goes; bench/campaign.py reports it
            self.timing = {"paint": t1 - t0, "episode": t2 - t1,
                           "finalize": time.perf_counter() - t2, "world": s["wall_s"]}
        except BaseException:
            self.recorder.abort()            # no half-written bag poses as a good one
            raise
        return s


class AttackerNode(Node):
    def __init__(self, cfg: AttackConfig | None = None, out: str | None = None):
        super().__init__("attacker")
        if cfg is None:
            defaults = asdict(AttackConfig())
            p = declare(self, {**{f.name: (defaults[f.name], f"AttackConfig.{f.name}")
                                  for f in fields(AttackConfig)},
                               "out": ("runs/attack", "campaign output folder")})
            out = p.pop("out")
            cfg = AttackConfig(**p)
        self.cfg, self.out = cfg, out

    def run_campaign(self, guard=None, progress: bool = True) -> dict:
        runner = RosEpisodeRunner(self, self.cfg, guard)
        return Campaign(self.cfg, self.out, runner).run(progress)


def main(args=None):
    run_node(AttackerNode, job=lambda node: print(summary_table(node.run_campaign())), args=args)


if __name__ == "__main__":
    main()
