"""replay / rerun through real processes: a replayed bag reaches a live subscriber byte for
byte, a rerun records a new bag, bad input fails fast with one line. Every wait is bounded."""
from __future__ import annotations

import hashlib
import json
import re
import select
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from adverse_ros.bags import read_episode
from conftest import REPO, run_graph
from nodes.graph import claim_domain, graph_env

PROBE = '''
import hashlib, json, sys, time
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from nodes.recorder import TOPICS

out, expected, timeout = sys.argv[1], json.loads(sys.argv[2]), float(sys.argv[3])
rclpy.init()
node = rclpy.create_node("replay_probe")
got = {t: [] for t in TOPICS}
for topic, (cls, prof) in TOPICS.items():
    q = QoSProfile(depth=5000, history=HistoryPolicy.KEEP_LAST,
                   reliability=ReliabilityPolicy.RELIABLE, durability=prof.durability)
    node.create_subscription(cls, topic, lambda raw, t=topic: got[t].append(
        hashlib.sha256(raw).hexdigest()), q, raw=True)
print("ready", flush=True)
deadline = time.monotonic() + timeout
while time.monotonic() < deadline and any(len(got[t]) < n for t, n in expected.items()):
    rclpy.spin_once(node, timeout_sec=0.05)
json.dump(got, open(out, "w"))
node.destroy_node()
rclpy.try_shutdown()
'''


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> Path:
    """The expert campaign of tests/test_replay.py (same folder: recorded once per session)."""
    out = tmp_path_factory.getbasetemp() / "replay_campaign"
    if not (out / "READY").exists():
        r = run_graph("attack", "--driver", "expert", "--budget", "1", "--warmup", "1",
                      "--out", str(out), timeout=150)
        assert r.returncode == 0, r.stderr[-2000:]
        (out / "READY").touch()
    return out


@pytest.fixture
def domain_env(monkeypatch):
    """A private ROS domain (lock held for the test) and the env of a graph on it."""
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    domain, lock = claim_domain()
    yield graph_env(domain, Path(tempfile.mkdtemp(prefix="adverse_ros_logs_")))
    if lock is not None:
        lock.close()


def _hashes(bag: Path) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for topic, _, _, raw in read_episode(bag).messages():
        out.setdefault(topic, []).append(hashlib.sha256(raw).hexdigest())
    return out


def test_replay_reaches_a_live_subscriber_byte_for_byte_at_rate(campaign, domain_env, tmp_path):
    bag = campaign / "bags" / "baseline.mcap"
    ep = read_episode(bag)
    (tmp_path / "probe.py").write_text(PROBE)
    probe = subprocess.Popen([sys.executable, str(tmp_path / "probe.py"), str(tmp_path / "got.json"),
                              json.dumps(ep.counts), "40"], cwd=REPO, env=domain_env,
                             stdout=subprocess.PIPE, text=True)
    try:
        ready, _, _ = select.select([probe.stdout], [], [], 30)
        assert ready and probe.stdout.readline().strip() == "ready"
        r = subprocess.run([sys.executable, str(REPO / "run_graph.py"), "replay", str(bag),
                            "--rate", "2", "--wait-subscribers", "20"], cwd=REPO, env=domain_env,
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        probe.wait(timeout=45)
    finally:
        if probe.poll() is None:
            probe.kill()
            probe.wait()
    assert f"ROS_DOMAIN_ID={domain_env['ROS_DOMAIN_ID']}" in r.stderr
    got = json.loads((tmp_path / "got.json").read_text())
    want = _hashes(bag)
    assert {t: len(v) for t, v in got.items() if v} == ep.counts
    assert all(got[t] == want[t] for t in want)                 # same payloads, same order
    played = float(re.search(r"in ([\d.]+) s", r.stdout).group(1))
    assert played >= 0.95 * (ep.end_ns - ep.start_ns) * 1e-9 / 2   # paced by log time / rate


def test_rerun_of_an_expert_bag_with_the_expert_reproduces_it(campaign, tmp_path):
    bag = campaign / "bags" / "baseline.mcap"
    r = run_graph("rerun", str(bag), "--driver", "expert", "--out", str(tmp_path), timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    new = tmp_path / "baseline.mcap"
    assert new.is_file()
    head, row = r.stdout.splitlines()[:2]
    assert "recorded (expert)" in head and "new (expert)" in head
    assert row.split()[0] == "baseline.mcap" and row.split()[-2:] == ["safe", "safe"]

    def summary(p):
        return next(m for _, _, _, m in read_episode(p).decoded(["/ego/episode_summary"]))
    assert summary(new).trajectory_sha256 == summary(bag).trajectory_sha256   # deterministic
    assert read_episode(new).metadata["rerun_of"] == str(bag)


@pytest.mark.parametrize("args, code, needle", [
    (["replay", "{text}"], 1, "not an MCAP file"),
    (["replay", "{bag}", "--rate", "0"], 2, "rate must be a number > 0"),
    (["redrive", "{bag}", "--driver", "banana"], 2, "valid drivers"),
    (["rerun", "{truncated}", "--driver", "expert"], 1, "truncated MCAP"),
])
def test_bad_input_gets_one_line_and_a_nonzero_exit(campaign, tmp_path, args, code, needle):
    bag = campaign / "bags" / "baseline.mcap"
    (tmp_path / "notes.mcap").write_text("not a bag\n")
    (tmp_path / "cut.mcap").write_bytes(bag.read_bytes()[:100_000])
    paths = {"text": tmp_path / "notes.mcap", "bag": bag, "truncated": tmp_path / "cut.mcap"}
    r = run_graph(*[a.format(**paths) for a in args], timeout=30)
    assert r.returncode == code
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
