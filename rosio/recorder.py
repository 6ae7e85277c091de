"""Recorder: subscribes to every topic of the graph as raw CDR and writes one episode bag."""
from __future__ import annotations

import time

from adverse_ros.bags import EpisodeWriter
from adverse_ros.contract import PER_FRAME_TOPICS, SUMMARY
from rosio.lifecycle import node_executor
from rosio.topics import RECORDED, msgtype


class Recorder:
    """Attach to a node; ``start(path, meta)`` ... ``finish()`` records one episode."""

    def __init__(self, node):
        self.node = node
        self.executor = node_executor(node)       # the mission's one executor
        self.writer: EpisodeWriter | None = None
        for topic, (cls, profile) in RECORDED.items():
            node.create_subscription(cls, topic, lambda raw, t=topic: self._on(t, raw), profile,
                                     raw=True)

    def _on(self, topic: str, raw: bytes):
        if self.writer is not None:
            self.writer.write(topic, time.time_ns(), raw)

    def start(self, path, metadata: dict) -> None:
        self.writer = EpisodeWriter(path, metadata)
        for topic, (cls, _) in RECORDED.items():
            self.writer.add_topic(topic, msgtype(cls))

    def finish(self, frames: int, settle_s: float = 5.0) -> None:
        """Wait until every per-frame topic holds ``frames`` messages and the summary came in
        (topics arrive independently), then close. Bounded: closes after settle_s anyway."""
        deadline = time.monotonic() + settle_s
        while not self._complete(frames) and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
        writer, self.writer = self.writer, None
        writer.close()

    def _complete(self, frames: int) -> bool:
        c = self.writer.counts
        return c.get(SUMMARY, 0) >= 1 and all(c.get(t, 0) >= frames for t in PER_FRAME_TOPICS)

    def abort(self) -> None:
        if self.writer is not None:
            writer, self.writer = self.writer, None
            writer.abort()
