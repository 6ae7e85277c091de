"""Exhaustive grid search over the Cartesian product of per-dimension levels."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from adverse_ros.errors import ConfigError
from adverse_ros.search.base import SearchExhausted, SearchStrategy, check_int


class GridSearch(SearchStrategy):
    """Full-factorial grid, enumerated in a fixed order (first dimension slowest).

    resolution: int or sequence of d ints, each >= 1 (default 5): levels per dimension,
    ``np.linspace(low, high, r)`` including both ends; r == 1 gives the midpoint. A
    categorical dimension always takes each of its k categories (its resolution is k).
    The next grid index is ``n_told`` (the strategy assumes it is told its own proposals in
    order, as a campaign does). ``ask(n)`` returns min(n, remaining) rows and raises
    ``SearchExhausted`` once nothing remains. The seed is accepted but unused.
    """

    name = "grid"
    OPTIONS = ("resolution",)
    USES_VALUES = False

    def __init__(self, bounds: np.ndarray, seed: int = 0,
                 resolution: int | Sequence[int] = 5, categorical: Sequence[int] = ()) -> None:
        super().__init__(bounds, seed, categorical)
        if isinstance(resolution, (int, np.integer)) and not isinstance(resolution, bool):
            res = [check_int("resolution", resolution, 1)] * self.d
        elif isinstance(resolution, Sequence) and not isinstance(resolution, str):
            if len(resolution) != self.d:
                raise ConfigError(f"resolution must be an int or {self.d} ints (one per "
                                  f"dimension), got {len(resolution)} values")
            res = [check_int(f"resolution[{i}]", r, 1) for i, r in enumerate(resolution)]
        else:
            raise ConfigError(f"resolution must be an int >= 1 or a sequence of {self.d} ints, "
                              f"got {resolution!r}")
        for i in self.categorical:
            res[i] = self.n_categories(i)
        self._res = tuple(res)
        self._levels = [
            np.array([(lo + hi) / 2.0]) if r == 1 else np.linspace(lo, hi, r)
            for (lo, hi), r in zip(self.bounds, self._res)
        ]

    @property
    def resolution(self) -> tuple[int, ...]:
        return self._res

    @property
    def size(self) -> int:
        """Total number of grid points, prod(resolution)."""
        return int(np.prod(self._res, dtype=np.int64))

    @property
    def remaining(self) -> int:
        """Grid points not yet proposed-and-told, max(0, size - n_told)."""
        return max(0, self.size - self.n_told)

    def point(self, index: int) -> np.ndarray:
        """Grid point number ``index`` (0 <= index < size), (d,) float64."""
        index = check_int("index", index, 0)
        if index >= self.size:
            raise ConfigError(f"index must be in [0, {self.size - 1}], got {index}")
        idx = np.unravel_index(index, self._res)  # C order: first dimension slowest
        return np.array([lv[i] for lv, i in zip(self._levels, idx)], dtype=np.float64)

    def _propose(self, n: int) -> np.ndarray:
        if self.remaining == 0:
            raise SearchExhausted(f"grid of {self.size} points is exhausted "
                                  f"(n_told={self.n_told})")
        start = self.n_told
        stop = min(self.size, start + n)
        return np.stack([self.point(i) for i in range(start, stop)])
