"""Uniform random search within the bounds."""
from __future__ import annotations

import numpy as np

from adverse_ros.search.base import SearchStrategy


class RandomSearch(SearchStrategy):
    """Independent uniform draws in the box.

    The rows of ``ask(n)`` come from ``np.random.default_rng([seed, n_told])``, so they
    depend only on the seed and how many evaluations have been told (resumable). A
    categorical dimension takes category floor(u * k) of the same uniform draw u: uniform
    over the k categories.
    """

    name = "random"
    OPTIONS = ()
    USES_VALUES = False

    def _propose(self, n: int) -> np.ndarray:
        rng = np.random.default_rng([self.seed, self.n_told])
        low, high = self.bounds[:, 0], self.bounds[:, 1]
        u = rng.random((n, self.d))
        x = low + u * (high - low)
        for i in self.categorical:
            k = self.n_categories(i)
            x[:, i] = np.minimum(np.floor(u[:, i] * k), k - 1)
        return x
