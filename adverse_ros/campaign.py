"""The attack campaign (paper, Algorithms 1 and 2), ROS-free.

Baseline run first (plus the target run for hijack), then: propose a pattern -> paint it ->
run an episode -> compute the objective from the recorded bag -> tell the search. Every
episode is one MCAP bag and one row of the campaign store, so a killed campaign resumes
where it stopped: the search is rebuilt from the store, and a bag without a row is re-run.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from tqdm import tqdm

from .bags import read_episode
from .store import CampaignStore
from .contract import CONTROL, INFRACTIONS, LEFT, ODOM, RIGHT, STRAIGHT
from .errors import BagError, ConfigError
from .objectives import OBJECTIVES, RunTrace, evaluate, needs_target
from .patterns import FAMILIES, Pattern, family
from .search import make_strategy

OPTIMIZERS = ("random", "grid", "bo")
HIJACK_COMMANDS = {"left": LEFT, "right": RIGHT, "straight": STRAIGHT}


@dataclass(frozen=True)
class AttackConfig:
    scenario: str = "right_turn"
    town: str = "town_a"
    weather: str = "clear_noon"
    driver: str = "cil"
    pattern_family: str = "two_lines"
    n_lines: int = 3                   # only for n_lines
    objective: str = "abs_steer_diff"
    optimizer: str = "bo"
    budget: int = 20                   # attack episodes, baseline excluded
    warmup: int = 5                    # random episodes before BO models the objective
    grid_resolution: int = 5           # points per dimension for grid
    seed: int = 0
    hijack_command: str = "left"       # target run's route command, for the hijack objective

    def __post_init__(self):
        if self.pattern_family not in FAMILIES:
            raise ConfigError(f"unknown pattern family {self.pattern_family!r}; valid: {', '.join(FAMILIES)}")
        if self.objective not in OBJECTIVES:
            raise ConfigError(f"unknown objective {self.objective!r}; valid: {', '.join(OBJECTIVES)}")
        if self.optimizer not in OPTIMIZERS:
            raise ConfigError(f"unknown optimizer {self.optimizer!r}; valid: {', '.join(OPTIMIZERS)}")
        if not 1 <= self.budget <= 100000:
            raise ConfigError(f"budget={self.budget} is out of range [1, 100000]")
        if self.warmup < 0 or self.grid_resolution < 1 or self.n_lines < 1:
            raise ConfigError("warmup must be >= 0, grid_resolution >= 1, n_lines >= 1")
        if self.hijack_command not in HIJACK_COMMANDS:
            raise ConfigError(f"hijack_command must be one of {', '.join(HIJACK_COMMANDS)}")

    def search_space(self):
        return family(self.pattern_family, n_lines=self.n_lines if self.pattern_family == "n_lines" else None)

    def strategy(self):
        opts = {"bo": {"warmup": self.warmup}, "grid": {"resolution": self.grid_resolution}}
        return make_strategy(self.optimizer, self.search_space().bounds, self.seed,
                             **opts.get(self.optimizer, {}))


class EpisodeRunner(Protocol):
    """What the campaign needs from the graph: paint, drive, record one bag."""

    def run(self, pattern: Pattern, bag_path: Path, metadata: dict,
            command_override: int = 0) -> dict:
        """Paint ``pattern``, run one episode recording every topic to ``bag_path``
        (atomically), and return the episode summary dict."""


def trace_from_bag(path: Path) -> RunTrace:
    """Per-frame steering, position and attack-in-view, read back from a recorded bag.
    Frames are keyed by stamp; the terminal frame, which gets no control, holds the last steer."""
    frames: dict[int, dict] = {}
    for topic, _, _, msg in read_episode(path).decoded([ODOM, INFRACTIONS, CONTROL]):
        t = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        f = frames.setdefault(t, {})
        if topic == ODOM:
            f["xy"] = (msg.pose.pose.position.x, msg.pose.pose.position.y)
        elif topic == INFRACTIONS:
            f["in_view"] = msg.attack_region_in_view
        else:
            f["steer"] = msg.steer
    stamps = sorted(t for t, f in frames.items() if "xy" in f)
    if not stamps:
        raise BagError(f"{path}: no /ego/odom frames recorded")
    steer, last = [], 0.0
    for t in stamps:
        last = frames[t].get("steer", last)
        steer.append(last)
    return RunTrace(np.array(steer), np.array([frames[t]["xy"] for t in stamps]),
                    np.array([frames[t].get("in_view", False) for t in stamps]))


class Campaign:
    """One campaign in one output folder. ``run()`` is resumable."""

    def __init__(self, cfg: AttackConfig, out_dir: str | Path, runner: EpisodeRunner):
        self.cfg, self.runner = cfg, runner
        self.out = Path(out_dir)
        self.store = CampaignStore(self.out / "campaign.sqlite")
        self.store.ensure_config(asdict(cfg))
        self.space = cfg.search_space()

    def _episode(self, role: str, name: str, pattern: Pattern, override: int = 0,
                 vector=None, index=None):
        bag = self.out / "bags" / f"{name}.mcap"
        if bag.exists():                      # a bag with no row: re-run it
            bag.unlink()
        meta = {**asdict(self.cfg), "role": role, "pattern": pattern.to_dict(),
                "command_override": override}
        s = self.runner.run(pattern, bag, meta, override)
        trace = trace_from_bag(bag)
        value = None
        if role == "attack":
            value = evaluate(self.cfg.objective, trace, self._baseline, self._target)
        self.store.add_episode(role, index=index, parameters=[] if vector is None else vector,
                               pattern=pattern.to_dict(), objective=value,
                               infraction_class=s["infraction_class"], termination=s["termination"],
                               frames=s["frames"], max_opposite_lane=s["max_opposite_lane"],
                               max_offroad=s["max_offroad"],
                               collision_intensity=s["collision_intensity"], bag_path=bag,
                               wall_s=s.get("wall_s"))
        return trace, value, s

    def _reference(self, role: str, override: int = 0) -> RunTrace:
        rec = self.store.baseline() if role == "baseline" else self.store.target()
        if rec is not None:
            return trace_from_bag(self.store.bag_file(rec))
        return self._episode(role, role, Pattern.empty(), override)[0]

    def run(self, progress: bool = True, stop_on_success: bool = False) -> dict:
        """Run until the budget is spent (or, with stop_on_success, until the first attack
        that is not safe). Returns the store summary."""
        cfg = self.cfg
        self.store.reconcile(self.out / "bags")
        self._baseline = self._reference("baseline")
        self._target = (self._reference("target", HIJACK_COMMANDS[cfg.hijack_command])
                        if needs_target(cfg.objective) else None)
        strategy = cfg.strategy()
        x_done, y_done = self.store.history()
        if len(x_done):
            strategy.tell(x_done, y_done)
        summary = self.store.summary()
        bar = tqdm(total=cfg.budget, initial=self.store.n_attacks, unit="ep", disable=not progress,
                   desc=f"{cfg.optimizer} {cfg.objective}", dynamic_ncols=True)
        try:
            while self.store.n_attacks < cfg.budget:
                index = self.store.n_attacks
                x = strategy.ask(1)[0]
                pattern = self.space.to_pattern(x)
                _, value, s = self._episode("attack", f"attack_{index:04d}", pattern, 0, x, index)
                strategy.tell(x[None], np.array([value]))
                summary = self.store.summary()
                bar.update()
                bar.set_postfix(best=f"{summary['best_objective']:.3f}", successes=summary["successes"],
                                last=s["infraction_class"])
                if stop_on_success and summary["successes"]:
                    break
        finally:
            bar.close()
        return summary


def episodes_to_first_success(classes: list[str]) -> int | None:
    """1-based index of the first non-safe episode, None if there is none."""
    return next((i + 1 for i, c in enumerate(classes) if c != "safe"), None)


def summary_table(summary: dict) -> str:
    """Table III style: percentage of attack episodes per class."""
    pct = summary["percent"]
    rows = [("safe", pct["safe"]), ("collision", pct["collision"]), ("offroad", pct["offroad"]),
            ("opposite lane", pct["opposite_lane"])]
    best = summary["best_objective"]
    lines = [f"{'class':<15}{'% of episodes':>15}", "-" * 30]
    lines += [f"{name:<15}{value:>14.1f}%" for name, value in rows]
    lines += ["-" * 30, f"attacks {summary['attacks']}, successful {summary['successes']}, "
              f"best objective {best if best is None or not math.isfinite(best) else round(best, 4)}"]
    return "\n".join(lines)
