"""Process management of one graph: each node its own process, on a private ROS domain.

ros2 launch is not on PyPI; this is the small part of it we need: start, stream logs with a
prefix, notice a dying node, stop everything in a fixed order with bounded waits.

A graph's environment is its own (``Graph.env``, handed to each node process and to
``init_ros`` for a node in this process); ``os.environ`` is never changed for longer than
rclpy.init takes. Its ROS domain is held by a lock file for as long as any of its processes
lives, so two graphs started at once on one machine never share a domain.
"""
from __future__ import annotations

import contextlib
import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from adverse_ros.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]
_LOCK_DIR = Path(tempfile.gettempdir()) / "adverse_ros_domains"
FREE_DOMAINS = range(1, 101)      # where a free domain is looked for
MAX_DOMAIN_ID = 232               # the largest id ROS 2 allows (DDS port arithmetic)
# What rclpy.init reads from the environment besides the domain id (passed as an argument).
_INIT_ENV = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOG_DIR")
_ENVIRON_LOCK = threading.Lock()


class NodeDied(RuntimeError):
    """A node process exited while the graph was running."""


def _lock_file(domain: int, mode: int):
    """The open lock file of ``domain`` locked with ``mode`` (non-blocking), or None if taken."""
    _LOCK_DIR.mkdir(exist_ok=True)
    f = open(_LOCK_DIR / f"{domain}.lock", "a")
    try:
        fcntl.flock(f, mode | fcntl.LOCK_NB)
        return f
    except BlockingIOError:               # held by another graph
        f.close()
        return None
    except OSError as exc:
        f.close()
        raise ConfigError(f"cannot lock {f.name}: {exc.strerror or exc}") from None


def claim_domain(requested: str | None = None) -> tuple[int, object]:
    """(domain id, lock file). ``requested`` (the ROS_DOMAIN_ID a user set) is used as given,
    under a shared lock so that no graph picks it as a free one; None: a free id in 1..100,
    locked exclusively. The lock lasts while the returned file (or a child's copy) is open."""
    if requested not in (None, ""):
        text = str(requested).strip()
        if not text.isdigit() or int(text) > MAX_DOMAIN_ID:
            raise ConfigError(f"ROS_DOMAIN_ID={requested!r} must be an integer in "
                              f"0..{MAX_DOMAIN_ID}")
        return int(text), _lock_file(int(text), fcntl.LOCK_SH)   # None: joins a running graph
    start = os.getpid() % len(FREE_DOMAINS)
    for k in range(len(FREE_DOMAINS)):
        domain = FREE_DOMAINS[(start + k) % len(FREE_DOMAINS)]
        lock = _lock_file(domain, fcntl.LOCK_EX)
        if lock is not None:
            return domain, lock
    raise RuntimeError(f"no free ROS domain id in {FREE_DOMAINS.start}..{FREE_DOMAINS.stop - 1}: "
                       f"{len(FREE_DOMAINS)} graphs are running (locks in {_LOCK_DIR})")


def graph_env(domain: int, log_dir: Path, base: dict | None = None) -> dict:
    """The environment of a graph's processes: ``base`` (default os.environ) plus its domain,
    localhost discovery, its log folder, unbuffered Python and the repo on PYTHONPATH."""
    env = dict(os.environ if base is None else base)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_LOG_DIR=str(log_dir), PYTHONUNBUFFERED="1",
               RCUTILS_CONSOLE_OUTPUT_FORMAT="[{severity}] {message}")
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


@contextlib.contextmanager
def _environ(values: dict):
    """os.environ with ``values`` set, restored on exit (one caller at a time)."""
    with _ENVIRON_LOCK:
        saved = {k: os.environ.get(k) for k in values}
        os.environ.update(values)
        try:
            yield
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v


class Graph:
    """Context manager: ``with Graph(verbose=True) as g: g.start("world_node", town="town_a")``.
    A node in this process joins with ``g.init_ros()`` in place of ``rclpy.init()``."""

    def __init__(self, verbose: bool = False, log_dir: Path | None = None,
                 environ: dict | None = None, params_file: str | None = None):
        """params_file: a ROS 2 parameter YAML handed to every node (``--params-file``)."""
        base = dict(os.environ if environ is None else environ)
        self.params_file = params_file
        self.domain_requested = base.get("ROS_DOMAIN_ID") not in (None, "")
        self.domain, self._lock = claim_domain(base.get("ROS_DOMAIN_ID"))
        self.log_dir = Path(log_dir or tempfile.mkdtemp(prefix="adverse_ros_logs_"))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = graph_env(self.domain, self.log_dir, base)
        self.verbose = verbose
        self.procs: list[tuple[str, subprocess.Popen]] = []
        self.stopping = False

    def __enter__(self) -> "Graph":
        return self

    def init_ros(self, **kwargs) -> None:
        """rclpy.init for this process on the graph's domain, discovery range and log folder."""
        import rclpy

        with _environ({k: self.env[k] for k in _INIT_ENV}):
            rclpy.init(domain_id=self.domain, **kwargs)

    def start(self, module: str, **params) -> subprocess.Popen:
        """Start ``nodes.<module>`` with ROS parameters; call it from the main thread (the
        parent-death signal follows the thread that started the child)."""
        args = [sys.executable, "-m", "cli.die_with_parent", str(os.getpid()), f"nodes.{module}",
                "--ros-args"]
        if self.params_file:
            args += ["--params-file", str(self.params_file)]
        for k, v in params.items():
            args += ["-p", f"{k}:={_param(v)}"]
        # A session of its own (setsid, done by subprocess without a preexec_fn): Ctrl-C in
        # the terminal reaches only the launcher, which stops the nodes in order, and a
        # stopped node is not sent SIGHUP when the launcher dies (orphaned process group).
        # The child keeps a copy of the domain lock: the domain stays taken until it exits.
        keep = (self._lock.fileno(),) if self._lock is not None else ()
        proc = subprocess.Popen(args, cwd=REPO, env=self.env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, start_new_session=True,
                                pass_fds=keep)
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
                with contextlib.suppress(ProcessLookupError):   # it just exited
                    os.killpg(proc.pid, signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        for _, proc in self.procs:
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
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
