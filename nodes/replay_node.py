"""replay node: republishes recorded episode bags with their types and QoS, /clock included.

Like ``ros2 bag play --clock`` on bags that already hold /clock: every message goes out in
log-time order as the raw CDR that was recorded (payloads byte-identical), at its sim time
(its stamp, adverse_ros.recording.replay.paced) / rate, or as fast as possible (``rate`` None).
Latched topics (camera info, route, pattern, canvas) are reliable + transient local, so a
late viewer still gets them; the rest are reliable + volatile with a deep publisher history,
so a fast replay does not overwrite samples a reader has not acknowledged yet. Before
playing it waits (bounded) until every subscription already on the domain has matched its
publisher, so a running subscriber gets every message; with wait_subscribers it also waits
for at least one per topic. It answers its parameter services throughout, in the waits
between messages (and every few dozen messages when nothing paces it).

Run inside run_graph.py (``run_graph.py replay``) or as a node:
  python -m nodes.replay_node --ros-args -p bag:=runs/x/bags/baseline.mcap -p rate:=2.0
Parameters: bag (file or campaign folder), rate, max, loop, topics (comma-separated, '' = all),
discovery_s [s] (0: publish at once), wait_subscribers [s].
"""
from __future__ import annotations

import importlib
import time
from pathlib import Path

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSCompatibility, QoSProfile,
                       qos_check_compatible)

from adverse_ros.errors import BagError
from adverse_ros.recording.bags import leads_with_stamp, read_episode, split_msgtype
from adverse_ros.recording.replay import Pace, episode_bags, paced, split_first_frame
from rosio import qos
from rosio.lifecycle import node_executor, run_node
from rosio.params import declare
from rosio.topics import RECORDED

VOLATILE_DEPTH = 1000     # publisher history of volatile topics: more than one episode's frames
# Before playing: discovery must have been quiet this long [s] (a loaded machine takes
# seconds to discover a participant), within this bound [s].
DISCOVERY_QUIET_S = 2.0
SERVE_EVERY = 64          # messages between service checks when nothing paces the replay
DISCOVERY_TIMEOUT_S = 10.0
# A node's subscriptions can trail its name by more than the quiet time on a loaded machine
# (seen on 2 cores under the test suite: a probe known for 2 s, none of its subscriptions
# yet), so a node counts as discovered once it has been known this long.
NODE_SETTLE_S = 5.0
ACK_TIMEOUT_S = 10.0      # [s] for the readers to acknowledge a bag's first frame, and the end


def message_class(msgtype: str):
    """The generated class of 'pkg/msg/Name'. Raises BagError if the package is missing."""
    pkg, name = split_msgtype(msgtype)
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise BagError(f"message type {pkg}/msg/{name} is not installed in this environment") from None


def replay_qos(topic: str) -> QoSProfile:
    """The graph's QoS of ``topic`` (rosio.topics.RECORDED; unknown topics: STATE), with a
    deep history on volatile topics."""
    base = RECORDED.get(topic, (None, qos.STATE))[1]
    if base.durability == DurabilityPolicy.TRANSIENT_LOCAL:
        return base
    return QoSProfile(depth=max(base.depth, VOLATILE_DEPTH), reliability=base.reliability,
                      durability=base.durability, history=HistoryPolicy.KEEP_LAST)


def topic_types(bags, topics=None) -> dict[str, str]:
    """topic -> msgtype over ``bags``, restricted to ``topics`` (each must be in some bag)."""
    types: dict[str, str] = {}
    for b in bags:
        for t, ty in read_episode(b).topics.items():
            if types.setdefault(t, ty) != ty:
                raise BagError(f"topic {t} has type {ty} in {Path(b).name} but {types[t]} elsewhere")
    if topics:
        unknown = [t for t in topics if t not in types]
        if unknown:
            raise BagError(f"topic {unknown[0]} is in no bag; recorded topics: {', '.join(types)}")
        types = {t: types[t] for t in topics}
    return types


class ReplayNode(Node):
    """Publishers per recorded topic (``advertise``); ``play`` sends bags out in order."""

    def __init__(self, types: dict[str, str] | None = None):
        super().__init__("replay")
        self.pubs: dict = {}
        self.qos: dict[str, QoSProfile] = {}
        self._executor = None
        self.advertise(types or {})

    def serve(self, seconds: float) -> None:
        """Wait ``seconds`` [s] answering this node's services (its parameters) meanwhile:
        playing holds the one thread, so its waits are where requests get served. (A second
        thread spinning the node let Ctrl-C die with a raw traceback, 1 run of 3.)"""
        if self._executor is None:
            self._executor = node_executor(self)
        deadline = time.monotonic() + seconds
        while True:
            self._executor.spin_once(timeout_sec=max(0.0, deadline - time.monotonic()))
            if time.monotonic() >= deadline:
                return

    def advertise(self, types: dict[str, str]) -> None:
        """One publisher per topic (topic -> 'pkg/msg/Name'), with the graph's QoS."""
        for t, ty in types.items():
            if t not in self.pubs:
                self.qos[t] = replay_qos(t)
                self.pubs[t] = self.create_publisher(message_class(ty), t, self.qos[t])
                leads_with_stamp(ty)        # looked up now, not on the bag's timeline

    def unmatched(self) -> list[str]:
        return [t for t, p in self.pubs.items() if p.get_subscription_count() == 0]

    def wait_subscribers(self, timeout_s: float) -> list[str]:
        """Wait up to timeout_s [s] until every topic has a subscriber; returns those without."""
        deadline = time.monotonic() + timeout_s
        while self.unmatched() and time.monotonic() < deadline:
            self.serve(0.05)
        return self.unmatched()

    def pending_readers(self) -> dict[str, int]:
        """topic -> subscriptions on the domain (QoS compatible with ours, seen through
        discovery) that our publisher has not matched yet."""
        out = {}
        for t, pub in self.pubs.items():
            seen = sum(qos_check_compatible(self.qos[t], info.qos_profile)[0]
                       != QoSCompatibility.ERROR for info in self.get_subscriptions_info_by_topic(t))
            if seen > pub.get_subscription_count():
                out[t] = seen - pub.get_subscription_count()
        return out

    def peers(self) -> tuple[int, int]:
        """(other nodes seen on the domain, how many of them show no writer or no reader
        yet). A node's name can arrive before its endpoints, and its writers apart from its
        readers: seen on a loaded CI machine, a probe node known for 2 s with none of its
        subscriptions. Every rclpy node writes /rosout and reads its parameter services'
        requests."""
        seen = bare = 0
        for name, ns in self.get_node_names_and_namespaces():
            if (name, ns) == (self.get_name(), self.get_namespace()):
                continue
            seen += 1
            try:
                writes = self.get_publisher_names_and_types_by_node(name, ns)
                reads = (self.get_subscriber_names_and_types_by_node(name, ns)
                         or self.get_service_names_and_types_by_node(name, ns))
            except Exception:  # noqa: BLE001 - the node left between the calls
                writes = reads = []
            bare += not (writes and reads)
        return seen, bare

    def wait_readers_matched(self, quiet_s: float = DISCOVERY_QUIET_S,
                             timeout_s: float = DISCOVERY_TIMEOUT_S, expect_peers: bool = False
                             ) -> tuple[int, dict[str, int], int]:
        """Wait until every subscription already on the domain matched our publishers and
        discovery has shown nothing new for quiet_s [s], every other node with its endpoints
        (with expect_peers, also until some other node was seen: a loaded machine can take
        longer than quiet_s to answer), and every node known for NODE_SETTLE_S;
        at most timeout_s [s]. Returns (matched subscriptions, topic -> still unmatched,
        other nodes seen)."""
        start = last_change = time.monotonic()
        state = None
        first_seen: dict[tuple[str, str], float] = {}
        while True:
            now = time.monotonic()
            matched = {t: p.get_subscription_count() for t, p in self.pubs.items()}
            pending, (peers, bare) = self.pending_readers(), self.peers()
            if (matched, pending, peers, bare) != state:
                state, last_change = (matched, pending, peers, bare), now
            for node in self.get_node_names_and_namespaces():
                first_seen.setdefault(node, now)
            young = any(now - t < NODE_SETTLE_S for node, t in first_seen.items()
                        if node != (self.get_name(), self.get_namespace()))
            settled = (not pending and not bare and not young and now - last_change >= quiet_s
                       and (peers or not expect_peers))
            if settled or now - start >= timeout_s:
                return sum(matched.values()), pending, peers
            self.serve(0.05)

    def play(self, bags, pace: Pace, on_bag=None, log=print) -> int:
        """Publish every message of ``bags`` (one after another, each on its own timeline)
        on the topics this node has publishers for. Returns the number published. Each bag's
        first frame is acknowledged by every matched reader (bounded) before the rest goes
        out: a reader that matched us later than we matched it would otherwise get frame 0
        only by repair, behind later frames that a depth-1 reader keeps instead."""
        n = 0
        for b in bags:
            if on_bag:
                on_bag(b)
            head, rest = split_first_frame(read_episode(b).messages(list(self.pubs)))
            for part in (head, rest):
                for topic, _, _, data in paced(part, pace, sleep=self.serve):
                    self.pubs[topic].publish(data)
                    n += 1
                    if n % SERVE_EVERY == 0:
                        self.serve(0.0)                # as fast as possible: no waits
                if part is head and not self.flush(ACK_TIMEOUT_S):
                    log(f"{Path(b).name}: frame 0 not acknowledged by every subscriber within "
                        f"{ACK_TIMEOUT_S:g} s; playing on")
        return n

    def flush(self, timeout_s: float) -> bool:
        """Wait (bounded, timeout_s [s] in all) until readers acknowledged what was sent."""
        deadline = time.monotonic() + timeout_s
        ok = True
        for p in self.pubs.values():
            left = max(0.0, deadline - time.monotonic())
            ok = p.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
        return ok


def replay(node: ReplayNode, bags, pace: Pace, topics=None, loop: bool = False,
           wait_s: float = 0.0, log=print, discovery_s: float = DISCOVERY_QUIET_S,
           expect_peers: bool = False) -> tuple[int, float]:
    """Advertise the bags' topics on ``node``; wait for a subscriber on every topic (wait_s
    [s], 0 = not at all), then for the subscribers on the domain to match (discovery quiet
    for discovery_s [s], 0 = not at all; expect_peers: a domain someone asked for, where
    nodes are expected); play once or until interrupted (loop), flush.
    Returns (published, play time [s])."""
    node.advertise(topic_types(bags, topics))
    if wait_s > 0:
        missing = node.wait_subscribers(wait_s)
        if missing:
            log(f"no subscriber after {wait_s:g} s on {', '.join(missing)}; playing anyway")
    if discovery_s > 0:
        log(f"waiting for the subscribers on the domain to match (until discovery is quiet "
            f"for {discovery_s:g} s, at most {DISCOVERY_TIMEOUT_S:g} s)")
        t0 = time.monotonic()
        matched, pending, peers = node.wait_readers_matched(
            discovery_s, max(DISCOVERY_TIMEOUT_S, discovery_s), expect_peers)
        took = time.monotonic() - t0
        if pending:
            log(f"after {took:.1f} s, unmatched subscriptions on "
                f"{', '.join(f'{t} ({n})' for t, n in pending.items())}; playing anyway")
        elif expect_peers and not peers:
            log(f"no other node on the domain after {took:.1f} s; playing anyway")
        else:
            log(f"{matched} subscription(s) of {peers} other node(s) matched after {took:.1f} s")
    n, t0 = 0, time.monotonic()
    while True:
        sent = node.play(bags, pace, on_bag=lambda b: log(f"playing {Path(b).name}"), log=log)
        if sent == 0:
            raise BagError("nothing to replay: the selected topics hold no messages")
        n += sent
        if not loop:
            break
    dt = time.monotonic() - t0
    if not node.flush(ACK_TIMEOUT_S):
        log(f"not every subscriber acknowledged every message within {ACK_TIMEOUT_S:g} s")
    return n, dt


def _play(node) -> None:
    p = declare(node, {"bag": ("", "episode .mcap or campaign folder"),
                       "rate": (1.0, "sim-time speed-up factor"),
                       "max": (False, "as fast as possible"),
                       "loop": (False, "play again and again"),
                       "topics": ("", "comma-separated topics ('' = all)"),
                       "wait_subscribers": (0.0, "[s] wait for a subscriber per topic"),
                       "discovery_s": (DISCOVERY_QUIET_S, "[s] quiet discovery before playing "
                                                          "(0: publish at once)")})
    topics = [t for t in p["topics"].split(",") if t] or None
    n, dt = replay(node, episode_bags(p["bag"]), Pace(None if p["max"] else p["rate"]), topics,
                   p["loop"], p["wait_subscribers"], node.get_logger().info, p["discovery_s"])
    node.get_logger().info(f"replayed {n} messages in {dt:.2f} s")


def main(args=None):
    run_node(ReplayNode, job=_play, args=args)

if __name__ == "__main__":
    main()
