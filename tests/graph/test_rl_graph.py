"""The RL driver in the real graph (drive) and open loop on the sample bag (redrive)."""
import json

from conftest import REPO, run_graph


def test_rl_drives_right_turn_in_the_test_town_through_the_graph():
    r = run_graph("drive", "--scenario", "right_turn", "--town", "town_b", "--driver", "rl",
                  "--json", timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["driver"] == "rl"
    assert (s["termination"], s["infraction_class"]) == ("goal", "safe")


def test_rl_redrives_the_sample_bag(tmp_path):
    png = tmp_path / "redrive.png"
    r = run_graph("redrive", str(REPO / "bags" / "sample_baseline.mcap"), "--driver", "rl",
                  "--out", str(png), timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    line = r.stdout.strip().splitlines()[-1]
    assert "vs rl: L1" in line and png.stat().st_size > 1000
    l1 = float(line.split("L1 ")[1].split(",")[0])
    assert 0.0 < l1 < 1e3                        # a different driver, a finite difference
