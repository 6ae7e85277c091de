"""Attack proposals for N workers under the order rule that keeps them deterministic.

With ``lag`` N (the configured number of workers), attack proposal i is a function of the
results of attacks 0 .. i - N and the points of attacks i - N + 1 .. i - 1 (pending: told to
the search as in flight), whatever order episodes finish in. So the same seed and the same N
give the same proposals, and a resumed campaign recomputes a missing proposal from the stored
rows alone. N = 1 is the sequential search. Strategies that never look at values (random,
grid) take every earlier point as pending and never wait.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import AdverseError


class ProposalBook:
    """Attack proposals in index order under the order rule (module docstring).

    make_strategy: () -> a fresh SearchStrategy (same seed and options every call).
    lag: the configured number of workers N >= 1; None for strategies that never look at
    values. x / y: every attack's search vector (d,) and objective, by index.
    """

    def __init__(self, make_strategy: Callable, lag: int | None):
        if lag is not None and lag < 1:
            raise AdverseError(f"lag must be >= 1 or None, got {lag}")
        self.make_strategy, self.lag = make_strategy, lag
        self.x: dict[int, np.ndarray] = {}
        self.y: dict[int, float] = {}
        self.proposer: dict[int, str] = {}     # who proposed each (SearchStrategy.proposer)

    def ready(self, index: int) -> bool:
        """Whether proposal ``index`` can be made now: the results it uses are in."""
        if any(j not in self.x for j in range(index)):
            return False
        return self.lag is None or all(j in self.y for j in range(index - self.lag + 1))

    def propose(self, index: int) -> np.ndarray:
        """Proposal ``index`` (d,), from results 0 .. index - lag and the points after."""
        if not self.ready(index):
            raise AdverseError(f"proposal {index} is not ready (results missing)")
        told = 0 if self.lag is None else max(0, index - self.lag + 1)
        strategy = self.make_strategy()
        if told:
            strategy.tell(np.array([self.x[j] for j in range(told)]),
                          np.array([self.y[j] for j in range(told)]))
        pending = [self.x[j] for j in range(told, index)]
        x = strategy.ask(1, pending=np.array(pending) if pending else None)[0]
        self.x[index] = x
        self.proposer[index] = strategy.proposer
        return x
