"""Is an episode's bag complete? Its frames, stamp by stamp, against the episode summary.

Topics arrive at the recorder independently of the action's result, so a bag can close
short of frames (a recorder that lost messages, a node killed mid-episode). Such a bag must
never be scored: the campaign discards it and re-runs the episode. Counting
messages per topic is not enough: a stale extra message can hide a lost one, so every frame
stamp is checked on every per-frame topic, and the applied control on every stepped frame.
"""
from __future__ import annotations

import struct
from collections import defaultdict
from typing import Iterable

from ..contract import APPLIED_CONTROL, PER_FRAME_TOPICS, SUMMARY, TF
from ..errors import BagError

STAMPED_TOPICS = (*PER_FRAME_TOPICS, APPLIED_CONTROL)
_TIME = {0: struct.Struct(">iI"), 1: struct.Struct("<iI")}   # CDR encapsulation id -> Time
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
# Where the Time starts in a stamped type's CDR bytes, when not right after the 4-byte
# encapsulation header: a TFMessage's first transform's stamp, after the sequence length.
STAMP_OFFSET = {TF_MESSAGE: 8}
_TOPIC_TYPE = {TF: TF_MESSAGE}        # per-frame topics of such a type


class IncompleteBag(BagError):
    """A bag lacks frames the episode summary says were sent; the episode must be re-run."""


def header_stamp_ns(cdr: bytes, offset: int = 4) -> int:
    """The stamp [ns] of a serialized message whose first field is a builtin_interfaces/Time
    (a std_msgs/Header's stamp, or rosgraph_msgs/Clock): read from the CDR bytes directly,
    after the 4-byte encapsulation header (byte 1: 0 big-, 1 little-endian). offset: where
    the Time starts (8 for the first element of a leading sequence, as in tf2's TFMessage)."""
    if len(cdr) < offset + 8 or cdr[1] not in _TIME:
        raise BagError(f"not a CDR message with a leading stamp ({len(cdr)} bytes)")
    sec, nsec = _TIME[cdr[1]].unpack_from(cdr, offset)
    return sec * 1_000_000_000 + nsec


class StampLedger:
    """The stamps seen per stamped topic, and how many summaries."""

    def __init__(self):
        self.stamps: dict[str, set[int]] = defaultdict(set)
        self.summaries = 0
        self.added = 0                       # messages added, to tell whether it changed

    def add(self, topic: str, cdr: bytes) -> None:
        self.added += 1
        if topic == SUMMARY:
            self.summaries += 1
        elif topic in STAMPED_TOPICS:
            self.stamps[topic].add(header_stamp_ns(cdr, STAMP_OFFSET.get(_TOPIC_TYPE.get(topic), 4)))

    @classmethod
    def of(cls, messages: Iterable[tuple[str, bytes]]) -> "StampLedger":
        ledger = cls()
        for topic, cdr in messages:
            ledger.add(topic, cdr)
        return ledger

    def shortfall(self, frames: int) -> dict[str, str]:
        """Topic -> what it lacks, for a summary of ``frames`` frames; empty when complete.
        The frames are the stamps seen on any per-frame topic: there must be ``frames`` of
        them, each on every per-frame topic, and an applied control on each but the last."""
        frames = int(frames)
        seen = set().union(*(self.stamps[t] for t in PER_FRAME_TOPICS))
        short: dict[str, str] = {}
        if len(seen) != frames:
            short["frames"] = f"{len(seen)} stamps of {frames}"
        for t in PER_FRAME_TOPICS:
            n = len(self.stamps[t] & seen)
            if n < len(seen) or not n:
                short[t] = f"{n} of {frames}"
        stepped = sorted(seen)[:-1]
        n = len(self.stamps[APPLIED_CONTROL].intersection(stepped))
        if n < len(stepped):
            short[APPLIED_CONTROL] = f"{n} of {len(stepped)}"
        if self.summaries < 1:
            short[SUMMARY] = "0 of 1"
        return short


def check_complete(ledger: StampLedger, frames: int, what: str) -> None:
    """Raise IncompleteBag naming ``what`` (e.g. 'bag attack_0003.mcap') and each short
    topic (stamps recorded of expected)."""
    short = ledger.shortfall(frames)
    if short:
        raise IncompleteBag(f"{what} incomplete ({', '.join(f'{t} {n}' for t, n in short.items())})")


def bag_ledger(episode) -> StampLedger:
    """The ledger of a recorded bag (a RecordedEpisode)."""
    return StampLedger.of((topic, cdr) for topic, _, _, cdr
                          in episode.messages([*STAMPED_TOPICS, SUMMARY]))
