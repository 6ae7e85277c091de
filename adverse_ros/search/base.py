"""Common interface of the search strategies: ask for points, tell their objective values.

Proposals are a pure function of (constructor arguments incl. seed, the data told so far):
``ask`` does not change the strategy's state, so asking twice without telling returns the
same rows. That makes campaigns resumable: build a fresh strategy with the same arguments,
``tell`` it the whole history (in one call or many), and the next ``ask`` returns exactly
what the uninterrupted run would have proposed. Objective values are maximised.

Categorical dimensions (``categorical``: their indices) hold a category number 0 .. k - 1,
with bounds [0, k - 1] (k >= 2); the campaign uses one for ``--region any``. Every strategy
proposes whole numbers there; how each models them is said in its module.

Periodic dimensions (``periodic``: their indices, e.g. a line's rotation) wrap around: low and
high are the same point, the period is high - low. Every strategy is told them (``periodic``);
the grid does not take both ends, the others may still treat them as an interval.
"""
from __future__ import annotations

import copy
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from adverse_ros.errors import ConfigError


class SearchExhausted(ConfigError):
    """The strategy has no points left to propose (e.g. the grid is fully enumerated)."""


def check_int(name: str, value: object, minimum: int) -> int:
    """``value`` as an int >= ``minimum``; ConfigError otherwise (bools rejected)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ConfigError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}, got {value}")
    return int(value)


class SearchStrategy(ABC):
    """Black-box maximiser over a box.

    bounds: (d, 2) float, row i = [low_i, high_i] with low_i < high_i, finite (any units,
    e.g. pattern parameters in px / degrees). seed: int >= 0. categorical: indices of
    dimensions that hold a category 0 .. k - 1 (bounds exactly [0, k - 1], k >= 2).
    periodic: indices of dimensions that wrap around (period high - low), none categorical.
    """

    name: ClassVar[str] = "base"
    OPTIONS: ClassVar[tuple[str, ...]] = ()
    # False: proposals depend on how many points were told, never on their values (random,
    # grid), so pending points simply count as told and parallel proposals need no waiting.
    USES_VALUES: ClassVar[bool] = True
    # Modules its proposals import on first use; a proposal process imports them at start.
    IMPORTS: ClassVar[tuple[str, ...]] = ()

    def __init__(self, bounds: np.ndarray, seed: int = 0, categorical: Sequence[int] = (),
                 periodic: Sequence[int] = ()) -> None:
        # Who made the last proposal: the strategy itself, or a stand-in it fell back to
        # (bo: "warmup" Sobol points, "fallback" Sobol points when the model failed).
        self.proposer = self.name
        b = np.array(bounds, dtype=np.float64)
        if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
            raise ConfigError(f"bounds must have shape (d, 2) with d >= 1, got {b.shape}")
        if not np.isfinite(b).all():
            raise ConfigError("bounds must be finite")
        if not (b[:, 0] < b[:, 1]).all():
            raise ConfigError(f"bounds must have low < high in every row, got {b.tolist()}")
        b.setflags(write=False)
        self._bounds = b
        self._seed = check_int("seed", seed, 0)
        cat = sorted({check_int("categorical dimension", i, 0) for i in categorical})
        for i in cat:
            if i >= b.shape[0] or b[i, 0] != 0.0 or b[i, 1] != round(b[i, 1]):
                raise ConfigError(f"categorical dimension {i} needs bounds [0, k - 1] with a "
                                  f"whole k >= 2 among {b.shape[0]} dimensions")
        self._cat = tuple(cat)
        self._set_periodic(periodic)
        self._x = np.empty((0, b.shape[0]), dtype=np.float64)
        self._y = np.empty((0,), dtype=np.float64)

    def _set_periodic(self, periodic: Sequence[int]) -> None:
        per = sorted({check_int("periodic dimension", i, 0) for i in periodic})
        for i in per:
            if i >= self.d or i in self._cat:
                raise ConfigError(f"periodic dimension {i} must be one of the {self.d} "
                                  f"dimensions and not categorical")
        self._periodic = tuple(per)

    # ------------------------------------------------------------------ properties
    @property
    def bounds(self) -> np.ndarray:
        """(d, 2) float64, read-only."""
        return self._bounds

    @property
    def d(self) -> int:
        return int(self._bounds.shape[0])

    @property
    def seed(self) -> int:
        return self._seed

    @property
    def categorical(self) -> tuple[int, ...]:
        """Indices of the categorical dimensions, ascending."""
        return self._cat

    @property
    def periodic(self) -> tuple[int, ...]:
        """Indices of the periodic dimensions, ascending."""
        return self._periodic

    def n_categories(self, i: int) -> int:
        """k of categorical dimension i."""
        return int(self._bounds[i, 1]) + 1

    @property
    def n_told(self) -> int:
        return int(self._y.shape[0])

    @property
    def x_told(self) -> np.ndarray:
        """(n_told, d) float64 copy of the told points."""
        return self._x.copy()

    @property
    def y_told(self) -> np.ndarray:
        """(n_told,) float64 copy of the told values."""
        return self._y.copy()

    @property
    def best(self) -> tuple[np.ndarray, float] | None:
        """(x_best (d,), y_best) of the highest value told (first on ties), None if nothing told."""
        if self.n_told == 0:
            return None
        i = int(np.argmax(self._y))
        return self._x[i].copy(), float(self._y[i])

    # ------------------------------------------------------------------ ask / tell
    def first_model_proposal(self, lag: int) -> int:
        """The first attack index whose proposal can use a model, proposing with ``lag``
        (attack/proposals.py); the ones before are cheap. Here: the first."""
        return 0

    def ask(self, n: int = 1, pending: np.ndarray | None = None) -> np.ndarray:
        """Next ``n`` proposals, (n, d) float64, every row within bounds (see subclasses).
        pending: (m, d) points proposed earlier whose values are not told yet (episodes in
        flight on other workers); the proposals are a pure function of (seed, told, pending)."""
        n = check_int("n", n, 1)
        p = np.empty((0, self.d)) if pending is None else \
            np.asarray(pending, dtype=np.float64).reshape(-1, self.d)
        x = self._propose(n) if not len(p) else self._propose_pending(n, p)
        x = np.asarray(x, dtype=np.float64).reshape(-1, self.d)
        x = np.clip(x, self._bounds[:, 0], self._bounds[:, 1])
        x[:, self._cat] = np.round(x[:, self._cat])
        return x

    def tell(self, x: np.ndarray, y: np.ndarray) -> None:
        """Record evaluations. x: (n, d) (or (d,) for one point), y: (n,) finite values."""
        xa = np.array(x, dtype=np.float64)
        if xa.ndim == 1:
            xa = xa.reshape(1, -1)
        ya = np.array(y, dtype=np.float64).reshape(-1)
        if xa.ndim != 2 or xa.shape[1] != self.d:
            raise ConfigError(f"x must have shape (n, {self.d}), got {np.shape(x)}")
        if ya.shape[0] != xa.shape[0]:
            raise ConfigError(f"y must have shape ({xa.shape[0]},), got {np.shape(y)}")
        if not (np.isfinite(xa).all() and np.isfinite(ya).all()):
            raise ConfigError("x and y must be finite")
        span = self._bounds[:, 1] - self._bounds[:, 0]
        tol = 1e-9 * span
        if ((xa < self._bounds[:, 0] - tol) | (xa > self._bounds[:, 1] + tol)).any():
            raise ConfigError(f"x must lie within bounds {self._bounds.tolist()}")
        xa = np.clip(xa, self._bounds[:, 0], self._bounds[:, 1])
        if (np.abs(xa[:, self._cat] - np.round(xa[:, self._cat])) > 1e-9).any():
            raise ConfigError(f"categorical dimensions {list(self._cat)} must hold whole numbers")
        xa[:, self._cat] = np.round(xa[:, self._cat])
        self._x = np.concatenate([self._x, xa])
        self._y = np.concatenate([self._y, ya])

    def _propose_pending(self, n: int, pending: np.ndarray) -> np.ndarray:
        """Proposals with ``pending`` points in flight. Here: they count as told, which is
        exact only where the told values are unused; a strategy that uses them overrides this."""
        if self.USES_VALUES:
            raise NotImplementedError(f"{type(self).__name__} cannot propose with pending points")
        ahead = copy.copy(self)
        ahead._x = np.concatenate([self._x, pending])
        ahead._y = np.concatenate([self._y, np.zeros(len(pending))])
        return ahead._propose(n)

    @abstractmethod
    def _propose(self, n: int) -> np.ndarray:
        """(n', d) proposals from (seed, told data); n' == n unless documented otherwise."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(d={self.d}, seed={self._seed}, n_told={self.n_told})"
