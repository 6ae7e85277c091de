"""Per-hop lockstep timestamps for bench/episode.py: monotonic time, comparable across
processes (CLOCK_MONOTONIC is system-wide on Linux). Off unless a node is given a path."""
from __future__ import annotations

import time


class HopLog:
    """``hop(event, stamp_ns)`` appends one line ``event stamp_ns monotonic_ns`` to a file.
    Nodes hold ``None`` instead when the path is empty, so the hops cost one test when off."""

    def __init__(self, path: str):
        self.file = open(path, "a", buffering=1)

    def __call__(self, event: str, stamp_ns: int) -> None:
        self.file.write(f"{event} {stamp_ns} {time.monotonic_ns()}\n")

    @classmethod
    def maybe(cls, path: str) -> "HopLog | None":
        return cls(path) if path else None


def read_hops(*paths) -> dict[int, dict[str, int]]:
    """stamp [ns] -> event -> monotonic [ns] (the first occurrence of each event)."""
    frames: dict[int, dict[str, int]] = {}
    for path in paths:
        for line in open(path):
            event, stamp, mono = line.split()
            frames.setdefault(int(stamp), {}).setdefault(event, int(mono))
    return frames
