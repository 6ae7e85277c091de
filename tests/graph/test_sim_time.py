"""One clock through a real graph (world, expert driver, injector, recorder): every stamp is
sim time, camera info comes with every image under its header, a bag's log times are its
stamps, its channels carry rosbag2's offered QoS, and replay paces it by sim time."""
from __future__ import annotations

import re

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from adverse_ros import contract as ct
from adverse_ros.recording.bags import OFFERED_QOS, message_stamp_ns, read_episode
from adverse_ros.patterns.families import parse_pattern
from adverse_ros.recording.replay import Pace, paced
from conftest import mission, run_graph
from rosio import conversions as conv
from rosio.recorder import Recorder

FRAMES = 30                       # per episode: 3 s of sim time
LATCHED = {ct.ROUTE, ct.CAMERA_INFO, ct.PATTERN, ct.CANVAS, ct.PATCH_MARKER, "/tf_static"}
PATTERN = '{"family": "single_line", "parameters": [10.0, 45.0]}'


def stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """Two recorded episodes in a row: the second one's canvas is painted after the first
    one's frames, so its sim stamp is not 0."""
    out = tmp_path_factory.mktemp("sim_time")
    paths, summaries = [], []
    with mission("expert", injector=True) as (_, node, client):
        recorder = Recorder(node)
        for k in range(2):
            paths.append(out / f"ep{k}.mcap")
            recorder.start(paths[-1], {"episode": k})
            client.paint(conv.pattern_msg(parse_pattern(PATTERN)))
            summaries.append(client.run("straight", "town_a", "clear_noon", 0,
                                        max_frames=FRAMES, timeout_s=120.0))
            recorder.finish(summaries[-1]["frames"])
    return paths, summaries


def test_log_times_are_the_sim_stamps_and_no_stamp_is_wall_clock(bags):
    paths, _ = bags
    firsts = []
    for path in paths:
        msgs = list(read_episode(path).messages())
        stamps = {topic: [] for topic, *_ in msgs}
        for topic, ty, log_ns, raw in msgs:
            s = message_stamp_ns(ty, raw)
            assert s is None or s == log_ns, topic             # log time = its sim stamp
            stamps[topic].append(log_ns)
        end = stamps[ct.SUMMARY][0]                            # the last sim time of the bag
        assert all(0 <= t <= end for ts in stamps.values() for t in ts)   # wall: ~1.8e18 ns
        firsts.append(min(stamps[ct.IMAGE]))
        # The pattern has no stamp: it gets the sim time last seen, before frame 0.
        assert stamps[ct.PATTERN][0] <= firsts[-1]
    canvas = next(stamp(m) for _, _, _, m in read_episode(paths[1]).decoded([ct.CANVAS]))
    assert firsts[0] < canvas <= firsts[1]         # painted at the first episode's last /clock


def test_camera_info_comes_with_every_image_under_its_header(bags):
    for path in bags[0]:
        headers = {ct.IMAGE: [], ct.CAMERA_INFO: []}
        for topic, _, _, msg in read_episode(path).decoded(headers):
            headers[topic].append((stamp(msg), msg.header.frame_id))
        assert len(headers[ct.IMAGE]) == FRAMES
        assert sorted(headers[ct.CAMERA_INFO]) == sorted(headers[ct.IMAGE])


def test_channels_offer_rosbag2_qos_and_latched_topics_read_as_transient_local(bags):
    from rosbags.highlevel import AnyReader

    path = bags[0][0]
    with open(path, "rb") as f:
        channels = make_reader(f).get_summary().channels.values()
        offered = {c.topic: yaml.safe_load(c.metadata[OFFERED_QOS]) for c in channels}
    assert set(offered) == set(read_episode(path).topics)
    for topic, profiles in offered.items():
        (p,) = profiles
        assert (p["reliability"], p["history"]) == ("reliable", "keep_last"), topic
        assert p["durability"] == ("transient_local" if topic in LATCHED else "volatile"), topic
        assert p["deadline"] == {"sec": 9223372036, "nsec": 854775807}    # infinite
    with AnyReader([path]) as reader:                          # a rosbag2 reader agrees
        durable = {c.topic for c in reader.connections
                   if c.ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"}
    assert durable == LATCHED


def test_replay_at_rate_1_takes_the_bags_sim_duration(bags):
    """The second episode (its canvas painted after the first one's frames): on a virtual
    clock every message goes out at its log time (= its sim stamp) from the bag's first,
    the frames 1 / CONTROL_HZ apart; the real replay sends them all and is no quicker than
    that schedule (load only slows it: how much is measured by no test)."""
    path, summary = bags[0][1], bags[1][1]
    ep = read_episode(path)
    sim_s = (ep.end_ns - ep.start_ns) * 1e-9
    assert sim_s >= (summary["frames"] - 1) / ct.CONTROL_HZ   # the frames' sim time at least
    now, sent = [0.0], []

    def sleep(dt):
        now[0] += dt
    for topic, _, log_ns, _ in paced(ep.messages(), Pace(1.0), lambda: now[0], sleep):
        sent.append((topic, log_ns, now[0]))
    assert len(sent) == sum(ep.counts.values())
    for topic, log_ns, at in sent:
        assert at == pytest.approx((log_ns - ep.start_ns) * 1e-9, abs=1e-9), (topic, log_ns, at)
    images = [at for topic, _, at in sent if topic == ct.IMAGE]
    assert len(images) == summary["frames"]
    assert np.diff(images) == pytest.approx(1 / ct.CONTROL_HZ, abs=1e-9)
    assert now[0] == pytest.approx(sim_s, abs=1e-9)
    r = run_graph("replay", str(path), "--rate", "1", "--discovery", "0", timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    m = re.search(r"replayed (\d+) messages from 1 bag\(s\) in ([\d.]+) s", r.stdout)
    assert m and int(m[1]) == len(sent), r.stdout
    # The rest after frame 0 (acknowledged first) is paced from frame 1: the schedule less one
    # frame period; the time is printed to 0.01 s.
    assert float(m[2]) >= sim_s - 1 / ct.CONTROL_HZ - 0.005, (m[2], sim_s)
