"""Episode workers as Ray actors: ``attack --ray auto|HOST:PORT``.

Each actor (1 CPU) owns one EpisodeWorker (cli/workers.py): a complete graph on a private ROS
domain of whichever cluster node Ray placed it on. Bags come back as bytes in the actor's
return value (about 1 MB an episode), so the attacker stays the only writer of the store and
the bags and the cluster's nodes need no shared filesystem. An actor that dies (its process,
or a node of its graph) leaves the pool and its episode is re-run on another.
"""
from __future__ import annotations

import contextlib
import socket
import tempfile

from adverse_ros.attack.pool import LOST, EpisodeJob, Outcome
from adverse_ros.errors import EpisodeError
from cli.workers import READY_TIMEOUT_S, EpisodeWorker, WorkerSpec

CONNECT_TIMEOUT_S = 5.0        # [s] for a head's port to accept a connection


class EpisodeActor:
    """The Ray actor: a worker named ray:<node id>/<index>."""

    def __init__(self, spec: WorkerSpec, index: int):
        import ray

        node = ray.get_runtime_context().get_node_id()
        self.worker = EpisodeWorker(spec, f"ray:{node[:8]}/{index}")
        self.folder = tempfile.mkdtemp(prefix="episode_actor_")

    def ready(self) -> tuple[str, dict[str, int]]:
        return self.worker.name, self.worker.pids

    def run(self, job: EpisodeJob) -> Outcome:
        return self.worker.run_job(job, self.folder)

    def close(self) -> None:
        self.worker.close()


def join_cluster(address: str, verbose: bool = False) -> None:
    """ray.init at ``address`` ('auto' or host:port); EpisodeError in one line when no head
    answers there (a host:port is tried first, so that Ray does not retry for minutes)."""
    import ray

    host, _, port = address.rpartition(":")
    if host and port.isdigit():
        try:
            socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
        except OSError as exc:
            raise EpisodeError(f"cannot join the Ray cluster at {address!r}: nothing answers "
                               f"there ({exc.strerror or exc}); start one with `ray start "
                               f"--head`") from None
    try:
        ray.init(address=address, logging_level="warning", log_to_driver=verbose,
                 configure_logging=True)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise EpisodeError(f"cannot join the Ray cluster at {address!r}: "
                           f"{' '.join(str(exc).split())[:200]}") from None


class RayPool:
    """``n`` EpisodeActors on the Ray cluster at ``address`` (None: one per cluster CPU)."""

    def __init__(self, spec: WorkerSpec, n: int | None, address: str):
        import ray

        join_cluster(address, spec.verbose)
        self.actors: dict[str, object] = {}
        self.flight: dict = {}                         # object ref -> (worker name, job)
        self.pids: dict[str, dict[str, int]] = {}
        n = n or max(1, int(ray.cluster_resources().get("CPU", 1)))
        actor = ray.remote(num_cpus=1, max_restarts=0)(EpisodeActor)
        handles = [actor.remote(spec, i) for i in range(n)]
        try:
            infos = ready(handles, f"{n} Ray workers")
        except EpisodeError:
            ray.shutdown()
            raise
        for h, (name, pids) in zip(handles, infos):
            self.actors[name], self.pids[name] = h, pids

    @property
    def size(self) -> int:
        return len(self.actors)

    @property
    def busy(self) -> int:
        return len(self.flight)

    def submit(self, job: EpisodeJob, bag_path) -> None:
        taken = {name for name, _ in self.flight.values()}
        name = next(n for n in self.actors if n not in taken)
        self.flight[self.actors[name].run.remote(job)] = (name, job)

    def wait(self) -> Outcome:
        import ray

        (ref,), _ = ray.wait(list(self.flight), num_returns=1)
        name, job = self.flight.pop(ref)
        try:
            out = ray.get(ref)
        except ray.exceptions.RayActorError as exc:
            self._drop(name)
            return Outcome(job, name, LOST, error=f"Ray worker {name} died: {first_line(exc)}")
        if out.kind == LOST:
            self._drop(name)
        return out

    def _drop(self, name: str) -> None:
        import ray

        ray.kill(self.actors.pop(name))

    def close(self) -> None:
        import ray

        busy = {name for name, _ in self.flight.values()}
        stop_actors([h for name, h in self.actors.items() if name not in busy],
                    [self.actors[name] for name in busy])
        self.actors.clear()
        self.flight.clear()
        ray.shutdown()


def ready(handles: list, what: str, timeout_s: float = READY_TIMEOUT_S) -> list:
    """Each actor's ready() answer; if one is late or fails to start, every one is killed
    and a one-line EpisodeError says which (``what``: 'the Ray workers', ...)."""
    import ray

    try:
        return ray.get([h.ready.remote() for h in handles], timeout=timeout_s)
    except ray.exceptions.GetTimeoutError:
        why = (f"{what} not ready within {timeout_s:.0f} s (the cluster has "
               f"{ray.cluster_resources().get('CPU', 0):g} CPUs; each worker takes 1)")
    except ray.exceptions.RayError as exc:
        why = f"a Ray worker could not start: {first_line(exc)}"
    for h in handles:
        ray.kill(h)
    raise EpisodeError(why)


def stop_actors(idle: list, busy: list = ()) -> None:
    """Idle actors stop their graphs in order; busy ones are killed (their nodes follow by
    the parent-death signal)."""
    import ray

    closing = [h.close.remote() for h in idle]
    with contextlib.suppress(ray.exceptions.RayError):
        ray.wait(closing, num_returns=len(closing), timeout=20.0)
    for h in (*idle, *busy):
        ray.kill(h)


def first_line(exc: BaseException) -> str:
    lines = [x.strip() for x in str(exc).splitlines() if x.strip()]
    return (lines[0] if lines else type(exc).__name__)[:200]
