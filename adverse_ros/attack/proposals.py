"""Attack proposals for N workers under the order rule that keeps them deterministic.

With ``lag`` L, attack proposal i is a function of the results of attacks 0 .. i - L and the
points of attacks i - L + 1 .. i - 1 (pending: told to the search as in flight), whatever
order episodes finish in. So the same seed and the same L give the same proposals, and a
resumed campaign recomputes a missing proposal from the stored rows alone. A campaign runs
with L = N workers + a lead: with lead 1, proposal i is ready while the N episodes before it
run, so it is computed beside them (in a proposal process) and a worker that finishes starts
its next episode at once. L = 1 is the sequential search. Strategies that never look at
values (random, grid) take every earlier point as pending and never wait.
"""
from __future__ import annotations

import importlib
import multiprocessing
import signal
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Callable

import numpy as np

from ..errors import AdverseError

PROPOSAL_LEAD = 1       # proposals computed ahead of the workers (new campaigns)


def propose_once(make_strategy: Callable, told_x: np.ndarray, told_y: np.ndarray,
                 pending: np.ndarray | None) -> tuple[np.ndarray, str, float]:
    """One proposal from a fresh strategy told (told_x, told_y), with ``pending`` in flight:
    (x (d,), who proposed it, CPU seconds it took)."""
    t0 = time.process_time()
    strategy = make_strategy()
    if len(told_x):
        strategy.tell(told_x, told_y)
    x = strategy.ask(1, pending=pending)[0]
    return x, strategy.proposer, time.process_time() - t0


def _proposal_process(imports: tuple[str, ...]) -> None:
    # Ctrl-C is the campaign's to handle; one torch thread leaves the cores to the workers.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import torch
    torch.set_num_threads(1)
    for name in imports:                # while the references run, not at the first proposal
        importlib.import_module(name)


def proposal_process(imports: tuple[str, ...] = ()) -> ProcessPoolExecutor:
    """A process that computes proposals beside the episodes, ``imports`` loaded at its start
    (spawned: the campaign process holds threads of torch and ROS that a fork would copy
    mid-flight)."""
    return ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_proposal_process, initargs=(tuple(imports),))


class ProposalBook:
    """Attack proposals in index order under the order rule (module docstring).

    make_strategy: () -> a fresh SearchStrategy (same seed and options every call; picklable
    when an executor is given). lag: L >= 1; None for strategies that never look at values.
    executor: where ``prefetch`` computes proposals ahead (None: ``take`` computes them).
    x / y: every attack's search vector (d,) and objective, by index.
    """

    def __init__(self, make_strategy: Callable, lag: int | None,
                 executor: ProcessPoolExecutor | None = None, log=lambda line: None):
        if lag is not None and lag < 1:
            raise AdverseError(f"lag must be >= 1 or None, got {lag}")
        self.make_strategy, self.lag, self.executor, self.log = make_strategy, lag, executor, log
        self.x: dict[int, np.ndarray] = {}
        self.y: dict[int, float] = {}
        self.proposer: dict[int, str] = {}     # who proposed each (SearchStrategy.proposer)
        self.cpu_s: dict[int, float] = {}      # [s] CPU each proposal took
        self._ahead: dict[int, Future] = {}
        self.made_ahead: set[int] = set()      # indices whose proposal was computed ahead

    def ready(self, index: int) -> bool:
        """Whether proposal ``index`` can be made now: the results it uses are in."""
        if any(j not in self.x for j in range(index)):
            return False
        return self.lag is None or all(j in self.y for j in range(index - self.lag + 1))

    def _inputs(self, index: int):
        if not self.ready(index):
            raise AdverseError(f"proposal {index} is not ready (results missing)")
        told = 0 if self.lag is None else max(0, index - self.lag + 1)
        pending = [self.x[j] for j in range(told, index)]
        return (self.make_strategy, np.array([self.x[j] for j in range(told)]),
                np.array([self.y[j] for j in range(told)]),
                np.array(pending) if pending else None)

    def _keep(self, index: int, made: tuple) -> np.ndarray:
        self.x[index], self.proposer[index], self.cpu_s[index] = made
        return self.x[index]

    def propose(self, index: int) -> np.ndarray:
        """Proposal ``index`` (d,), from results 0 .. index - lag and the points after."""
        return self._keep(index, propose_once(*self._inputs(index)))

    def prefetch(self, index: int) -> None:
        """Start computing proposal ``index`` in the executor, if it is ready and not yet made
        or started (a no-op without an executor)."""
        if (self.executor is None or index in self.x or index in self._ahead
                or not self.ready(index)):
            return
        try:
            self._ahead[index] = self.executor.submit(propose_once, *self._inputs(index))
        except (BrokenProcessPool, RuntimeError) as exc:
            self._lost(exc)

    def take(self, index: int) -> tuple[np.ndarray, float]:
        """Proposal ``index`` and how long the caller waited for it [s] (computed here when it
        was not started ahead; a lost proposal process is replaced by this one)."""
        t0 = time.perf_counter()
        ahead = self._ahead.pop(index, None)
        if ahead is not None:
            try:
                x = self._keep(index, ahead.result())
                self.made_ahead.add(index)
                return x, time.perf_counter() - t0
            except BrokenProcessPool as exc:
                self._lost(exc)
        return self.propose(index), time.perf_counter() - t0

    def _lost(self, exc: BaseException) -> None:
        self.log(f"the proposal process stopped ({type(exc).__name__}); proposing in the "
                 f"campaign process from here (same proposals, not ahead)")
        self.close()

    def close(self) -> None:
        """Stop the executor (proposals in flight are dropped: they are recomputed)."""
        if self.executor is not None:
            self.executor.shutdown(wait=False, cancel_futures=True)
        self.executor, self._ahead = None, {}
