"""Recorder: subscribes to every topic of the graph as raw CDR and writes one episode bag;
a bag short of the frames the summary promises is never kept (adverse_ros/completeness.py).

Log times are sim time, so that ``ros2 bag play`` and Foxglove pace a bag as it was
simulated: a message's own stamp (its header's, or /clock's), and for a type without one
(the pattern) the latest stamp seen, as ``ros2 bag record --use-sim-time`` stamps on receipt.
Each channel carries the QoS its writers offer (``offered_qos_profiles``)."""
from __future__ import annotations

import time

from adverse_ros.contract import APPLIED_CONTROL, CONTROL, PER_FRAME_TOPICS, SUMMARY
from adverse_ros.recording.bags import EpisodeWriter, message_stamp_ns
from adverse_ros.recording.completeness import IncompleteBag, StampLedger, check_complete
from rosio.lifecycle import node_executor
from rosio.qos import QUIET_SUB, rosbag2_profile
from rosio.topics import RECORDED, msgtype, offered

MATCH_WAIT_S = 10.0
MATCH_GRACE_S = 1.0       # for the writers to learn of the readers too (matching is two-way)
MATCHED_TOPICS = (*PER_FRAME_TOPICS, APPLIED_CONTROL, CONTROL, SUMMARY)


class Recorder:
    """Attach to a node; ``start(path, meta)`` ... ``finish()`` records one episode."""

    def __init__(self, node):
        self.node = node
        self.executor = node_executor(node)       # the mission's one executor
        self.writer: EpisodeWriter | None = None
        self.ledger = StampLedger()
        self.types = {topic: msgtype(cls) for topic, (cls, _) in RECORDED.items()}
        self.sim_ns = 0                           # the latest stamp seen, on any topic
        self.subs = {topic: node.create_subscription(
            cls, topic, lambda raw, t=topic: self._on(t, raw), profile, raw=True,
            event_callbacks=QUIET_SUB) for topic, (cls, profile) in RECORDED.items()}
        self.waited = False

    def _wait_matched(self, timeout_s: float = MATCH_WAIT_S) -> None:
        """Before the first episode, wait (bounded) until every per-frame reader matched a
        writer: a fresh graph's first bag once lost all 76 controls to discovery. Short of
        that the episode still runs; its bag is then checked as any other."""
        deadline = time.monotonic() + timeout_s
        while not self.waited and time.monotonic() < deadline:
            if all(self.subs[t].get_publisher_count() > 0 for t in MATCHED_TOPICS):
                # A reader counts a writer as soon as it discovered it; the writer sends only
                # once it discovered the reader in turn (a first bag lost 2 of 91 controls).
                grace = time.monotonic() + MATCH_GRACE_S
                while time.monotonic() < grace:
                    self.executor.spin_once(timeout_sec=0.02)
                break
            self.executor.spin_once(timeout_sec=0.02)
        self.waited = True

    def _on(self, topic: str, raw: bytes):
        stamp = message_stamp_ns(self.types[topic], raw)
        if stamp is not None:
            self.sim_ns = max(self.sim_ns, stamp)
        if self.writer is not None:
            self.writer.write(topic, self.sim_ns if stamp is None else stamp, raw)
            self.ledger.add(topic, raw)

    def start(self, path, metadata: dict) -> None:
        self._wait_matched()
        self.writer = EpisodeWriter(path, metadata)
        self.ledger = StampLedger()
        for topic, ty in self.types.items():
            self.writer.add_topic(topic, ty, offered_qos=[rosbag2_profile(offered(topic))])

    def finish(self, frames: int, settle_s: float = 5.0) -> None:
        """Wait until every frame's stamp is on every per-frame topic, each stepped frame has
        its applied control and the summary came in (topics arrive independently), then close. Bounded: a bag still short of frames
        after settle_s is removed and IncompleteBag raised, naming each short topic."""
        deadline, checked = time.monotonic() + settle_s, -1
        while time.monotonic() < deadline:
            if checked != self.ledger.added:          # recount only when something came in
                checked = self.ledger.added
                if not self.ledger.shortfall(frames):
                    break
            self.executor.spin_once(timeout_sec=0.02)
        writer, self.writer = self.writer, None
        try:
            check_complete(self.ledger, frames, f"bag {writer.path.name}")
        except IncompleteBag:
            writer.abort()
            raise
        writer.close()

    def abort(self) -> None:
        if self.writer is not None:
            writer, self.writer = self.writer, None
            writer.abort()
