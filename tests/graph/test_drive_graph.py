"""The lockstep graph end to end: expert on every scenario, determinism, timeouts, CLI."""
import contextlib
import json
import signal
import subprocess
import sys
import time

import pytest
import rclpy

from adverse_ros import contract as ct
from adverse_ros.drivers.cards import cards
from adverse_ros.world.scenarios import SCENARIOS
from adverse_ros.world.towns import TOWNS
from cli.launcher import Graph
from conftest import REPO, mission, run_graph

EXTERNAL_DRIVER = REPO / "examples" / "external_driver.py"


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
                            "collision_intensity", "trajectory_sha256", "wall_s",
                            "route_completion", "infraction_penalty", "driving_score"}
    assert docs[0]["trajectory_sha256"] == docs[1]["trajectory_sha256"]
    assert docs[0]["termination"] == "goal"
    assert docs[0]["route_completion"] == docs[0]["driving_score"] == 100.0   # clean, whole route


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


@contextlib.contextmanager
def external_driver(graph, node, timeout_s: float = 60.0):
    """examples/external_driver.py on the graph's domain, yielded once ``node`` sees its
    control publisher and image reader (the world gives a driver only driver_timeout_s to
    appear, and a loaded machine starts Python slowly); killed on the way out if still up."""
    ext = subprocess.Popen([sys.executable, str(EXTERNAL_DRIVER)], env=graph.env, cwd=REPO,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + timeout_s
        while not (node.count_publishers(ct.CONTROL) and node.count_subscribers(ct.IMAGE)):
            assert ext.poll() is None, f"the external driver exited: {ext.stderr.read()[-2000:]}"
            assert time.monotonic() < deadline, f"the external driver not up in {timeout_s:g} s"
            time.sleep(0.1)
        yield ext
    finally:
        if ext.poll() is None:
            ext.kill()
        ext.wait()


def stopped(ext: subprocess.Popen, sig: signal.Signals, timeout_s: float = 30.0):
    """(exit status, stderr) of ``ext`` after ``sig``; a failure if it still runs timeout_s
    later (generous: it stops in well under a second, also on a loaded machine)."""
    ext.send_signal(sig)
    try:
        _, err = ext.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the external driver still ran {timeout_s:g} s after {sig.name}")
    return ext.returncode, err


def test_external_driver_node_joins_the_graph():
    with mission(None) as (graph, node, client):
        with external_driver(graph, node) as ext:
            s = client.run("straight", "town_a", "clear_noon", 0, timeout_s=120.0)
            code, err = stopped(ext, signal.SIGTERM)
    assert s["termination"] not in ("driver_timeout", "aborted")
    assert s["frames"] > 30
    assert code == 0 and "Traceback" not in err, err[-2000:]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_external_driver_stops_on_sigterm_and_ctrl_c_with_status_0(sig):
    with Graph() as graph:
        graph.init_ros()
        node = rclpy.create_node("test_external_driver")
        try:
            with external_driver(graph, node) as ext:
                code, err = stopped(ext, sig)
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    assert code == 0 and "Traceback" not in err, err[-2000:]


@pytest.mark.parametrize("args, needle", [
    (["drive", "--scenario", "nope"], "valid scenarios: right_turn"),
    (["drive", "--town", "town_c"], "valid towns: carla_town01, town01, town02, town_a, town_b"),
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


def test_list_json_prints_the_model_cards():
    r = run_graph("list", "--json", timeout=60)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert "town01" in out["towns"] and "cil" in out["drivers"]
    assert [c["driver"] for c in out["model_cards"]] == [c["driver"] for c in cards()]
