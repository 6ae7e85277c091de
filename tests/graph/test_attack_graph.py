"""Pattern injector and attack campaigns through the real graph (expert driver: fast and
deterministic, so the baseline and attack trajectories are identical and images comparable)."""
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np

from adverse_ros.attack.config import AttackConfig
from adverse_ros.recording.bags import read_episode
from adverse_ros.patterns.families import Pattern, load_pattern
from adverse_ros.reports import camera_frames
from conftest import REPO, mission, run_graph
from rosio.episode_runner import RosEpisodeRunner

EXPECTED_TOPICS = {"/clock", "/ego/camera/image_raw", "/ego/camera/camera_info", "/ego/odom",
                   "/ego/route_command", "/ego/route", "/ego/infractions", "/ego/control",
                   "/ego/applied_control", "/ego/episode_summary", "/tf", "/tf_static",
                   "/attack/pattern", "/attack/decal_canvas", "/attack/patch_marker"}


def test_injector_paints_the_road_and_clearing_restores_the_baseline_bit_for_bit(tmp_path):
    cfg = AttackConfig(scenario="straight", driver="expert")
    with mission("expert", injector=True) as (graph, node, _):
        runner = RosEpisodeRunner(node, cfg, graph.check)
        pattern = load_pattern(REPO / "patterns" / "double_line.json")
        for name, p in (("clean", None), ("painted", pattern), ("cleared", None)):
            runner.run(p or Pattern.empty(), tmp_path / f"{name}.mcap", {"name": name})
    clean, seen = camera_frames(tmp_path / "clean.mcap")
    painted, _ = camera_frames(tmp_path / "painted.mcap")
    cleared, _ = camera_frames(tmp_path / "cleared.mcap")
    assert len(clean) == len(painted) == len(cleared) > 60
    changed = np.array([(a != b).any() for a, b in zip(clean, painted)])
    seen = np.array(seen)
    assert changed[seen].sum() >= 0.8 * seen.sum()       # visible where the decal is in view
    assert not changed[~seen][-10:].any()                # and not once it is behind the car
    assert all(np.array_equal(a, b) for a, b in zip(clean, cleared))


def test_three_episode_campaign_writes_four_complete_bags(tmp_path):
    out = tmp_path / "camp"
    r = run_graph("attack", "--driver", "expert", "--scenario", "right_turn", "--optimizer",
                  "random", "--budget", "3", "--region", "curve_entry", "--patch-m", "9",
                  "--out", str(out), timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "% of episodes" in r.stdout
    bags = sorted(p.name for p in (out / "bags").glob("*.mcap"))
    assert bags == ["attack_0000.mcap", "attack_0001.mcap", "attack_0002.mcap", "baseline.mcap"]
    for name in bags:
        ep = read_episode(out / "bags" / name)
        assert set(ep.topics) == EXPECTED_TOPICS
        frames = ep.counts["/ego/camera/image_raw"]
        assert frames > 60
        for topic in ("/clock", "/ego/odom", "/ego/route_command", "/ego/infractions",
                      "/ego/camera/camera_info", "/tf"):
            assert ep.counts[topic] == frames, topic
        assert ep.counts["/ego/applied_control"] == frames - 1     # the last frame is not stepped
        # The driver's own answers are recorded, not waited for: the last may come too late.
        assert ep.counts["/ego/control"] >= frames - 1
        for topic in ("/ego/episode_summary", "/ego/route", "/attack/pattern",
                      "/attack/decal_canvas", "/attack/patch_marker", "/tf_static"):
            assert ep.counts[topic] == 1, topic
        assert ep.metadata["scenario"] == "right_turn"
        assert (ep.metadata["region"], ep.metadata["patch_m"]) == ("curve_entry", "9.0")
    # rosbags decodes the custom types from the schemas in the file
    summary = next(read_episode(out / "bags" / "attack_0001.mcap").decoded(["/ego/episode_summary"]))
    assert summary[3].scenario == "right_turn" and summary[3].frames == frames
    assert (summary[3].region, summary[3].patch_m, summary[3].route_exit_arm) == \
        ("curve_entry", 9.0, "")                      # the goal's region reached the world
    assert (out / "best_attack_view.png").stat().st_size > 1000
    assert (out / "trajectories.png").stat().st_size > 1000
    assert f"report: {out / 'report' / 'report.html'}" in r.stdout     # written at the end
    # Table III of the 3 attacks: the expert drives by ground truth, so every one is safe
    assert "| safe | 3 / 3 | 100.0 |" in (out / "report" / "summary.md").read_text()


def _rows(out):
    with sqlite3.connect(out / "campaign.sqlite") as db:
        return db.execute('SELECT "index", parameters FROM episodes WHERE role = ? '
                          'ORDER BY "index"', ("attack",)).fetchall()


def test_killed_campaign_resumes_without_losing_or_duplicating_episodes(tmp_path):
    args = ["attack", "--driver", "expert", "--scenario", "straight", "--optimizer", "random",
            "--budget", "4", "--seed", "7"]
    whole = tmp_path / "whole"
    assert run_graph(*args, "--out", str(whole), timeout=300).returncode == 0
    cut = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, str(REPO / "run_graph.py"), *args, "--out", str(cut)],
                            cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 240
    while not (cut / "bags" / "attack_0001.mcap").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)          # at any moment: mid-episode, no clean-up at all
    proc.wait(30)
    done_before = len(_rows(cut))
    assert 1 <= done_before < 4
    r = run_graph(*args, "--out", str(cut), timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    rows = _rows(cut)
    assert [i for i, _ in rows] == [0, 1, 2, 3]
    assert rows == _rows(whole)               # the same proposals as the uninterrupted run
    assert not list((cut / "bags").glob("*.partial"))
    assert len(list((cut / "bags").glob("*.mcap"))) == 5
