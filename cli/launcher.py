"""Process management of one graph: each node its own process, on a private ROS domain.

ros2 launch is not on PyPI; this is the small part of it we need: start, stream logs with a
prefix, notice a dying node, stop everything in a fixed order with bounded waits.
"""
from __future__ import annotations

import ctypes
import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_LOCK_DIR = Path(tempfile.gettempdir()) / "adverse_ros_domains"


class NodeDied(RuntimeError):
    """A node process exited while the graph was running."""


def _die_with_parent():
    """Runs in the child: SIGTERM it when the launcher dies, even by SIGKILL (Linux)."""
    PR_SET_PDEATHSIG = 1
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def claim_domain() -> tuple[int, object]:
    """ROS_DOMAIN_ID from the environment, else a free one in 1..100 held by a lock file."""
    if os.environ.get("ROS_DOMAIN_ID"):
        return int(os.environ["ROS_DOMAIN_ID"]), None
    _LOCK_DIR.mkdir(exist_ok=True)
    start = os.getpid() % 100
    for k in range(100):
        domain = 1 + (start + k) % 100
        f = open(_LOCK_DIR / f"{domain}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return domain, f
        except OSError:
            f.close()
    raise RuntimeError("no free ROS domain id in 1..100")


def graph_env(domain: int, log_dir: Path) -> dict:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_LOG_DIR=str(log_dir), PYTHONUNBUFFERED="1",
               RCUTILS_CONSOLE_OUTPUT_FORMAT="[{severity}] {message}")
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


class Graph:
    """Context manager: ``with Graph(verbose=True) as g: g.start("world_node", town="town_a")``."""

    def __init__(self, verbose: bool = False, log_dir: Path | None = None):
        self.domain, self._lock = claim_domain()
        self.log_dir = Path(log_dir or tempfile.mkdtemp(prefix="adverse_ros_logs_"))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = graph_env(self.domain, self.log_dir)
        self.verbose = verbose
        self.procs: list[tuple[str, subprocess.Popen]] = []
        self.stopping = False

    def __enter__(self) -> "Graph":
        os.environ.update({k: self.env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                                                    "ROS_LOG_DIR")})
        return self

    def start(self, module: str, **params) -> subprocess.Popen:
        args = [sys.executable, "-m", f"nodes.{module}", "--ros-args"]
        for k, v in params.items():
            args += ["-p", f"{k}:={_param(v)}"]
        proc = subprocess.Popen(args, cwd=REPO, env=self.env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, start_new_session=True,
                                preexec_fn=_die_with_parent if sys.platform == "linux" else None)
        name = module.removesuffix("_node")
        self.procs.append((name, proc))
        threading.Thread(target=self._pump, args=(name, proc), daemon=True).start()
        return proc

    def _pump(self, name: str, proc: subprocess.Popen):
        log = open(self.log_dir / f"{name}.log", "a")
        for line in proc.stdout:
            log.write(line)
            log.flush()
            if self.verbose or "error" in line.lower() or "warn" in line.lower():
                print(f"[{name}] {line.rstrip()}", file=sys.stderr, flush=True)
        log.close()

    def check(self) -> None:
        """Raise NodeDied if any node has exited."""
        for name, proc in self.procs:
            if proc.poll() is not None and not self.stopping:
                tail = (self.log_dir / f"{name}.log").read_text().strip().splitlines()[-1:] or [""]
                raise NodeDied(f"{name} node exited with code {proc.returncode}: {tail[0][:200]}")

    def stop(self, timeout_s: float = 5.0) -> None:
        """SIGINT every node (last started first), then SIGKILL what is left."""
        self.stopping = True
        for _, proc in reversed(self.procs):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        for _, proc in self.procs:
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()

    def __exit__(self, *exc):
        self.stop()
        if self._lock is not None:
            self._lock.close()
        return False


def _param(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)
