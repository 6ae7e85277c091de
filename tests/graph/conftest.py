"""Graph tests start real node processes on a private ROS domain; every wait is bounded."""
import contextlib
import json
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy

from rosio.episode_client import EpisodeClient
from cli.launcher import Graph

REPO = Path(__file__).resolve().parents[2]


@contextlib.contextmanager
def mission(driver: str | None = "expert", injector: bool = False, **world_params):
    """A graph (world [+ driver] [+ injector]) and an EpisodeClient in this process."""
    with Graph() as graph:
        graph.start("world_node", driver_name=driver or "external", **world_params)
        if driver:
            graph.start("driver_node", driver=driver)
        if injector:
            graph.start("pattern_injector_node")
        graph.init_ros()
        node = rclpy.create_node("test_mission")
        try:
            client = EpisodeClient(node, guard=graph.check)
            client.wait_ready(timeout_s=60.0, injector=injector)
            yield graph, node, client
        finally:
            node.destroy_node()
            rclpy.try_shutdown()


def run_graph(*args, timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(REPO / "run_graph.py"), *args], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


def drive_json(driver: str, scenario: str, town: str) -> dict:
    """``run_graph.py drive --json`` of one episode; its summary (the run must succeed)."""
    r = run_graph("drive", "--scenario", scenario, "--town", town, "--driver", driver,
                  "--json", timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.fixture
def repo():
    return REPO
