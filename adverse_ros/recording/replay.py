"""Recorded episodes played again, ROS-free: which bags, which cell, and replay pacing.

- ``episode_bags``: one bag or a campaign's, each checked end to end; ``check_same_cell``
  and ``baseline_beside`` pair an attack with the clean run of its cell.
- ``paced``: yields a bag's messages at their recorded log time / rate (``ros2 bag play``).
Open-loop redrive is in redrive.py, closed-loop rerun plans in attack/rerun.py.
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator

from ..contract import APPLIED_CONTROL, CONTROL, IMAGE, ODOM, ROUTE, ROUTE_COMMAND, SUMMARY
from ..errors import BagError, ConfigError
from .bags import RecordedEpisode, list_episodes, message_stamp_ns, read_episode, validate_bag

# The types redrive and rerun decode; a bag with other types on these topics is not ours.
TOPIC_TYPES = {IMAGE: "sensor_msgs/msg/Image", ODOM: "nav_msgs/msg/Odometry",
               ROUTE_COMMAND: "adverse_msgs/msg/RouteCommand", ROUTE: "nav_msgs/msg/Path",
               CONTROL: "adverse_msgs/msg/VehicleControl",
               APPLIED_CONTROL: "adverse_msgs/msg/VehicleControl",
               SUMMARY: "adverse_msgs/msg/EpisodeSummary"}


def episode_bags(path: str | Path) -> list[Path]:
    """One episode ``.mcap``, or every complete bag under a folder in name order (a campaign
    folder: its bags/ only, not rerun outputs), each checked end to end (validate_bag: CRCs,
    ROS 2 encodings, counts). Raises BagError (one line) for a missing path, a non-MCAP,
    truncated or corrupt file, an empty folder."""
    p = Path(path)
    if p.is_dir():
        if (p / "campaign.sqlite").is_file() and (p / "bags").is_dir():
            p = p / "bags"
        bags = list(list_episodes(p))
        if not bags:
            raise BagError(f"no complete .mcap bags in {p}")
        return [validate_bag(b).path for b in bags]
    return [validate_bag(p).path]


# What makes two episodes comparable frame by frame: the same road, route and light.
CELL_KEYS = ("town", "scenario", "weather")


def _cell(meta: dict) -> str:
    town, scenario, weather = (meta.get(k, "?") for k in CELL_KEYS)
    return f"{town}/{scenario} ({weather})"


def check_same_cell(attack: str | Path, baseline: str | Path) -> None:
    """ConfigError (one line) unless the baseline bag was recorded in the attack bag's town,
    scenario and weather: frame k of one is not frame k of the other otherwise."""
    a, b = read_episode(attack), read_episode(baseline)
    if any(a.metadata.get(k) != b.metadata.get(k) for k in CELL_KEYS):
        raise ConfigError(f"baseline {b.path.name} is {_cell(b.metadata)}, attack {a.path.name} "
                          f"is {_cell(a.metadata)}: pass the clean run of the same town, "
                          f"scenario and weather (--baseline BAG)")


def baseline_beside(bag: str | Path) -> Path:
    """The clean run recorded beside an attack bag: the one ``*baseline*.mcap`` of its folder
    of the attack's town, scenario, weather and region (a campaign's baseline.mcap or
    baseline_<region>.mcap; the shipped bags/sample_baseline.mcap). BagError (one line) for
    none or several."""
    bag = Path(bag)
    found = [p for p in sorted(bag.parent.glob("*baseline*.mcap")) if p != bag]
    if found:
        attack = read_episode(bag).metadata
        keys = (*CELL_KEYS, "region")
        found = [p for p in found if all(read_episode(p).metadata.get(k) == attack.get(k)
                                         for k in keys)]
    if len(found) != 1:
        what = (f"{len(found)} baselines ({', '.join(p.name for p in found)})" if found
                else "no baseline")
        raise BagError(f"{what} of {bag.name}'s town, scenario, weather and region beside it "
                       f"in {bag.parent}; pass --baseline BAG")
    return found[0]


def check_topic_types(ep: RecordedEpisode, topics: Iterable[str]) -> None:
    """BagError unless each of ``topics`` the bag holds has the type this project records."""
    for t in topics:
        if t in ep.topics and ep.topics[t] != TOPIC_TYPES[t]:
            raise BagError(f"bag {ep.path.name}: {t} holds {ep.topics[t] or 'no schema'}, "
                           f"expected {TOPIC_TYPES[t]} (not a bag of this project?)")


def slug(driver: str) -> str:
    """A driver spec as a folder-name part: 'pkg.mod:Class' -> 'pkg.mod_Class'."""
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in driver)


def default_out(source: str | Path, kind: str, driver: str) -> Path:
    """<bag dir>/../<kind>-<driver>/ for a bag, <folder>/<kind>-<driver>/ for a campaign folder."""
    p = Path(source).resolve()
    return (p if p.is_dir() else p.parent.parent) / f"{kind}-{slug(driver)}"


# ----------------------------------------------------------------------------- replay pacing
@dataclass(frozen=True)
class Pace:
    """Replay timing. rate: recorded log time is divided by it (2.0 = twice as fast);
    None = as fast as possible, still in log-time order."""

    rate: float | None = 1.0

    def __post_init__(self):
        if self.rate is not None and not (math.isfinite(self.rate) and self.rate > 0):
            raise ConfigError(f"rate must be a finite number > 0, got {self.rate}")

    def offset_s(self, log_ns: int, first_ns: int) -> float:
        """[s] after the bag's first message at which the message at log_ns goes out."""
        return 0.0 if self.rate is None else (log_ns - first_ns) * 1e-9 / self.rate


def paced(messages: Iterable[tuple], pace: Pace, clock: Callable[[], float] = time.monotonic,
          sleep: Callable[[float], None] = time.sleep) -> Iterator[tuple]:
    """Yield (topic, msgtype, log_ns, data) tuples, each at its paced time: its stamp when its
    type carries one (sim time, even in older bags whose log times are wall clock), else its
    log time. The schedule is absolute (from the first message), so slow publishing does not
    accumulate drift; a message timed before the schedule's start (first messages on another
    clock: the wall-stamped pattern and canvas of older bags) starts it again there."""
    t0 = first = None
    for m in messages:
        t = message_stamp_ns(m[1], m[3])
        t = m[2] if t is None else t
        if t0 is None or t < first:
            t0, first = clock(), t
        wait = t0 + pace.offset_s(t, first) - clock()
        if wait > 0:
            sleep(wait)
        yield m


def split_first_frame(messages: Iterable[tuple]) -> tuple[list[tuple], Iterator[tuple]]:
    """(the messages before any topic repeats, an iterator over the rest): in a lockstep bag
    the head is the latched topics and frame 0, which replay has acknowledged before going on."""
    it = iter(messages)
    head, seen = [], set()
    for m in it:
        if m[0] in seen:
            return head, itertools.chain([m], it)
        seen.add(m[0])
        head.append(m)
    return head, iter(())


