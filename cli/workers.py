"""Episode workers: each owns one complete graph and the mission node that paints, runs the
RunEpisode action and records the bag. The campaign (adverse_ros/parallel.py) sees a pool.

- ``--workers 1`` (default): one worker in the attacker's own process (InlinePool); the bag
  is written at its final path.
- ``--workers N``: N local processes (spawned), each with its own graph on its own ROS
  domain; bags come back as bytes over a pipe. A worker dies with the attacker
  (parent-death signal), and its graph's nodes die with it.
- ``--ray ADDRESS``: N Ray actors (cli/ray_pool.py), the same worker code inside.

A worker whose graph lost a node reports it (WorkerLost, naming the node) and exits; the
campaign re-runs its episode on another worker, and ends when none is left.
"""
from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import sys
import tempfile
import time
from dataclasses import dataclass
from multiprocessing.connection import wait as wait_any
from pathlib import Path

from adverse_ros.attack.config import AttackConfig
from adverse_ros.attack.pool import (LOST, OK, EpisodeJob, InlinePool, Outcome, WorkerLost,
                                     outcome_of)
from adverse_ros.errors import ConfigError, EpisodeError
from adverse_ros.patterns.families import Pattern

READY_TIMEOUT_S = 240.0        # a worker's graph up and its action server ready


@dataclass(frozen=True)
class WorkerSpec:
    """What every worker of a campaign builds. settle_s: [s] a bag's wait for late frames."""

    cfg: AttackConfig
    driver_timeout_s: float = 10.0
    verbose: bool = False
    foxglove: int | None = None
    settle_s: float = 5.0

    def __post_init__(self):
        if not self.driver_timeout_s > 0 or not self.settle_s > 0:
            raise ConfigError(f"driver_timeout_s={self.driver_timeout_s} and "
                              f"settle_s={self.settle_s} must be > 0")


class EpisodeWorker:
    """One graph (world, driver, injector processes on a private ROS domain) and a mission
    node in this process; an EpisodeRunner (adverse_ros.attack.campaign). Build it on the main
    thread: the nodes' parent-death signal follows the thread that started them."""

    def __init__(self, spec: WorkerSpec, name: str = "local:0", recorder=None):
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from cli.common import start_foxglove, start_graph
        from cli.launcher import Graph
        from rosio.episode_runner import RosEpisodeRunner
        from rosio.recorder import Recorder

        self.name, self.node = name, None
        self.graph = Graph(verbose=spec.verbose)
        try:
            print(f"worker {name}: graph on ROS_DOMAIN_ID={self.graph.domain} (pid {os.getpid()})",
                  file=sys.stderr, flush=True)
            start_graph(self.graph, spec.cfg.town, spec.cfg.driver, spec.driver_timeout_s,
                        injector=True)
            start_foxglove(self.graph, spec.foxglove)
            self.graph.init_ros(signal_handler_options=SignalHandlerOptions.NO)
            # Nobody sets a worker's parameters; its services would only widen every wait.
            self.node = rclpy.create_node("episode_worker", start_parameter_services=False)
            self.runner = RosEpisodeRunner(self.node, spec.cfg, self.check, spec.settle_s,
                                           recorder or Recorder)
        except BaseException:
            self.close()
            raise

    def check(self) -> None:
        """Raise WorkerLost, naming the node, if a node of this worker's graph exited."""
        from cli.launcher import NodeDied

        try:
            self.graph.check()
        except NodeDied as exc:
            raise WorkerLost(str(exc)) from None

    @property
    def pids(self) -> dict[str, int]:
        """Process id of every node of the graph, and of this mission ('recorder')."""
        return {**{name: p.pid for name, p in self.graph.procs}, "recorder": os.getpid()}

    def run(self, pattern, bag_path, metadata, command_override=0, region=None) -> dict:
        return self.runner.run(pattern, bag_path, metadata, command_override, region)

    def run_job(self, job: EpisodeJob, folder: Path) -> Outcome:
        """Run ``job`` with its bag in ``folder``; the outcome carries the bag's bytes."""
        bag = Path(folder) / f"{job.name}.mcap"
        bag.unlink(missing_ok=True)
        try:
            s = self.run(Pattern.from_dict(job.pattern), bag, job.metadata,
                         job.command_override, job.region)
            data = bag.read_bytes()
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as exc:  # noqa: B036 - every failure becomes an outcome
            kind, message = outcome_of(exc)
            return Outcome(job, self.name, kind, error=message)
        finally:
            bag.unlink(missing_ok=True)
        return Outcome(job, self.name, OK, summary=s, bag=data)

    def close(self) -> None:
        import rclpy

        if self.node is not None:
            self.node.destroy_node()
            self.node = None
        rclpy.try_shutdown()
        self.graph.__exit__(None, None, None)


def serve(conn, spec: WorkerSpec, name: str, parent: int) -> None:
    """A local worker process: build the worker, say ready, run jobs until told to stop
    (None), the pipe closes, or its graph lost a node."""
    from cli.die_with_parent import arm_parent_death_signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)      # Ctrl-C is the attacker's to handle
    arm_parent_death_signal()
    if os.getppid() != parent:
        return
    try:
        worker = EpisodeWorker(spec, name)
    except BaseException as exc:  # noqa: B036 - said to the attacker, then exit
        conn.send(("failed", outcome_of(exc)[1]))
        return
    try:
        conn.send(("ready", worker.pids))
        folder = Path(tempfile.mkdtemp(prefix=f"episode_worker_{os.getpid()}_"))
        while True:
            try:
                job = conn.recv()
            except EOFError:
                return
            if job is None:
                return
            out = worker.run_job(job, folder)
            conn.send(out)
            if out.kind == LOST:
                return
    finally:
        worker.close()


class ProcessPool:
    """``n`` local worker processes. ``pids``: each worker's node and recorder pids."""

    def __init__(self, spec: WorkerSpec, n: int):
        ctx = mp.get_context("spawn")
        self.workers: dict[str, tuple] = {}            # name -> (process, connection)
        self.flight: dict[str, EpisodeJob] = {}
        self.pids: dict[str, dict[str, int]] = {}
        try:
            for i in range(n):
                mine, theirs = ctx.Pipe()
                proc = ctx.Process(target=serve, args=(theirs, spec, f"local:{i}", os.getpid()),
                                   name=f"episode_worker_{i}")
                proc.start()
                theirs.close()
                self.workers[f"local:{i}"] = (proc, mine)
            deadline = time.monotonic() + READY_TIMEOUT_S
            for name, (proc, conn) in self.workers.items():
                if not conn.poll(max(0.0, deadline - time.monotonic())):
                    raise EpisodeError(f"worker {name} not ready within {READY_TIMEOUT_S:.0f} s")
                kind, info = conn.recv()
                if kind != "ready":
                    raise EpisodeError(f"worker {name} could not start: {info}")
                self.pids[name] = info
        except EOFError:
            raise EpisodeError(f"worker {name} exited while starting (code "
                               f"{proc.exitcode})") from None
        except BaseException:
            self.close()
            raise

    @property
    def size(self) -> int:
        return len(self.workers)

    @property
    def busy(self) -> int:
        return len(self.flight)

    def submit(self, job: EpisodeJob, bag_path: Path) -> None:
        name = next(n for n in self.workers if n not in self.flight)
        self.flight[name] = job
        try:
            self.workers[name][1].send(job)
        except OSError:
            pass                                   # it died: wait() reports it lost

    def wait(self) -> Outcome:
        by_handle = {}
        for name in self.flight:
            proc, conn = self.workers[name]
            by_handle[conn], by_handle[proc.sentinel] = name, name
        ready = wait_any(list(by_handle))
        name = by_handle[ready[0]]
        proc, conn = self.workers[name]
        job = self.flight.pop(name)
        try:
            if conn.poll():
                out = conn.recv()
                if out.kind == LOST:
                    self._drop(name)
                return out
        except (EOFError, OSError):
            pass
        proc.join(5.0)
        self._drop(name)
        return Outcome(job, name, LOST, error=f"episode worker {name} (pid {proc.pid}) exited "
                                              f"with code {proc.exitcode}")

    def _drop(self, name: str) -> None:
        proc, conn = self.workers.pop(name)
        conn.close()
        proc.join(10.0)
        if proc.is_alive():
            proc.kill()
            proc.join(5.0)

    def close(self, timeout_s: float = 15.0) -> None:
        """Ask every worker to stop (its graph shuts down in order), then kill what is left."""
        for proc, conn in self.workers.values():
            with contextlib.suppress(OSError):
                conn.send(None)
        deadline = time.monotonic() + timeout_s
        for proc, conn in self.workers.values():
            proc.join(max(0.1, deadline - time.monotonic()))
            if proc.is_alive():
                proc.kill()
                proc.join(5.0)
            conn.close()
        self.workers.clear()


class InProcessPool(InlinePool):
    """The one worker in the attacker's own process: the mission node records there."""

    def __init__(self, worker: EpisodeWorker):
        super().__init__(worker, worker.name)
        self.pids = {worker.name: worker.pids}
        self.close = worker.close
