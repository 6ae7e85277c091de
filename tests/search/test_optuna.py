"""Optuna's samplers as strategies: bounds, seeding, exact resume, pending points, and that each
beats random search on a cheap function with a known optimum."""
import numpy as np
import pytest
import torch

from adverse_ros.attack.config import OPTIMIZERS
from adverse_ros.errors import ConfigError
from adverse_ros.search import STRATEGIES, make_strategy
from test_strategies import run as ask_and_tell

torch.set_num_threads(1)

NAMES = ["tpe", "cmaes", "optuna_gp", "halton"]
# optuna_gp fits a GP per proposal (~1 s here): fewer steps, a short warm-up.
STEPS = {"tpe": 8, "cmaes": 8, "optuna_gp": 3, "halton": 8}
OPTS = {"tpe": {"warmup": 3}, "optuna_gp": {"warmup": 2}, "cmaes": {}, "halton": {}}
# Pattern-like box (px, deg) plus a 3-way region index; CMA-ES takes no categorical dimension.
BOUNDS = np.array([[0.0, 200.0], [-90.0, 90.0], [0.0, 2.0]])


def space(name):
    if name == "cmaes":
        return BOUNDS[:2], []
    return BOUNDS, [2]


def objective(x):
    x = np.atleast_2d(x)
    return -((x[:, 0] - 130.0) / 200.0) ** 2 - ((x[:, 1] - 20.0) / 180.0) ** 2 \
        - 0.1 * (x[:, -1] != 1.0)


def make(name, seed=0):
    bounds, cat = space(name)
    return make_strategy(name, bounds, seed=seed, categorical=cat, **OPTS[name])


def run(strategy, steps, n):
    return ask_and_tell(strategy, steps, n, objective)


def test_registered_as_optimizers():
    assert set(NAMES) <= set(STRATEGIES) and set(NAMES) <= set(OPTIMIZERS)


@pytest.mark.parametrize("name", NAMES)
def test_within_bounds_whole_categories_distinct(name):
    bounds, cat = space(name)
    x = np.concatenate(run(make(name, seed=3), STEPS[name], n=2))
    assert x.shape == (2 * STEPS[name], len(bounds))
    assert (x >= bounds[:, 0]).all() and (x <= bounds[:, 1]).all()
    assert np.array_equal(x[:, cat], np.round(x[:, cat]))
    # every proposal is new (a sampler stuck on its seed's first draw would repeat one)
    assert len(np.unique(x[:, :2], axis=0)) == len(x)


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_proposals_different_seed_differs(name):
    a1 = np.concatenate(run(make(name, seed=7), STEPS[name], 1))
    a2 = np.concatenate(run(make(name, seed=7), STEPS[name], 1))
    a3 = np.concatenate(run(make(name, seed=8), STEPS[name], 1))
    np.testing.assert_array_equal(a1, a2)
    assert not np.allclose(a1, a3)


@pytest.mark.parametrize("name", NAMES)
def test_resumes_exactly_from_the_told_history(name):
    steps = STEPS[name]
    full = make(name, seed=11)
    asked = run(full, steps, n=2)
    for cut in sorted({1, steps // 2, steps - 1}):
        fresh = make(name, seed=11)
        hx = np.concatenate(asked[:cut])
        # told in two chunks, as a campaign replaying its store may
        fresh.tell(hx[:1], objective(hx[:1]))
        fresh.tell(hx[1:], objective(hx[1:]))
        np.testing.assert_array_equal(fresh.ask(2), asked[cut], err_msg=f"cut={cut}")
    assert np.array_equal(full.ask(2), full.ask(2))      # ask leaves the strategy as it was
    assert full.n_told == 2 * steps


@pytest.mark.parametrize("name", NAMES)
def test_pending_points_are_deterministic_and_not_reproposed(name):
    s = make(name, seed=2)
    run(s, STEPS[name] // 2, n=1)
    first = s.ask(1)
    with_pending = s.ask(1, pending=first)
    np.testing.assert_array_equal(with_pending, s.ask(1, pending=first))
    assert not np.array_equal(with_pending, first)
    if name == "halton":  # values unused: a pending point counts as told
        told = make(name, seed=2)
        run(told, STEPS[name] // 2, n=1)
        told.tell(first, [0.0])
        np.testing.assert_array_equal(told.ask(1), with_pending)


def test_cmaes_refuses_categorical_and_options_are_checked():
    with pytest.raises(ConfigError, match="categorical"):
        make_strategy("cmaes", BOUNDS, categorical=[2])
    with pytest.raises(ConfigError, match="warmup"):
        make_strategy("tpe", BOUNDS, warmup=-1)
    with pytest.raises(ConfigError, match="unknown option"):
        make_strategy("halton", BOUNDS, warmup=3)


# 4-d sphere with its optimum (value 0) off-centre: smooth and unimodal, the setting every one
# of these samplers is meant for; random search gets the same budget and seeds.
CENTRE = np.array([0.71, 0.23, 0.58, 0.36])


def sphere(x):
    return -np.sum((x - CENTRE) ** 2, axis=1)


def median_regret(name, budget, seeds, **opts):
    regrets = []
    for seed in range(seeds):
        s = make_strategy(name, np.array([[0.0, 1.0]] * 4), seed=seed, **opts)
        for _ in range(budget):
            x = s.ask(1)
            s.tell(x, sphere(x))
        regrets.append(-s.best[1])
    return float(np.median(regrets))


@pytest.mark.parametrize("name", ["tpe", "cmaes", "halton"])
def test_beats_random_on_a_known_optimum(name):
    opts = {"warmup": 5} if name == "tpe" else {}
    assert median_regret(name, 40, 5, **opts) < median_regret("random", 40, 5)


@pytest.mark.slow
def test_optuna_gp_beats_random_on_a_known_optimum():
    assert median_regret("optuna_gp", 20, 5, warmup=5) < median_regret("random", 20, 5)
