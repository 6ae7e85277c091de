"""The launcher: a graph's environment is its own, two graphs never share a ROS domain, node
processes start without preexec_fn in a session of their own and die with the launcher.
Real node processes; every wait is bounded."""
from __future__ import annotations

import fcntl
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy

from adverse_ros.errors import ConfigError
from cli import launcher
from cli.die_with_parent import ORPHANED
from cli.launcher import Graph, _lock_file

REPO = Path(__file__).resolve().parents[2]

# A graph in its own process ("a shell"): one injector node and a probe node in-process.
# Prints "up DOMAIN" once it sees its injector, then on "check" the number of injectors
# it sees on its domain (1 unless another graph shares it).
TWO_SHELLS = r'''
import sys, time
import rclpy
from cli.launcher import Graph
with Graph() as graph:
    graph.start("pattern_injector_node")
    graph.init_ros()
    node = rclpy.create_node("shell_probe")
    def injectors():
        return sum(name == "pattern_injector" for name in node.get_node_names())
    deadline = time.monotonic() + 90
    while injectors() == 0 and time.monotonic() < deadline:
        time.sleep(0.1)
    print("up", graph.domain, injectors(), flush=True)
    sys.stdin.readline()
    print("seen", injectors(), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
'''

# A launcher that prints its domain and its node's pid once the node catches SIGTERM (so it
# is past arming its parent-death signal, and a stopped node holds that signal pending: with
# the default action a SIGTERM kills even a stopped process, which made this test flaky when
# it stopped the node while it was still importing rclpy), then waits to be killed.
KILLED = r'''
import signal, time
from pathlib import Path
from cli.launcher import Graph

def catches_sigterm(pid):
    caught = [l for l in Path(f"/proc/{pid}/status").read_text().splitlines()
              if l.startswith("SigCgt:")]
    return bool(int(caught[0].split()[1], 16) >> (signal.SIGTERM - 1) & 1)

graph = Graph().__enter__()
proc = graph.start("pattern_injector_node")
deadline = time.monotonic() + 60
while not catches_sigterm(proc.pid) and time.monotonic() < deadline:
    time.sleep(0.05)
print(graph.domain, proc.pid, graph.log_dir, flush=True)
time.sleep(120)
'''


def _line(proc: subprocess.Popen, timeout_s: float) -> str:
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    if not ready:
        pytest.fail(f"no output within {timeout_s:g} s")
    return proc.stdout.readline().strip()


def _gone(pid: int) -> bool:
    """True once ``pid`` has exited (a zombie counts: its files are closed)."""
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return True
    return "\nState:\tZ" in state


def _log_tail(folder: Path) -> str:
    """The last lines of every node log in ``folder`` (for a failure message)."""
    return " | ".join(f"{f.name}: {' / '.join(f.read_text().splitlines()[-3:])}"
                      for f in sorted(folder.glob("*.log")))


def _script(tmp_path, name: str, text: str, env=None) -> subprocess.Popen:
    path = tmp_path / f"{name}.py"
    path.write_text(text)
    return subprocess.Popen([sys.executable, str(path)], cwd=REPO, text=True, env=env,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE)


@pytest.fixture
def no_domain(monkeypatch):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)


def test_a_graph_leaves_os_environ_alone_and_its_node_joins_its_domain(no_domain):
    before = dict(os.environ)
    with Graph() as graph:
        assert dict(os.environ) == before
        graph.init_ros()
        try:
            assert rclpy.get_default_context().get_domain_id() == graph.domain
            assert dict(os.environ) == before
        finally:
            rclpy.try_shutdown()
    assert dict(os.environ) == before
    assert graph.env["ROS_DOMAIN_ID"] == str(graph.domain)
    assert graph.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


def test_two_graphs_in_one_process_get_two_domains(no_domain):
    with Graph() as first, Graph() as second:
        assert first.domain != second.domain
        for g in (first, second):                      # each one's domain is locked
            assert _lock_file(g.domain, fcntl.LOCK_EX) is None


def test_a_requested_domain_is_used_and_never_picked_as_free(tmp_path):
    free = Graph(environ={})
    domain = free.domain
    free.__exit__(None, None, None)                     # a domain nobody holds now
    assert not free.domain_requested
    with Graph(environ={"ROS_DOMAIN_ID": str(domain)}) as graph:
        assert graph.domain == domain and graph.env["ROS_DOMAIN_ID"] == str(domain)
        assert graph.domain_requested
        assert _lock_file(domain, fcntl.LOCK_EX) is None
    with pytest.raises(ConfigError, match=r"ROS_DOMAIN_ID='ten' must be an integer in 0\.\.232"):
        Graph(environ={"ROS_DOMAIN_ID": "ten"})


def test_two_graphs_started_at_once_in_two_shells_never_share_a_domain(no_domain, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    shells = [_script(tmp_path, f"shell{i}", TWO_SHELLS, env) for i in range(2)]
    try:
        ups = [_line(p, 120).split() for p in shells]
        assert [u[0] for u in ups] == ["up", "up"], ups
        assert ups[0][1] != ups[1][1]
        time.sleep(2.0)                       # time for the graphs to discover each other
        seen = []
        for p in shells:
            p.stdin.write("check\n")
            p.stdin.flush()
            seen.append(_line(p, 30))
        assert seen == ["seen 1", "seen 1"]   # each sees only its own injector
    finally:
        for p in shells:
            if p.poll() is None:
                p.stdin.close()
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_nodes_start_without_preexec_fn_in_their_own_session(no_domain, monkeypatch):
    calls = []
    real = subprocess.Popen

    def spy(*args, **kwargs):
        calls.append((args[0], kwargs))
        return real(*args, **kwargs)

    monkeypatch.setattr(launcher.subprocess, "Popen", spy)
    with Graph() as graph:
        proc = graph.start("pattern_injector_node")
        assert os.getsid(proc.pid) == proc.pid != os.getsid(0)
    argv, kwargs = calls[0]
    assert kwargs.get("preexec_fn") is None and kwargs["start_new_session"] is True
    assert argv[1:5] == ["-m", "cli.die_with_parent", str(os.getpid()), "nodes.pattern_injector_node"]


def test_nodes_die_with_a_killed_launcher_and_hold_its_domain_until_then(no_domain, tmp_path):
    script = _script(tmp_path, "launcher", KILLED)
    node = None
    try:
        domain, node, logs = _line(script, 60).split()
        domain, node = int(domain), int(node)
        os.kill(node, signal.SIGSTOP)         # the node can't act on its parent-death signal
        script.kill()
        script.wait(10)
        assert not _gone(node), _log_tail(Path(logs))
        assert _lock_file(domain, fcntl.LOCK_EX) is None     # the live node holds the domain
        os.kill(node, signal.SIGCONT)
        deadline = time.monotonic() + 30
        while not _gone(node) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _gone(node), "the node outlived its launcher"
        # A leader thread shows as a zombie while its other threads still exit and hold the
        # process's files: the lock goes with the last of them, so wait for it (bounded).
        lock = _lock_file(domain, fcntl.LOCK_EX)
        while lock is None and time.monotonic() < deadline + 10:
            time.sleep(0.1)
            lock = _lock_file(domain, fcntl.LOCK_EX)
        assert lock is not None                               # and the domain is free again
        lock.close()
    finally:
        if script.poll() is None:
            script.kill()
        if node is not None and not _gone(node):
            os.kill(node, signal.SIGKILL)


def test_a_node_whose_launcher_is_already_gone_exits_at_once():
    r = subprocess.run([sys.executable, "-m", "cli.die_with_parent", "1", "nodes.world_node"],
                       cwd=REPO, capture_output=True, text=True, timeout=30)
    assert r.returncode == ORPHANED
