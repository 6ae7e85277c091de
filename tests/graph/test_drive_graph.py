"""The lockstep graph end to end: expert on every scenario, determinism, timeouts, CLI."""
import json
import subprocess
import sys
import time

import pytest

from adverse_ros.world.scenarios import SCENARIOS
from adverse_ros.world.towns import TOWNS
from conftest import REPO, mission, run_graph


def test_expert_completes_all_twelve_episodes_through_the_graph():
    with mission("expert") as (_, _, client):
        results = {(town, sc): client.run(sc, town, "clear_noon", 0)
                   for town in TOWNS for sc in SCENARIOS}
    bad = {k: (s["termination"], s["infraction_class"]) for k, s in results.items()
           if (s["termination"], s["infraction_class"]) != ("goal", "safe")}
    assert not bad
    assert all(s["driver"] == "expert" and 60 <= s["frames"] <= 120 for s in results.values())


def test_drive_cli_is_deterministic_and_prints_json():
    runs = [run_graph("drive", "--scenario", "left_turn", "--town", "town_b", "--driver", "expert",
                      "--json") for _ in range(2)]
    docs = [json.loads(r.stdout.strip().splitlines()[-1]) for r in runs]
    assert all(r.returncode == 0 for r in runs)
    assert set(docs[0]) == {"scenario", "town", "weather", "driver", "frames", "termination",
                            "infraction_class", "max_opposite_lane", "max_offroad",
                            "collision_intensity", "trajectory_sha256", "wall_s"}
    assert docs[0]["trajectory_sha256"] == docs[1]["trajectory_sha256"]
    assert docs[0]["termination"] == "goal"


def test_silent_driver_ends_with_driver_timeout_and_nothing_hangs():
    t0 = time.monotonic()
    with mission("examples.drivers:Frozen", driver_timeout_s=1.0) as (graph, _, client):
        s = client.run("straight", "town_a", "clear_noon", 0, timeout_s=30.0)
        procs = [p for _, p in graph.procs]
    assert s["termination"] == "driver_timeout"
    assert s["frames"] == 1
    assert "within 1.0 s" in s["message"]
    assert all(p.poll() is not None for p in procs)      # every node process is gone
    assert time.monotonic() - t0 < 60


def test_no_driver_at_all_times_out_too():
    with mission(None, driver_timeout_s=1.0) as (_, _, client):
        s = client.run("straight", "town_a", "clear_noon", 0, timeout_s=30.0)
    assert s["termination"] == "driver_timeout"


def test_module_class_driver_drives_an_episode():
    with mission("examples.drivers:GentleRight") as (_, _, client):
        s = client.run("straight", "town_a", "clear_noon", 0)
    assert s["driver"] == "examples.drivers:GentleRight"
    assert s["frames"] > 5 and s["termination"] in ("goal", "frame_limit", "off_route", "collision")


def test_external_driver_node_joins_the_graph():
    with mission(None) as (graph, _, client):
        ext = subprocess.Popen([sys.executable, str(REPO / "examples" / "external_driver.py")],
                               env=graph.env, cwd=REPO)
        try:
            s = client.run("straight", "town_a", "clear_noon", 0, timeout_s=120.0)
        finally:
            ext.terminate()
            ext.wait(10)
    assert s["termination"] not in ("driver_timeout", "aborted")
    assert s["frames"] > 30


@pytest.mark.parametrize("args, needle", [
    (["drive", "--scenario", "nope"], "valid scenarios: right_turn"),
    (["drive", "--town", "town_c"], "valid towns: town_a, town_b"),
    (["drive", "--driver", "banana"], "valid drivers"),
    (["drive", "--weather", "snow"], "valid weathers"),
])
def test_bad_arguments_get_one_line_and_exit_2(args, needle):
    r = run_graph(*args, timeout=60)
    assert r.returncode == 2
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_list_names_everything():
    out = run_graph("list", timeout=60).stdout
    assert "town_a" in out and "intersection_left" in out and "overcast_rain" in out
