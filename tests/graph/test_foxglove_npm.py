"""Foxglove's own npm libraries against our live stream and our bags (tests/js/, installed by
`make install`): @foxglove/ws-protocol's client subscribes to every channel the bridge
advertises during a drive and decodes every message with @foxglove/rosmsg2-serialization
from the advertised schema; @mcap/core (zstd through @foxglove/wasm-zstd) reads our bags.

Counts are checked message for message: the live stream of an episode against the bag the
project's recorder wrote of the same episode (counted with the mcap package), and the npm
bag reader against the project's Python bag reader (adverse_ros.recording.bags)."""
import dataclasses
import hashlib
import json
import queue
import shutil
import socket
import subprocess
import threading
import time
from collections import Counter

import numpy as np
import pytest
from mcap.reader import make_reader

from adverse_msgs.msg import AttackPattern
from adverse_ros.contract import (APPLIED_CONTROL, CLOCK, CONTROL, IMAGE, PER_FRAME_TOPICS,
                                  SUMMARY)
from adverse_ros.recording.bags import read_episode
from conftest import REPO, mission
from rosio.recorder import Recorder
from rosio.topics import RECORDED

JS = REPO / "tests" / "js"
NODE = shutil.which("node")
WARMUP_S = 60.0        # bound on the bridge's matching (short warm-up drives)
PATTERN = AttackPattern(family="two_lines", parameters=[70.0, 30.0, 140.0, 55.0])
SCENARIO = ("straight", "town_a", "clear_noon", 0)
WARMED = (*PER_FRAME_TOPICS, APPLIED_CONTROL, CONTROL)   # forwarded before the checked drive


def node_script(name: str) -> list[str]:
    """The command line of one of tests/js's scripts; they need `make install`'s npm ci."""
    assert NODE, "node (Node.js 20) is not on PATH"
    missing = [p for p in ("@foxglove/ws-protocol", "@foxglove/rosmsg2-serialization",
                           "@mcap/core", "@foxglove/wasm-zstd")
               if not (JS / "node_modules" / p / "package.json").is_file()]
    assert not missing, f"{missing} not in tests/js/node_modules: run `make install`"
    return [NODE, str(JS / name)]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def read_bag_js(bag, messages: bool = False) -> dict:
    """tests/js/read_bag.mjs's report of ``bag``."""
    r = subprocess.run([*node_script("read_bag.mjs"), str(bag), *(["--messages"] * messages)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout)


def mcap_counts(bag) -> dict[str, int]:
    """Messages per topic of ``bag``, every message read with the mcap package (a channel
    without messages counts 0)."""
    with open(bag, "rb") as f:
        reader = make_reader(f)
        counts = {ch.topic: 0 for ch in reader.get_summary().channels.values()}
        for _, channel, _ in reader.iter_messages():
            counts[channel.topic] += 1
    return counts


class LiveClient:
    """tests/js/live_client.mjs in a process, its JSON lines read by a thread (every wait
    bounded)."""

    def __init__(self, port: int):
        self.proc = subprocess.Popen(
            [*node_script("live_client.mjs"), f"ws://127.0.0.1:{port}", "--stdin", "--messages",
             "--timeout", "300"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, cwd=REPO)
        self.lines: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(json.loads(line))
        self.lines.put(None)                       # the process closed its stdout

    def next(self, timeout_s: float, guard=lambda: None) -> dict | None:
        """The next JSON line, or None after timeout_s (raises if the client exited)."""
        deadline = time.monotonic() + timeout_s
        while True:
            guard()
            try:
                line = self.lines.get(timeout=min(0.5, max(deadline - time.monotonic(), 0.01)))
            except queue.Empty:
                if time.monotonic() >= deadline:
                    return None
                continue
            if line is None:
                raise AssertionError(f"live client exited: rc {self.proc.wait(5)}, "
                                     f"{self.proc.stderr.read()[-2000:]}")
            assert "error" not in line, line
            return line

    def wait_for(self, event: str, timeout_s: float, guard=lambda: None) -> dict | None:
        """The next line of ``event`` (others skipped), or None after timeout_s."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            line = self.next(left, guard)
            if line is not None and line.get("event") == event:
                return line
        return None

    def send(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def report(self, timeout_s: float = 30.0) -> dict:
        """Close stdin: the client prints its report (the line without an event) and exits."""
        self.proc.stdin.close()
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            line = self.next(left)
            if line is not None and "event" not in line:
                assert self.proc.wait(timeout=10) == 0
                return line
        raise AssertionError(f"no report from the live client in {timeout_s} s")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)


def stamp_ns(msg: dict) -> int:
    return msg["header"]["stamp"]["sec"] * 10**9 + msg["header"]["stamp"]["nanosec"]


def check_controls(images: list[dict], controls: list[dict]) -> None:
    """The driver's controls are stamped with the image they answer: every stepped frame (all
    but the last) has one, and a control stamped otherwise is the previous episode's last
    answer, arrived after the recording started (stamped before the first frame)."""
    image_stamps = [stamp_ns(m) for m in images]
    assert image_stamps == sorted(set(image_stamps))
    stamps = {stamp_ns(c) for c in controls}
    assert set(image_stamps[:-1]) <= stamps, "a stepped frame without its control"
    stray = {s for s in stamps if s not in image_stamps}
    assert all(s < image_stamps[0] for s in stray), (stray, image_stamps[0])
    for c in controls:
        assert -1 <= c["steer"] <= 1 and 0 <= c["throttle"] <= 1 and 0 <= c["brake"] <= 1, c


def test_npm_live_client_gets_every_message_the_world_sends_in_a_drive(tmp_path):
    """Live counts per topic equal the recorded bag's of the same episode for the 14 topics
    the world and the injector publish (a pattern is painted, so the attack topics carry
    messages too), and every message the client decoded equals the bag's; the driver's
    controls too, but for the races at the episode's two ends (see below)."""
    port, bag = free_port(), tmp_path / "drive.mcap"
    with mission("expert", injector=True) as (graph, node, client):
        graph.start("foxglove_bridge_node", port=port)
        live = LiveClient(port)
        try:
            # Subscribed to every topic the bridge serves (bounded: the bridge is starting).
            subscribed = set()
            while not set(RECORDED) <= subscribed:
                line = live.wait_for("subscribed", 60, graph.check)
                assert line, f"the bridge advertised only {sorted(subscribed)} in 60 s"
                subscribed = set(line["topics"])
            # Short drives until the bridge forwards every per-frame topic: frames published
            # before its readers matched the world's writers are lost by design (see
            # test_foxglove.py); the episode after that is the one checked.
            deadline = time.monotonic() + WARMUP_S
            while True:
                client.run(*SCENARIO, max_frames=10)
                seen = live.wait_for("summary", 10, graph.check)
                if seen and all(seen["counts"].get(t) for t in WARMED):
                    break
                assert time.monotonic() < deadline, f"bridge forwarded {seen} in {WARMUP_S} s"
            live.send("mark")
            assert live.wait_for("marked", 10, graph.check)
            # The checked episode, recorded as `drive --pattern ... --record` records one.
            recorder = Recorder(node)
            recorder.start(bag, {"role": "drive", "scenario": SCENARIO[0], "town": SCENARIO[1],
                                 "weather": SCENARIO[2], "seed": SCENARIO[3], "driver": "expert"})
            client.paint(PATTERN)
            summary = client.run(*SCENARIO)
            recorder.finish(summary["frames"])
            live.wait_for("summary", 20, graph.check)     # (after the mark: this episode's)
            time.sleep(1.0)                  # the other topics' last messages, if still on the way
            report = live.report()
        finally:
            live.close()

    expected = mcap_counts(bag)
    frames = summary["frames"]
    # The bag is the whole episode: one message per frame on each per-frame topic, an applied
    # control for every stepped frame, one summary, the pattern and canvas painted once.
    assert frames > 20 and {t: expected[t] for t in PER_FRAME_TOPICS} == dict.fromkeys(
        PER_FRAME_TOPICS, frames), (frames, expected)
    assert expected[APPLIED_CONTROL] == frames - 1 and expected[SUMMARY] == 1, expected
    assert set(expected) == set(RECORDED) and all(expected.values()), expected
    # What the live client counted, topic by topic, is what the world sent. The driver's
    # /ego/control is checked below: its answer to the last frame (never stepped) races the
    # recorder's closing of the bag, as one left from the episode before races its start.
    got = {t: n for t, n in report["counts"].items() if t != CONTROL}
    assert got == {t: n for t, n in expected.items() if t != CONTROL}, {
        t: (got.get(t), n) for t, n in expected.items() if t != CONTROL and got.get(t) != n}

    # Foxglove's view of the server: subprotocol, capabilities, channels as in the bag.
    assert report["subprotocol"] == "foxglove.sdk.v1", report["subprotocol"]
    assert report["server"]["name"] == "adverse_ros" and "time" in report["server"]["capabilities"]
    stored = read_bag_js(bag, messages=True)
    for topic, ch in report["channels"].items():
        assert (ch["encoding"], ch["schemaEncoding"]) == ("cdr", "ros2msg"), (topic, ch)
        assert (ch["schemaName"], ch["schemaSha256"]) == (
            stored["topics"][topic]["schemaName"], stored["topics"][topic]["schemaSha256"]), topic
    # Every message decoded from the advertised schema, nothing left over but CDR padding,
    # and each one, field by field, the message the bag holds.
    for topic, t in report["topics"].items():
        assert t["decodeErrors"] == 0 and t["maxTrailingBytes"] < 4, (topic, t)
        live_msgs = Counter(json.dumps(m["msg"], sort_keys=True)
                            for m in report["messages"].get(topic, []))
        bag_msgs = Counter(json.dumps(m["msg"], sort_keys=True) for m in stored["messages"][topic])
        if topic == CONTROL:
            assert not bag_msgs - live_msgs, "a control in the bag never reached the live client"
        else:
            assert live_msgs == bag_msgs, f"{topic}: live messages differ from the bag's"

    # The decoded camera and controls: 200x88 rgb8; each control stamped with its image's stamp.
    assert report["image"] == {"width": 200, "height": 88, "encoding": "rgb8", "step": 600}
    images = [m["msg"] for m in report["messages"][IMAGE]]
    assert all((m["width"], m["height"], m["encoding"], m["data"]["len"]) ==
               (200, 88, "rgb8", 200 * 88 * 3) for m in images)
    controls = [m["msg"] for m in report["messages"][CONTROL]]
    assert report["control"] == controls[0]
    check_controls(images, controls)
    # Live, the driver's controls are the bag's but for those two races (the last frame's
    # answer, and one stamped before the first frame).
    image_stamps = [stamp_ns(m) for m in images]
    extra = Counter(stamp_ns(c) for c in controls) - Counter(
        stamp_ns(m["msg"]) for m in stored["messages"][CONTROL])
    assert all(s == image_stamps[-1] or s < image_stamps[0] for s in extra), extra
    assert report["counts"][CONTROL] == expected[CONTROL] + extra.total()
    assert [s["frames"] for s in report["summaries"]] == [frames]
    # The Time capability: one time message per /clock stamp, in order, the last one last.
    clock = [int(s) for s in report["topics"][CLOCK]["stamps"]]
    assert report["time"]["count"] == len(clock) == frames and report["time"]["monotonic"]
    assert int(report["time"]["last"]) == max(clock)


def plain(value):
    """A rosbags-decoded message in read_bag.mjs's form: fields by name (constants left out),
    arrays as their length and the sha256 of their little-endian bytes."""
    if isinstance(value, np.ndarray):
        le = value.astype(value.dtype.newbyteorder("<"), copy=False)
        return {"len": int(value.size), "sha256": hashlib.sha256(le.tobytes()).hexdigest()}
    if dataclasses.is_dataclass(value):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if not f.name.startswith("__") and not f.name.isupper()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value.item() if isinstance(value, np.generic) else value


@pytest.mark.parametrize("name", ["sample_attack.mcap", "sample_baseline.mcap"])
def test_mcap_core_reads_our_bags_as_the_python_reader_does(name):
    """Per-topic counts, schema names and metadata of @mcap/core's reading equal the Python
    reader's; every message decodes with rosmsg2-serialization to what rosbags decodes."""
    bag = REPO / "bags" / name
    ep = read_episode(bag)
    js = read_bag_js(bag, messages=True)
    assert (js["profile"], js["library"]) == ("ros2", "adverse_ros")
    assert set(js["chunks"]) == {"zstd"}, js["chunks"]        # decompressed by wasm-zstd
    # Counts: every message iterated by @mcap/core, per topic, as the Python reader counts.
    counts = {t: v["count"] for t, v in js["topics"].items()}
    assert counts == ep.counts, (counts, ep.counts)
    assert js["statisticsCounts"] == ep.counts
    assert {t: v["schemaName"] for t, v in js["topics"].items()} == ep.topics
    assert js["metadata"]["adverse_ros.episode"] == ep.metadata
    for topic, t in js["topics"].items():
        assert (t["schemaEncoding"], t["messageEncoding"]) == ("ros2msg", "cdr"), topic
        assert t["decodeErrors"] == 0 and t["maxTrailingBytes"] < 4, (topic, t)
    # Decoded fields: each message, field by field, what the project's reader decodes.
    decoded: dict[str, list] = {}
    for topic, _, _, msg in ep.decoded():
        decoded.setdefault(topic, []).append(plain(msg))
    for topic, msgs in js["messages"].items():
        assert [m["msg"] for m in msgs] == decoded.get(topic, []), f"{topic} decodes differently"

    # The episode as the contract has it: 200x88 rgb8 frames, one summary whose frame count is
    # the number of images, an applied control for every stepped frame, stamped as its image;
    # each control stamped with an image's stamp (one left from before the first frame, the
    # previous episode's last answer, is recorded too).
    images = [m["msg"] for m in js["messages"][IMAGE]]
    assert all((m["width"], m["height"], m["encoding"], m["step"]) == (200, 88, "rgb8", 600)
               for m in images)
    (summary,) = [m["msg"] for m in js["messages"][SUMMARY]]
    assert summary["frames"] == len(images) == ep.counts[CLOCK]
    applied = [stamp_ns(m["msg"]) for m in js["messages"][APPLIED_CONTROL]]
    assert applied == [stamp_ns(m) for m in images][:-1]
    check_controls(images, [m["msg"] for m in js["messages"][CONTROL]])
