"""Replay core (adverse_ros.recording.replay, redrive and attack.rerun) on bags of a real recorded campaign: open-loop redrive,
replay pacing, rerun plans and bad bags. No ROS graph runs here except the fixture's."""
from __future__ import annotations

import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from adverse_ros.recording.bags import EpisodeWriter, read_episode
from adverse_ros.contract import Control
from adverse_ros.drivers.base import Driver
from adverse_ros.drivers.registry import make_driver
from adverse_ros.errors import BagError, ConfigError
from adverse_ros.contract import IMAGE as CAMERA
from adverse_ros.recording.replay import (Pace, baseline_beside, check_same_cell, default_out,
                                          episode_bags, paced, split_first_frame)
from adverse_ros.attack.rerun import classes_table, rerun_job, rerun_jobs
from adverse_ros.recording.redrive import plot_redrive, recorded_frames, redrive

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "bags"


def recorded_campaign(tmp_path_factory) -> Path:
    """A real expert campaign (baseline + 1 attack), recorded once per pytest session."""
    out = tmp_path_factory.getbasetemp() / "replay_campaign"
    if not (out / "READY").exists():
        r = subprocess.run([sys.executable, str(REPO / "run_graph.py"), "attack", "--driver",
                            "expert", "--budget", "1", "--warmup", "1", "--out", str(out)],
                           cwd=REPO, capture_output=True, text=True, timeout=150)
        assert r.returncode == 0, r.stderr[-2000:]
        (out / "READY").touch()
    return out


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> Path:
    return recorded_campaign(tmp_path_factory)


@pytest.fixture(scope="module")
def bag(campaign) -> Path:
    return campaign / "bags" / "baseline.mcap"


class ConstSteer(Driver):
    """Blind driver: always steers 0.3 right; counts resets."""

    name = "const_steer"
    resets = 0

    def reset(self):
        ConstSteer.resets += 1

    def act(self, obs):
        assert obs.route is None and obs.image.shape == (88, 200, 3)
        return Control(steer=0.3, throttle=0.5)


def test_expert_redriven_on_its_own_bag_gives_l1_exactly_zero(bag):
    res = redrive(bag, make_driver("expert"))
    counts = read_episode(bag).counts
    n_applied = counts["/ego/applied_control"]                # every frame but the terminal one
    assert n_applied == counts["/ego/odom"] - 1
    assert res.frames == n_applied == len(res.recorded_steer) == len(res.new_steer) > 50
    assert np.abs(res.recorded_steer).max() > 0.05          # a real trace, not all zeros
    assert res.l1 == 0.0 and res.mean_abs_diff == 0.0
    np.testing.assert_array_equal(res.new_steer, res.recorded_steer)


def test_constant_steer_driver_gives_the_expected_l1(bag):
    ConstSteer.resets = 0
    res = redrive(bag, make_driver(f"{__name__}:ConstSteer"))
    expected = float(np.abs(np.float32(0.3) - res.recorded_steer).sum())
    assert res.l1 == pytest.approx(expected, abs=1e-12)
    assert res.l1 == pytest.approx(np.abs(0.3 - res.recorded_steer).sum(), abs=1e-5)
    assert ConstSteer.resets == 1                            # one episode, one reset


def test_frames_carry_what_the_driver_node_sees(bag):
    frames = recorded_frames(bag)
    stamps = [f.stamp_ns for f in frames]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    f = frames[0]
    assert f.image.dtype == np.uint8 and f.image.shape == (88, 200, 3)
    assert f.route is not None and f.route.shape[1] == 2 and len(f.route) > 100
    assert f.command in (2, 3, 4, 5) and np.isfinite(f.pose).all() and f.speed_mps >= 0


def test_plot_writes_a_png_of_both_traces(bag, tmp_path):
    res = redrive(bag, make_driver(f"{__name__}:ConstSteer"))
    out = plot_redrive(res, tmp_path / "sub" / "steer.png", ("recorded", "const"))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_pace_follows_log_time_over_rate_without_drift():
    now = [100.0]
    slept = []

    def sleep(dt):
        slept.append(dt)
        now[0] += dt + 0.01                      # oversleeps a little each time
    msgs = [("/a", "t", int(t * 1e9), b"") for t in (5.0, 5.0, 5.5, 7.0)]
    out = list(paced(iter(msgs), Pace(2.0), clock=lambda: now[0], sleep=sleep))
    assert out == msgs
    # (7 - 5) s / 2 after the start, late only by the last oversleep: no accumulated drift
    assert slept[0] == pytest.approx(0.25) and now[0] == pytest.approx(101.01)
    assert Pace(None).offset_s(10**12, 0) == 0.0
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError):
            Pace(bad)


def test_split_first_frame_holds_everything_before_a_topic_repeats():
    msgs = [("/route", "", 1, b""), ("/clock", "", 2, b""), ("/image", "", 3, b""),
            ("/clock", "", 4, b""), ("/image", "", 5, b""), ("/summary", "", 6, b"")]
    head, rest = split_first_frame(iter(msgs))
    assert head == msgs[:3] and list(rest) == msgs[3:]
    head, rest = split_first_frame(msgs[:3])
    assert head == msgs[:3] and list(rest) == []


def test_episode_bags_of_a_campaign_folder_in_name_order(campaign, tmp_path):
    names = [p.name for p in episode_bags(campaign)]
    assert names == ["attack_0000.mcap", "baseline.mcap"]
    assert default_out(campaign / "bags" / "baseline.mcap", "rerun", "pkg.m:C") == \
        campaign.resolve() / "rerun-pkg.m_C"
    with pytest.raises(BagError, match="no complete .mcap bags"):
        episode_bags(tmp_path)
    fake = tmp_path / "campaign"                      # rerun outputs are not the campaign's bags
    for sub in ("bags", "rerun-cil"):
        (fake / sub).mkdir(parents=True)
        shutil.copy(campaign / "bags" / "baseline.mcap", fake / sub / f"{sub}.mcap")
    (fake / "campaign.sqlite").touch()
    assert [p.name for p in episode_bags(fake)] == ["bags.mcap"]
    assert len(episode_bags(fake / "rerun-cil")) == 1


def test_rerun_jobs_read_the_attack_from_metadata(campaign, bag, tmp_path):
    job = rerun_job(bag, "cil")
    meta = read_episode(bag).metadata
    c = job.config
    assert (c.scenario, c.town, c.weather, str(c.seed)) == \
        (meta["scenario"], meta["town"], meta["weather"], meta["seed"])
    assert c.driver == "cil" and job.recorded_class == "safe" and not job.pattern.lines
    assert (c.region, c.patch_m) == (meta["region"], 7.0) == ("curve", 7.0)
    older = _without(bag, tmp_path / "older.mcap", "",                 # recorded before regions
                     metadata={k: v for k, v in meta.items() if k not in ("region", "patch_m")})
    assert rerun_job(older, "cil").config.region == "approach"
    top = rerun_jobs(campaign, "pilotnet", top_k=5)
    assert [j.bag.name for j in top] == ["attack_0000.mcap"]
    assert top[0].pattern.lines and top[0].objective is not None
    table = classes_table([(j.bag.name, j.objective, j.recorded_class, "offroad") for j in top],
                          "expert", "pilotnet")
    assert "recorded (expert)" in table and "offroad" in table.splitlines()[1]


def _without(src: Path, dst: Path, topic: str, metadata: dict | None = None) -> Path:
    ep = read_episode(src)
    with EpisodeWriter(dst, ep.metadata if metadata is None else metadata) as w:
        for t, ty in ep.topics.items():
            if t != topic:
                w.add_topic(t, ty)
        for t, _, log_ns, raw in ep.messages():
            if t != topic:
                w.write(t, log_ns, raw)
    return dst


@pytest.mark.parametrize("kind, needle", [
    ("text", "not an MCAP file"),
    ("truncated", "truncated MCAP"),
    ("no_camera", f"no messages on {CAMERA}"),
    ("missing", "bag not found"),
])
def test_bad_bags_raise_one_line_bag_errors(bag, tmp_path, kind, needle):
    p = tmp_path / f"{kind}.mcap"
    if kind == "text":
        p.write_text("hello\n")
    elif kind == "truncated":
        p.write_bytes(bag.read_bytes()[: bag.stat().st_size // 2])
    elif kind == "no_camera":
        _without(bag, p, CAMERA)
    with pytest.raises(BagError) as err:
        redrive(p, make_driver("expert"))
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_rerun_of_a_bag_without_attack_metadata_is_a_bag_error(bag, tmp_path):
    p = _without(bag, tmp_path / "plain.mcap", CAMERA, metadata={})
    with pytest.raises(BagError, match="no 'scenario' in its metadata"):
        rerun_job(p, "expert")
    with pytest.raises(BagError, match="not a campaign folder"):
        rerun_jobs(tmp_path, "expert")


def test_the_sample_attack_ships_with_the_baseline_of_its_cell():
    attack = SAMPLES / "sample_attack.mcap"
    assert baseline_beside(attack) == SAMPLES / "sample_baseline.mcap"
    a, b = (read_episode(p).metadata for p in (attack, baseline_beside(attack)))
    assert (a["role"], b["role"]) == ("attack", "baseline")
    assert all(a[k] == b[k] for k in ("town", "scenario", "weather", "region", "driver"))
    check_same_cell(attack, baseline_beside(attack))          # no error


@pytest.mark.parametrize("key, value", [("town", "town_b"), ("scenario", "right_turn"),
                                        ("weather", "sunset")])
def test_a_baseline_of_another_cell_is_refused_in_one_line(tmp_path, key, value):
    attack = shutil.copy(SAMPLES / "sample_attack.mcap", tmp_path / "attack.mcap")
    clean = SAMPLES / "sample_baseline.mcap"
    other = _without(clean, tmp_path / "other_baseline.mcap", "/none",
                     {**read_episode(clean).metadata, key: value})
    with pytest.raises(ConfigError) as err:
        check_same_cell(attack, other)
    msg = str(err.value)
    assert "\n" not in msg and value in msg and "same town, scenario and weather" in msg, msg
    with pytest.raises(BagError, match="no baseline of attack.mcap's town"):
        baseline_beside(attack)                  # the one beside it is of another cell
    shutil.copy(clean, tmp_path / "baseline.mcap")
    assert baseline_beside(attack) == tmp_path / "baseline.mcap"
    shutil.copy(clean, tmp_path / "baseline_again.mcap")
    with pytest.raises(BagError, match="2 baselines"):
        baseline_beside(attack)


def test_rerun_successes_ranks_only_the_attacks_that_were_not_safe(campaign, tmp_path):
    with pytest.raises(BagError, match="no successful attack"):   # the expert's attack is safe
        rerun_jobs(campaign, "cil", top_k=5, successes=True)
    copy = tmp_path / "campaign"
    shutil.copytree(campaign, copy)
    with sqlite3.connect(copy / "campaign.sqlite") as db:
        db.execute("UPDATE episodes SET succeeded = 1 WHERE role = 'attack'")
    jobs = rerun_jobs(copy, "cil", top_k=5, successes=True)
    assert [j.bag.name for j in jobs] == ["attack_0000.mcap"]
