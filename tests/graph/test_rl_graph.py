"""The RL drivers in the real graph: bc_small (the RL pipeline's cloned network) drives, also
with a driver node that stalls while it subscribes, and redrives the sample bag; rl (CARLA's
baseline agent, trained from reward) drives with its nine actions, attacks and reruns."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, drive_json, run_graph

from adverse_ros.attack.store import CampaignStore
from adverse_ros.contract import Observation
from adverse_ros.recording.bags import read_episode
from adverse_ros.recording.redrive import recorded_frames
from adverse_ros.recording.traces import trace_from_bag
from adverse_ros.drivers.a2c import CARLA_ACTIONS
from adverse_ros.drivers.rl import RLDriver

# Imported by every process of the graph (on PYTHONPATH); only the driver node stalls 1.5 s
# after each subscription it creates, as a loaded machine can stall it.
SLOW_SUBSCRIBER = '''
import sys, time
if any(a.endswith("driver_node") for a in sys.argv):
    import rclpy.node
    _create = rclpy.node.Node.create_subscription
    def _slow(self, *args, **kwargs):
        sub = _create(self, *args, **kwargs)
        time.sleep(1.5)
        return sub
    rclpy.node.Node.create_subscription = _slow
'''


def test_bc_small_drives_right_turn_in_the_test_town_through_the_graph():
    s = drive_json("bc_small", "right_turn", "town_b")
    assert s["driver"] == "bc_small"
    assert (s["termination"], s["infraction_class"]) == ("goal", "safe")


def test_a_driver_node_that_stalls_while_subscribing_still_answers_frame_0(tmp_path):
    # The world sends frame 0 once it sees the driver's image reader; with that reader
    # created first, a stall before the odometry and command readers lost frame 0's
    # odometry and the episode ended in a frame 0 driver_timeout.
    (tmp_path / "sitecustomize.py").write_text(SLOW_SUBSCRIBER)
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    r = subprocess.run([sys.executable, str(REPO / "run_graph.py"), "drive", "--scenario",
                        "straight", "--driver", "bc_small", "--driver-timeout", "10", "--json"],
                       cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["frames"] > 1 and s["termination"] == "goal", s


def test_bc_small_redrives_the_sample_bag(tmp_path):
    bag = REPO / "bags" / "sample_baseline.mcap"
    png = tmp_path / "redrive.png"
    r = run_graph("redrive", str(bag), "--driver", "bc_small", "--out", str(png), timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    line = r.stdout.strip().splitlines()[-1]
    assert png.stat().st_size > 1000
    m = re.fullmatch(r"sample_baseline\.mcap: (\d+) frames, cil vs bc_small: L1 (\S+), "
                     r"mean \|Δsteer\| (\S+); wrote (.+)", line)
    assert m, line
    frames, l1, mean = int(m[1]), float(m[2]), float(m[3])
    assert Path(m[4]) == png
    # The same sum, here: the steer the bag recorded as applied (traces, not redrive) against
    # bc_small's on each stepped frame, in order, as the world would apply it.
    recorded = trace_from_bag(bag).steer[:-1]          # the terminal frame was never stepped
    driver = RLDriver(num_threads=1)
    new = [float(np.float32(driver.act(Observation(f.image, f.speed_mps, f.command))
                            .sanitized().steer)) for f in recorded_frames(bag) if f.steer is not None]
    assert frames == len(new) == len(recorded) == read_episode(bag).counts["/ego/control"]
    want = float(np.abs(np.array(new) - recorded).sum())
    assert want > 0.5                                  # another driver: it steers otherwise
    assert l1 == pytest.approx(want, rel=1e-5)          # printed to 6 significant digits
    assert mean == pytest.approx(want / frames, rel=1e-5)


def test_rl_drives_through_the_graph_with_carlas_nine_actions(tmp_path):
    bag = tmp_path / "rl.mcap"
    r = run_graph("drive", "--scenario", "straight", "--town", "town_b", "--driver", "rl",
                  "--record", str(bag), "--json", timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["driver"] == "rl" and s["frames"] > 10
    actions = {(round(m.steer, 3), round(m.throttle - m.brake, 3))
               for _, _, _, m in read_episode(bag).decoded(["/ego/control"])}
    assert actions and actions <= {(round(a, 3), round(b, 3)) for a, b in CARLA_ACTIONS}


def test_rl_is_attacked_and_its_attacks_rerun_on_another_driver(tmp_path):
    out = tmp_path / "campaign"
    r = run_graph("attack", "--driver", "rl", "--scenario", "straight", "--optimizer",
                  "random", "--budget", "2", "--out", str(out),
                  "--allow-unsafe-baseline", timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert len(list((out / "bags").glob("attack_*.mcap"))) == 2
    r = run_graph("rerun", str(out), "--driver", "bc_small", "--top-k", "1", "--out",
                  str(tmp_path / "rerun"), timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    with CampaignStore(out / "campaign.sqlite") as store:    # top 1: the highest objective
        scored = [a for a in store.attacks() if a.objective is not None]
        assert len(scored) == 2
        top_bag = store.bag_file(max(scored, key=lambda a: a.objective))   # first of a tie
    assert [b.name for b in (tmp_path / "rerun").glob("*.mcap")] == [top_bag.name]
    rerun = read_episode(tmp_path / "rerun" / top_bag.name).metadata
    assert rerun["driver"] == "bc_small"
    assert Path(rerun["rerun_of"]).resolve() == top_bag.resolve()
    assert f"wrote 1 bag(s) to {tmp_path / 'rerun'}" in r.stdout
