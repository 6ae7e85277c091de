"""replay / rerun through real processes: a replayed bag reaches a live subscriber byte for
byte, a rerun records a new bag, bad input fails fast with one line. Every wait is bounded."""
from __future__ import annotations

import hashlib
import json
import re
import select
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from adverse_ros.recording.bags import message_stamp_ns, read_episode
from adverse_ros.contract import CONTROL_HZ, IMAGE
from adverse_ros.recording.replay import Pace, paced
from conftest import REPO, run_graph
from rosio.hops import read_hops
from cli.launcher import claim_domain, graph_env

CONTROL = "/ego/control"
PROBE = '''
import hashlib, json, sys, time
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosio.topics import RECORDED as TOPICS

out, expected, timeout = sys.argv[1], json.loads(sys.argv[2]), float(sys.argv[3])
rclpy.init()
node = rclpy.create_node("replay_probe")
got = {t: [] for t in expected}
subs = {}
for topic in expected:
    cls, prof = TOPICS[topic]
    q = QoSProfile(depth=5000, history=HistoryPolicy.KEEP_LAST,
                   reliability=ReliabilityPolicy.RELIABLE, durability=prof.durability)
    subs[topic] = node.create_subscription(cls, topic, lambda raw, t=topic: got[t].append(
        hashlib.sha256(raw).hexdigest()), q, raw=True)
deadline = time.monotonic() + timeout
for topic in sys.argv[4:]:              # publishers that must be matched before "ready"
    while subs[topic].get_publisher_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    # Matching is two-way: the writer sends to us only once it has matched us in turn, which
    # we cannot see; under load the 0.3 s once given lost the first control.
    time.sleep(2.0)
print("ready", flush=True)
last = None                             # stop at the counts, or 6 s after the last message
while time.monotonic() < deadline and any(len(got[t]) < n for t, n in expected.items()):
    before = sum(map(len, got.values()))
    rclpy.spin_once(node, timeout_sec=0.05)
    if sum(map(len, got.values())) > before:
        last = time.monotonic()
    elif last is not None and time.monotonic() - last > 6.0:
        break
with open(out, "w") as f:
    json.dump(got, f)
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


def _run_probe(tmp_path, env, expected: dict, *publishers: str) -> subprocess.Popen:
    """The probe subscriber, started and ready (bounded) before this returns."""
    (tmp_path / "probe.py").write_text(PROBE)
    probe = subprocess.Popen([sys.executable, "-X", "faulthandler", str(tmp_path / "probe.py"),
                              str(tmp_path / "got.json"),
                              json.dumps(expected), "40", *publishers], cwd=REPO, env=env,
                             stdout=subprocess.PIPE, text=True)
    ready, _, _ = select.select([probe.stdout], [], [], 40)
    if not ready or probe.stdout.readline().strip() != "ready":
        probe.kill()
        pytest.fail("probe subscriber did not come up within 40 s")
    return probe


def _replay(bag: Path, env, *args: str, wait: tuple = ("--wait-subscribers", "20")
            ) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(REPO / "run_graph.py"), "replay", str(bag), *args,
                           *wait], cwd=REPO, env=env, capture_output=True, text=True, timeout=60)


def _finish(proc: subprocess.Popen, timeout_s: float = 45) -> None:
    """Wait (bounded) for ``proc``; one still running is aborted first, so a process run
    with ``-X faulthandler`` prints where it hung (the test's captured stderr)."""
    try:
        proc.wait(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGABRT)
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def test_replay_reaches_a_live_subscriber_byte_for_byte_at_rate(campaign, domain_env, tmp_path):
    bag = campaign / "bags" / "baseline.mcap"
    ep = read_episode(bag)
    probe = _run_probe(tmp_path, domain_env, ep.counts)
    try:
        r = _replay(bag, domain_env, "--rate", "2")
        assert r.returncode == 0, r.stderr
    finally:
        _finish(probe)
    assert f"ROS_DOMAIN_ID={domain_env['ROS_DOMAIN_ID']}" in r.stderr
    got = json.loads((tmp_path / "got.json").read_text())
    want = _hashes(bag)
    assert {t: len(v) for t, v in got.items()} == ep.counts
    assert all(got[t] == want[t] for t in want)                 # same payloads, same order
    played = float(re.search(r"in ([\d.]+) s", r.stdout).group(1))
    assert played >= 0.95 * (ep.end_ns - ep.start_ns) * 1e-9 / 2   # paced by log time / rate


def test_the_sample_baseline_replays_at_rate_1_in_its_sim_duration():
    """Paced by the stamps (sim time; older bags logged theirs at wall clock): on a virtual
    clock each message goes out exactly at its stamp over the rate, and the bag's schedule is
    its sim duration. The real replay sends every message and cannot be quicker than that
    schedule; load only makes it slower, so how much slower is measured by no test."""
    bag = REPO / "bags" / "sample_baseline.mcap"
    ep = read_episode(bag)
    total = sum(ep.counts.values())
    images = [log for topic, _, log, _ in ep.messages() if topic == IMAGE]
    assert images[0] == 0 and len(images) == ep.counts[IMAGE] == 88
    for rate in (1.0, 2.0):
        now, sent = [0.0], []

        def sleep(dt):
            now[0] += dt
        for topic, msgtype, log_ns, data in paced(ep.messages(), Pace(rate), lambda: now[0],
                                                  sleep):
            sent.append((topic, message_stamp_ns(msgtype, data), now[0]))
        assert len(sent) == total
        assert [t for t, s, _ in sent if s is None] == ["/attack/pattern"]   # the stampless one
        assert sent[0] == ("/attack/pattern", None, 0.0)                     # goes out first
        for topic, stamp, at in sent[1:]:
            assert at == pytest.approx(stamp * 1e-9 / rate, abs=1e-9), (topic, stamp, at)
        assert [at for t, _, at in sent if t == IMAGE] == pytest.approx(
            [k / CONTROL_HZ / rate for k in range(88)], abs=1e-9)          # 10 frames/s at 1
        assert now[0] == pytest.approx((ep.end_ns - ep.start_ns) * 1e-9 / rate, abs=1e-9)
    sim_s = (ep.end_ns - ep.start_ns) * 1e-9
    r = run_graph("replay", str(bag), "--rate", "1", "--discovery", "0", timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    m = re.search(r"replayed (\d+) messages from 1 bag\(s\) in ([\d.]+) s", r.stdout)
    assert m and int(m[1]) == total, r.stdout
    # The rest after frame 0 (acknowledged first) is paced from frame 1: the schedule less one
    # frame period; the time is printed to 0.01 s.
    assert float(m[2]) >= sim_s - 1 / CONTROL_HZ - 0.005, (m[2], sim_s)


PARAM_PROBE = '''
import sys, time
import rclpy
from rcl_interfaces.srv import GetParameters
rclpy.init()
node = rclpy.create_node("param_probe")
client = node.create_client(GetParameters, "/replay/get_parameters")
ok = client.wait_for_service(timeout_sec=40)
answer = None
if ok:
    future = client.call_async(GetParameters.Request(names=["use_sim_time"]))
    rclpy.spin_until_future_complete(node, future, timeout_sec=20)
    answer = future.result()
print("answered" if answer is not None and len(answer.values) == 1 else "no answer", flush=True)
'''


# A script's background job starts with SIGINT ignored, and so does all it spawns (the
# suite under bench/under_load.sh: this test's replay never saw its Ctrl-C, 3 runs of 3);
# a terminal's Ctrl-C meets Python's own handler, so the player starts with that.
AT_A_TERMINAL = ("import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler);"
                 " sys.argv = sys.argv[1:]; runpy.run_path(sys.argv[0], run_name='__main__')")


def test_replay_answers_the_parameter_services_while_it_plays(domain_env, tmp_path):
    bag = REPO / "bags" / "sample_baseline.mcap"
    (tmp_path / "param_probe.py").write_text(PARAM_PROBE)
    player = subprocess.Popen([sys.executable, "-c", AT_A_TERMINAL, str(REPO / "run_graph.py"),
                               "replay", str(bag), "--rate", "0.5", "--loop"], cwd=REPO,
                              env=domain_env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True)
    try:
        probe = subprocess.run([sys.executable, str(tmp_path / "param_probe.py")], cwd=REPO,
                               env=domain_env, capture_output=True, text=True, timeout=90)
        assert player.poll() is None, player.stderr.read()[-1000:]      # still playing
    finally:
        player.send_signal(signal.SIGINT)
        try:
            _finish(player)                 # 45 s: a replay graph stopping on a loaded machine
        except subprocess.TimeoutExpired:
            pytest.fail(f"replay still running 45 s after Ctrl-C: {player.stderr.read()[-1000:]}")
    assert probe.stdout.strip() == "answered", probe.stderr[-1000:]
    assert player.returncode == 130                 # Ctrl-C of a looping replay: stopped


def test_replay_waits_by_default_until_a_running_subscriber_matched_so_it_gets_everything(
        campaign, domain_env, tmp_path):
    """No --wait-subscribers: the probe is already on the domain, and replay must not
    publish before its publishers matched it (without the wait, seen here: 1 of 89 camera
    frames lost; under load, all 92 frames of every topic, or none)."""
    bag = campaign / "bags" / "baseline.mcap"
    ep = read_episode(bag)
    probe = _run_probe(tmp_path, domain_env, ep.counts)
    try:
        r = _replay(bag, domain_env, "--rate", "2", wait=())
        assert r.returncode == 0, r.stderr
    finally:
        _finish(probe)
    assert "waiting for the subscribers on the domain to match" in r.stderr
    assert re.search(r"[1-9]\d* subscription\(s\) of [1-9]\d* other node\(s\) matched after",
                     r.stderr), r.stderr
    got = json.loads((tmp_path / "got.json").read_text())
    assert {t: len(v) for t, v in got.items()} == ep.counts
    assert all(got[t] == h for t, h in _hashes(bag).items())


def test_a_live_driver_node_fed_by_replay_answers_as_recorded(campaign, domain_env, tmp_path):
    """The expert driver node sees the replayed episode as it happened: its controls are
    byte-identical to the recorded ones, in order. Replay acknowledges the latched topics and
    frame 0 before going on, then does not wait for a slow reader (neither does ros2 bag
    play), and ROS orders nothing across topics: on a loaded machine a driver may miss a
    depth-1 image, get a frame's parts in another order than the world sent them, or the
    probe may match the driver's writer after its first answer. Seen on a loaded 2-core CI
    machine: the probe without frame 0's answer, and one answer of 77 that matched no
    recorded control. So: nearly all answers came, nearly all are recorded ones in the
    recorded order, and the driver's own hop log shows it acted on nearly every frame."""
    bag = campaign / "bags" / "attack_0000.mcap"
    ep = read_episode(bag)
    n = ep.counts[CONTROL]
    hops = tmp_path / "driver_hops.txt"
    driver = subprocess.Popen([sys.executable, "-m", "nodes.driver_node", "--ros-args", "-p",
                               "driver:=expert", "-p", "use_sim_time:=true", "-p",
                               f"hop_log:={hops}"], cwd=REPO,
                              env=domain_env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        probe = _run_probe(tmp_path, domain_env, {CONTROL: n}, CONTROL)
        try:
            # Paced by sim time: rate 1 is 10 frames/s, as simulated.
            r = _replay(bag, domain_env, "--rate", "1", "--topics", "/clock", "/ego/route",
                        "/ego/odom", "/ego/route_command", "/ego/camera/image_raw")
            assert r.returncode == 0, r.stderr
        finally:
            _finish(probe)
    finally:
        driver.send_signal(signal.SIGINT)
        _finish(driver, 10)
    assert "frame 0 not acknowledged" not in r.stderr, r.stderr
    acted = sum("acted" in events for events in read_hops(hops).values())
    assert acted >= 0.8 * n, (acted, n)
    got, want = json.loads((tmp_path / "got.json").read_text())[CONTROL], _hashes(bag)[CONTROL]
    index = [want.index(h) if h in want else -1 for h in got]
    matched = [i for i in index if i >= 0]
    assert len(matched) >= 0.8 * n, index                   # the recorded bytes ...
    assert matched == sorted(set(matched)), index            # ... in the recorded order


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
