"""Episodes on a pool of workers, ROS-free: the jobs, their outcomes, the pool interface and
the in-process pool (the proposals that feed it: proposals.py).

A worker owns one complete graph and runs one episode at a time. Where it runs (this
process, a local process, a Ray actor: cli/workers.py) changes nothing here. The campaign
process stays the only writer of the store and the bags: a remote worker's bag comes back
as bytes and lands at its final path here.

Failures (``Outcome.kind``): an incomplete bag is re-run (any worker); a lost worker (its
process or one of its graph's nodes died) leaves the pool and its episode is re-run on
another; an episode that cannot run ends the campaign. Each episode gets ``MAX_TRIES``.
"""
from __future__ import annotations

import contextlib
import os
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from ..errors import AdverseError, EpisodeError
from ..recording.bags import PARTIAL
from ..recording.completeness import IncompleteBag

MAX_TRIES = 3                 # runs of one episode before the campaign gives up
OK, INCOMPLETE, LOST, FAILED = "ok", "incomplete", "lost", "failed"


class WorkerLost(EpisodeError):
    """The worker running an episode died (its process, or a node of its graph)."""


@dataclass(frozen=True)
class EpisodeJob:
    """One episode to run. pattern: Pattern.to_dict(); region: a concrete region name;
    metadata: what the bag's metadata record holds."""

    name: str                          # bag stem: baseline, target_curve, attack_0003
    role: str                          # baseline | target | attack
    pattern: dict
    region: str
    command_override: int = 0
    metadata: dict = field(default_factory=dict)
    index: int | None = None           # attack index (None for references)
    vector: tuple[float, ...] = ()     # the full search vector of an attack
    propose_s: float | None = None     # [s] CPU the search took to propose it
    proposer: str | None = None        # who proposed it (bo, or its warmup / fallback)
    wait_s: float | None = None        # [s] the worker waited for its proposal


@dataclass(frozen=True)
class Outcome:
    """What came back for a job. bag: the bag's bytes from a remote worker (None: the
    worker wrote it at its final path). kind: OK, INCOMPLETE, LOST or FAILED (error says
    why)."""

    job: EpisodeJob
    worker: str
    kind: str = OK
    summary: dict | None = None
    bag: bytes | None = None
    error: str = ""


class EpisodePool(Protocol):
    """Workers that run jobs. ``size``: workers alive; ``busy``: jobs in flight."""

    size: int
    busy: int

    def submit(self, job: EpisodeJob, bag_path: Path) -> None:
        """Start ``job`` on an idle worker; its bag goes to ``bag_path`` (final name)."""

    def wait(self) -> Outcome:
        """Block until a job in flight finishes (or its worker dies) and return it."""


def outcome_of(exc: BaseException) -> tuple[str, str]:
    """(kind, message) of an exception a worker raised while running an episode."""
    if isinstance(exc, IncompleteBag):
        return INCOMPLETE, str(exc)
    if isinstance(exc, WorkerLost):
        return LOST, str(exc)
    if isinstance(exc, AdverseError):
        return FAILED, str(exc) or type(exc).__name__
    return FAILED, f"{type(exc).__name__}: {exc}"


class InlinePool:
    """One worker in this process: an EpisodeRunner (campaign.EpisodeRunner) run when the
    campaign waits. A lost worker leaves the pool empty, which ends the campaign."""

    def __init__(self, runner, name: str = "local:0"):
        self.runner, self.name = runner, name
        self.size, self._queue = 1, deque()

    @property
    def busy(self) -> int:
        return len(self._queue)

    def submit(self, job: EpisodeJob, bag_path: Path) -> None:
        if self.size == 0 or self._queue:
            raise EpisodeError("the in-process worker is not idle")
        self._queue.append((job, Path(bag_path)))

    def wait(self) -> Outcome:
        from ..patterns.families import Pattern

        job, bag = self._queue.popleft()
        try:
            s = self.runner.run(Pattern.from_dict(job.pattern), bag, job.metadata,
                                job.command_override, region=job.region)
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as exc:  # noqa: B036 - every failure becomes an outcome
            kind, message = outcome_of(exc)
            if kind == LOST:
                self.size = 0
            return Outcome(job, self.name, kind, error=message)
        return Outcome(job, self.name, OK, summary=s)


def land_bag(path: Path, data: bytes) -> Path:
    """Write a bag's bytes to ``path`` atomically (``.partial``, fsync, rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + PARTIAL)
    try:
        with open(partial, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(partial, path)
    except BaseException:
        with contextlib.suppress(OSError):
            partial.unlink()
        raise
    return path
