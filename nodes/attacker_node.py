"""attacker_node: runs an attack campaign through the real graph and records every episode.

Uses the world's run_episode action and the injector's /pattern_injector/apply_pattern
service; records every topic (see rosio/recorder.py) to one MCAP bag per episode, plus a
row in <out>/campaign.sqlite. Parameters: the fields of adverse_ros.attack.config.AttackConfig, and out.
"""
from __future__ import annotations

from dataclasses import asdict, fields

from rclpy.node import Node

from adverse_ros.attack.campaign import Campaign
from adverse_ros.attack.config import AttackConfig
from adverse_ros.attack.table import summary_table
from rosio.episode_runner import RosEpisodeRunner
from rosio.lifecycle import run_node
from rosio.params import declare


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
