"""The RL pipeline's network (bc_small, its cloned policy: what ships) in the real graph (drive, also with a driver node that stalls while it
subscribes) and open loop on the sample bag (redrive)."""
import json
import os
import subprocess
import sys

from conftest import REPO, drive_json, run_graph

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
    png = tmp_path / "redrive.png"
    r = run_graph("redrive", str(REPO / "bags" / "sample_baseline.mcap"), "--driver", "bc_small",
                  "--out", str(png), timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    line = r.stdout.strip().splitlines()[-1]
    assert "vs bc_small: L1" in line and png.stat().st_size > 1000
    l1 = float(line.split("L1 ")[1].split(",")[0])
    assert 0.0 < l1 < 1e3                        # a different driver, a finite difference
