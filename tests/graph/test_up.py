"""``run_graph.py up``: the graph stays up for a client in another process (this test, on the
domain it prints), which paints through the injector's service and drives through the
world's action; Ctrl-C then stops every node process."""
from __future__ import annotations

import queue
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import rclpy

from adverse_ros.patterns.families import parse_pattern
from cli.launcher import Graph
from conftest import REPO
from rosio import conversions as conv
from rosio.episode_client import EpisodeClient

PATTERN = '{"family": "single_line", "parameters": [10.0, 45.0]}'
UP_WAIT_S = 120.0


def lines_of(proc) -> queue.Queue:
    """proc's stdout, line by line, so that every read can be bounded."""
    q: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [q.put(line) for line in proc.stdout], daemon=True).start()
    return q


def wait_banner(proc, q: queue.Queue) -> list[str]:
    """The lines `up` prints, up to the one that says how to stop it."""
    seen, deadline = [], time.monotonic() + UP_WAIT_S
    while not seen or not seen[-1].startswith("Ctrl-C"):
        assert proc.poll() is None, f"up exited {proc.returncode}: {proc.stderr.read()[-2000:]}"
        assert time.monotonic() < deadline, f"up printed no banner in {UP_WAIT_S:g} s: {seen}"
        try:
            seen.append(q.get(timeout=0.5).rstrip())
        except queue.Empty:
            pass
    return seen


def node_pids(launcher_pid: int) -> list[int]:
    """The node processes started by launcher_pid (cli.die_with_parent names it in argv)."""
    pids = []
    for proc in Path("/proc").iterdir():
        try:
            argv = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:             # not a process, or it just exited
            continue
        if b"cli.die_with_parent" in argv and str(launcher_pid).encode() in argv:
            pids.append(int(proc.name))
    return pids


def test_up_serves_paint_and_episodes_to_another_process_until_ctrl_c():
    up = subprocess.Popen([sys.executable, str(REPO / "run_graph.py"), "up", "--driver",
                           "expert"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True)
    try:
        banner = wait_banner(up, lines_of(up))
        domain = int(re.search(r"ROS_DOMAIN_ID=(\d+)", banner[0]).group(1))
        text = "\n".join(banner)
        assert "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in text
        assert "/run_episode" in text and "/pattern_injector/apply_pattern" in text
        pids = node_pids(up.pid)
        assert len(pids) == 3                          # world, driver, injector
        # A client of our own on that domain: Graph joins a domain `up` holds.
        with Graph(environ={"ROS_DOMAIN_ID": str(domain)}) as client_graph:
            assert client_graph.domain == domain
            client_graph.init_ros()
            node = rclpy.create_node("up_client")
            try:
                client = EpisodeClient(node)
                client.wait_ready(timeout_s=60.0, injector=True)
                client.paint(conv.pattern_msg(parse_pattern(PATTERN)))
                s = client.run("straight", "town_a", "clear_noon", 0, max_frames=20,
                               timeout_s=120.0)
            finally:
                node.destroy_node()
                rclpy.try_shutdown()
        assert s["driver"] == "expert" and s["frames"] == 20
        assert up.poll() is None                       # still up after the client left
        up.send_signal(signal.SIGINT)
        assert up.wait(timeout=30) == 130              # as every other command on Ctrl-C
        assert "every node stopped" in up.stderr.read()
        assert not [p for p in pids if Path(f"/proc/{p}").exists()]
    finally:
        if up.poll() is None:
            up.kill()
            up.wait(timeout=10)
