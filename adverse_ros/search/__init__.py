"""Search strategies over attack-pattern parameters: random, grid, Bayesian optimisation, Optuna's
samplers (optuna_samplers.py: tpe, cmaes, optuna_gp, halton), BO with rotation wrapped
(bo_wrap) and the white-box gradient rounds
(gradient.py: handed its optimiser by the campaign).

All share ``SearchStrategy``'s ask/tell interface (maximisation, resumable by replaying the
told history). ``make_strategy`` builds one by name.
"""
from __future__ import annotations


import numpy as np

from adverse_ros.errors import ConfigError
from adverse_ros.search.base import SearchExhausted, SearchStrategy
from adverse_ros.search.bo import BayesOpt, BayesOptWrapped
from adverse_ros.search.gradient import GradientSearch
from adverse_ros.search.grid import GridSearch
from adverse_ros.search.optuna_samplers import TPE, CmaEs, Halton, OptunaGP
from adverse_ros.search.random_search import RandomSearch

STRATEGIES: dict[str, type[SearchStrategy]] = {
    cls.name: cls for cls in (RandomSearch, GridSearch, BayesOpt, BayesOptWrapped,
                              GradientSearch, TPE, CmaEs, OptunaGP, Halton)
}


def make_strategy(name: str, bounds: np.ndarray, seed: int = 0, categorical=(), periodic=(),
                  **options) -> SearchStrategy:
    """Strategy ``name`` (a key of STRATEGIES: "random", "grid", "bo", "tpe", ...) over
    bounds (d, 2) with its options; categorical: indices of dimensions holding a category 0 .. k - 1, periodic:
    indices of dimensions that wrap around (see base.py)."""
    cls = STRATEGIES.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ConfigError(f"search strategy must be one of {sorted(STRATEGIES)}, got {name!r}")
    unknown = sorted(set(options) - set(cls.OPTIONS))
    if unknown:
        allowed = ", ".join(cls.OPTIONS) or "none"
        raise ConfigError(f"unknown option(s) {unknown} for search strategy {name!r}; "
                          f"allowed: {allowed}")
    return cls(bounds, seed=seed, categorical=categorical, periodic=periodic, **options)


__all__ = ["TPE", "BayesOpt", "BayesOptWrapped", "CmaEs", "GradientSearch", "GridSearch",
           "Halton", "OptunaGP", "RandomSearch", "STRATEGIES", "SearchExhausted", "SearchStrategy", "make_strategy"]
