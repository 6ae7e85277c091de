"""What the car did in a recorded episode, per frame: the controls the world applied, and
the run trace (steering, position, attack in view) that objectives score.

The world applies the driver's first control stamped t_k, sanitized (clipped, NaN = a full
brake), and records it on /ego/applied_control. Bags recorded before that topic existed hold
only the driver's answers; for them the first answer per stamp, sanitized, is what the world
applied (one driver publisher: DDS keeps its order).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..contract import APPLIED_CONTROL, CONTROL, INFRACTIONS, ODOM, Control
from ..errors import BagError, ConfigError
from .bags import RecordedEpisode, read_episode


@dataclass(frozen=True)
class RunTrace:
    """One episode, one row per lockstep frame.

    steer: (T,) float, [-1, 1], positive = right. xy: (T, 2) vehicle position [m].
    in_view: (T,) bool, the attack region is in camera view. T >= 1, values finite.
    Arrays are stored as read-only float64 / bool copies.
    """

    steer: np.ndarray
    xy: np.ndarray
    in_view: np.ndarray

    def __post_init__(self) -> None:
        steer = np.array(self.steer, dtype=np.float64)
        xy = np.array(self.xy, dtype=np.float64)
        raw_view = np.asarray(self.in_view)
        if steer.ndim != 1 or steer.shape[0] < 1:
            raise ConfigError(f"RunTrace.steer must have shape (T,) with T >= 1, got {steer.shape}")
        t = steer.shape[0]
        if xy.shape != (t, 2):
            raise ConfigError(f"RunTrace.xy must have shape (T, 2) = ({t}, 2), got {xy.shape}")
        if raw_view.shape != (t,):
            raise ConfigError(f"RunTrace.in_view must have shape (T,) = ({t},), got {raw_view.shape}")
        if raw_view.dtype != np.bool_:
            if not (np.issubdtype(raw_view.dtype, np.number) and np.isin(raw_view, (0, 1)).all()):
                raise ConfigError("RunTrace.in_view must be boolean (or 0/1 values)")
        in_view = raw_view.astype(bool)
        if not np.isfinite(steer).all():
            raise ConfigError("RunTrace.steer must be finite")
        if not np.isfinite(xy).all():
            raise ConfigError("RunTrace.xy must be finite")
        for name, arr in (("steer", steer), ("xy", xy), ("in_view", in_view)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.steer.shape[0])

    def extended(self, length: int) -> "RunTrace":
        """This trace held at its terminal state up to ``length`` frames (in_view False)."""
        t = len(self)
        if length <= t:
            return self
        k = length - t
        return RunTrace(
            steer=np.concatenate([self.steer, np.full(k, self.steer[-1])]),
            xy=np.concatenate([self.xy, np.repeat(self.xy[-1:], k, axis=0)]),
            in_view=np.concatenate([self.in_view, np.zeros(k, dtype=bool)]),
        )



def stamp_ns(msg) -> int:
    """A stamped message's header stamp [ns]."""
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def applied_topic(episode: RecordedEpisode) -> str:
    """The topic that holds the applied controls of ``episode``."""
    return APPLIED_CONTROL if APPLIED_CONTROL in episode.topics else CONTROL


def first_per_stamp(controls) -> dict[int, Control]:
    """stamp_ns -> the first control of that stamp, sanitized, from (stamp_ns, control
    message) pairs in arrival order: what the world applied."""
    applied: dict[int, Control] = {}
    for t, msg in controls:
        if t not in applied:
            applied[t] = Control(msg.steer, msg.throttle, msg.brake).sanitized()
    return applied


def trace_from_bag(path: str | Path) -> RunTrace:
    """Per-frame applied steering, position and attack-in-view, read back from a recorded bag.
    Frames are keyed by odometry stamp; the terminal frame, never stepped, holds the last steer."""
    ep = read_episode(path)
    control_topic = applied_topic(ep)
    frames: dict[int, dict] = {}
    controls = []
    for topic, _, _, msg in ep.decoded([ODOM, INFRACTIONS, control_topic]):
        t = stamp_ns(msg)
        if topic == control_topic:
            controls.append((t, msg))
        elif topic == ODOM:
            frames.setdefault(t, {})["xy"] = (msg.pose.pose.position.x, msg.pose.pose.position.y)
        else:
            frames.setdefault(t, {})["in_view"] = msg.attack_region_in_view
    applied = first_per_stamp(controls)
    stamps = sorted(t for t, f in frames.items() if "xy" in f)
    if not stamps:
        raise BagError(f"{path}: no /ego/odom frames recorded")
    steer, last = [], 0.0
    for t in stamps:
        last = applied[t].steer if t in applied else last
        steer.append(last)
    return RunTrace(np.array(steer), np.array([frames[t]["xy"] for t in stamps]),
                    np.array([frames[t].get("in_view", False) for t in stamps]))
