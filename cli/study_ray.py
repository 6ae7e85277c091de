"""``study ... --ray ADDRESS``: the study's campaigns on a Ray cluster.

Each actor (1 CPU) owns one EpisodeWorker graph (cli/workers.py) for one driver, on whichever
node Ray placed it. The parent stays the study folder's only writer, so the cluster's nodes
need no shared filesystem: it sends a campaign's folder (a transfer's: with its source
campaigns) to an idle actor as a tar archive; the actor runs the campaign to completion in a
temporary copy and sends its folder back; the parent puts the files in place, the store
last, each by an atomic rename. A study stopped at any moment holds every campaign as it was
before or after a run, and the same command resumes it. A campaign whose actor died runs
again, from the folder the parent holds, on another actor (MAX_TRIES runs in all).
"""
from __future__ import annotations

import collections
import io
import os
import shutil
import tarfile
import tempfile
from pathlib import Path

from adverse_ros.errors import ConfigError, EpisodeError
from cli.ray_pool import first_line, join_cluster, ready, stop_actors
from cli.workers import READY_TIMEOUT_S

POLL_S = 2.0            # [s] longest wait for a campaign to come back between progress updates
MAX_TRIES = 3           # runs of one campaign whose actors died
STORE_SUFFIX = ".sqlite"


def pack(root: Path, folders: list[Path]) -> bytes:
    """The folders (under root) as an uncompressed tar archive, paths relative to root."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        for folder in folders:
            if folder.is_dir():
                tar.add(folder, arcname=str(folder.relative_to(root)))
    return buf.getvalue()


def install(data: bytes, root: Path) -> None:
    """Unpack a returned campaign under root: each file by os.replace, the stores last, so
    a store never names a bag that is not there yet."""
    incoming = Path(tempfile.mkdtemp(prefix=".incoming-", dir=root))
    try:
        with tarfile.open(fileobj=io.BytesIO(data)) as tar:
            tar.extractall(incoming, filter="data")
        files = sorted((p for p in incoming.rglob("*") if p.is_file()),
                       key=lambda p: p.suffix == STORE_SUFFIX)
        for src in files:
            dst = root / src.relative_to(incoming)
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
    finally:
        shutil.rmtree(incoming, ignore_errors=True)


class CampaignActor:
    """The Ray actor: one graph for ``driver``, named ray:<node id>/<index>."""

    def __init__(self, spec, index: int):
        import ray

        from cli.workers import EpisodeWorker

        node = ray.get_runtime_context().get_node_id()
        self.worker = EpisodeWorker(spec, f"ray:{node[:8]}/{index}")

    def ready(self) -> tuple[str, int]:
        return self.worker.name, os.getpid()

    def run(self, specs: list, name: str, data: bytes) -> tuple[str | None, bytes]:
        """Run campaign ``name`` of a study of ``specs`` from the folders in ``data``; returns
        why it was left out (None: it completed) and its folder."""
        from adverse_ros.study import Study

        def runner_for(cfg):
            self.worker.runner.cfg = cfg
            return self.worker

        with tempfile.TemporaryDirectory(prefix="study_actor_") as tmp:
            root = Path(tmp)
            with tarfile.open(fileobj=io.BytesIO(data)) as tar:
                tar.extractall(root, filter="data")
            study = Study(root, specs, {})
            spec = study.by_name[name]
            study.folder(spec).mkdir(parents=True, exist_ok=True)
            why = study.run_spec(spec, runner_for)
            return why, pack(root, [study.folder(spec)])

    def close(self) -> None:
        self.worker.close()


class _Cluster:
    """The actors (name -> (driver, handle)) and the campaigns they run (ref -> (name, spec))."""

    def __init__(self, address: str, verbose: bool):
        import ray

        join_cluster(address, verbose)
        self.ray = ray
        self.actors: dict[str, tuple[str, object]] = {}
        self.flight: dict = {}
        self.started = 0

    @property
    def cpus(self) -> int:
        return max(1, int(self.ray.cluster_resources().get("CPU", 1)))

    def busy(self) -> set[str]:
        return {name for name, _ in self.flight.values()}

    def start(self, driver: str, spec, timeout_s: float = READY_TIMEOUT_S) -> str:
        """A new actor for ``driver`` built from ``spec`` (a WorkerSpec); its name."""
        self.started += 1
        actor = self.ray.remote(num_cpus=1, max_restarts=0)(CampaignActor)
        handle = actor.remote(spec, self.started)
        ((name, pid),) = ready([handle], f"a Ray worker for {driver}", timeout_s)
        self.actors[name] = (driver, handle)
        print(f"worker {name} ready for {driver} (pid {pid})", flush=True)
        return name

    def drop(self, name: str) -> None:
        _, handle = self.actors.pop(name)
        self.ray.kill(handle)

    def close(self) -> None:
        """Idle actors stop their graphs; busy ones are killed (their nodes follow by the
        parent-death signal). Then this process leaves the cluster."""
        busy = self.busy()
        stop_actors([h for n, (_, h) in self.actors.items() if n not in busy],
                    [h for n, (_, h) in self.actors.items() if n in busy])
        self.actors.clear()
        self.flight.clear()
        self.ray.shutdown()


def schedule(study, args) -> None:
    """Run every pending campaign of the study on the cluster at args.ray, up to args.workers
    actors at once (default: one per cluster CPU); one progress bar over the study."""
    from tqdm import tqdm

    from cli.workers import WorkerSpec

    cluster = _Cluster(args.ray, args.verbose)
    size = args.workers or cluster.cpus
    tries: collections.Counter = collections.Counter()
    done, total = study.progress()
    bar = tqdm(total=total, initial=done, unit="ep", desc="study", dynamic_ncols=True)
    try:
        while True:
            running = {s.name for _, s in cluster.flight.values()}
            pending = [s for s in study.pending() if s.name not in running]
            if not pending and not cluster.flight:
                break
            ready = [s for s in pending if study.ready(s)]
            _staff(cluster, ready, size, lambda s: WorkerSpec(s.config, args.driver_timeout,
                                                              args.verbose))
            for name, (driver, handle) in list(cluster.actors.items()):
                spec = next((s for s in ready if s.driver == driver), None)
                if name in cluster.busy() or spec is None:
                    continue
                ready.remove(spec)
                folders = [study.folder(spec)] + [study.folder(study.by_name[n])
                                                  for n in spec.sources]
                ref = handle.run.remote(study.specs, spec.name, pack(study.out, folders))
                cluster.flight[ref] = (name, spec)
            if not cluster.flight:
                raise ConfigError(f"{len(pending)} campaign(s) wait for sources that can't "
                                  f"run: {', '.join(s.name for s in pending[:3])}")
            finished, _ = cluster.ray.wait(list(cluster.flight), num_returns=1, timeout=POLL_S)
            for ref in finished:
                name, spec = cluster.flight.pop(ref)
                try:
                    why, data = cluster.ray.get(ref)
                except cluster.ray.exceptions.RayActorError as exc:
                    cluster.drop(name)
                    tries[spec.name] += 1
                    line = f"Ray worker {name} died running {spec.name}: {first_line(exc)}"
                    if tries[spec.name] >= MAX_TRIES:
                        raise EpisodeError(f"{line} ({MAX_TRIES} tries)") from None
                    bar.write(f"{line}; running it again ({tries[spec.name] + 1} of "
                              f"{MAX_TRIES})")
                    continue
                except cluster.ray.exceptions.RayTaskError as exc:
                    raise EpisodeError(f"{spec.name} failed on {name}: "
                                       f"{first_line(exc.cause or exc)}") from None
                install(data, study.out)
                bar.write(f"{spec.name}: " + (f"left out, its clean run is {why}" if why
                                              else f"complete on {name}"))
            bar.n, bar.total = study.progress()
            bar.set_postfix(workers=len(cluster.actors), running=len(cluster.flight))
            bar.refresh()
    finally:
        bar.close()
        cluster.close()


def _staff(cluster: _Cluster, ready: list, size: int, worker_spec) -> None:
    """Start actors for drivers with ready campaigns (the most waiting first) up to size; an
    idle actor whose driver has none ready gives its place to one that has."""
    want = collections.Counter(s.driver for s in ready)
    have = collections.Counter(d for d, _ in cluster.actors.values())
    busy = cluster.busy()
    for name, (driver, _) in list(cluster.actors.items()):
        if name not in busy and not want[driver] and any(want[d] > have[d] for d in want):
            cluster.drop(name)
            have[driver] -= 1
    while len(cluster.actors) < size:
        short = [d for d in want if want[d] > have[d]]
        if not short:
            return
        driver = max(short, key=lambda d: want[d] - have[d])
        cluster.start(driver, worker_spec(next(s for s in ready if s.driver == driver)))
        have[driver] += 1

