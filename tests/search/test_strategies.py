"""Properties shared by all strategies: bounds, seeding, resume by history replay, factory."""
import numpy as np
import pytest
import torch

from adverse_ros.errors import AdverseError, ConfigError
from adverse_ros.search import STRATEGIES, SearchStrategy, make_strategy

torch.set_num_threads(1)

BOUNDS = [
    np.array([[0.0, 1.0]]),
    np.array([[0.0, 200.0], [0.0, 180.0]]),
    np.array([[-5.0, 10.0], [1e-3, 2e-3], [-1e4, 1e4]]),
]
# Small acquisition settings keep the BO tests fast; behaviour is the same code path.
FAST = {"random": {}, "grid": {"resolution": 25},
        "bo": {"warmup": 3, "num_restarts": 2, "raw_samples": 32, "mc_samples": 32},
        "tpe": {"warmup": 3}, "cmaes": {}, "halton": {}, "optuna_gp": {"warmup": 2}}
MODELLED = ("bo", "optuna_gp")     # about a second a proposal: fewer steps

# The gradient strategy is handed its round optimiser: tests/whitebox/test_gradient_search.py.
# bo_wrap is bo with wrap set (these boxes have no periodic dimension): tests/search/test_bo.py.
BLACK_BOX = sorted(set(STRATEGIES) - {"gradient", "bo_wrap"})

def objective(x):
    """Smooth test function on any box, (n, d) -> (n,)."""
    x = np.atleast_2d(x)
    return -np.sum(np.sin(0.37 * x + 0.5) ** 2, axis=1) + 0.01 * x[:, 0]


def run(strategy: SearchStrategy, steps: int, n: int = 1, f=None) -> list[np.ndarray]:
    """``steps`` rounds of ask(n) and tell(f(x)) (f: this module's objective); the asked rows."""
    asked = []
    for _ in range(steps):
        x = strategy.ask(n)
        asked.append(x)
        strategy.tell(x, (f or objective)(x))
    return asked


@pytest.mark.parametrize("name", BLACK_BOX)
@pytest.mark.parametrize("bounds", BOUNDS, ids=["1d", "200x180", "mixed3d"])
def test_proposals_within_bounds(name, bounds):
    s = make_strategy(name, bounds, seed=3, **FAST[name])
    for x in run(s, 6 if name in MODELLED else 12, n=2):
        assert x.dtype == np.float64 and x.shape[1] == len(bounds)
        assert (x >= bounds[:, 0]).all() and (x <= bounds[:, 1]).all()
    assert s.n_told == (12 if name in MODELLED else 24)
    xb, yb = s.best
    assert yb == s.y_told.max() and np.array_equal(xb, s.x_told[np.argmax(s.y_told)])


@pytest.mark.parametrize("name", ["random", "bo"])
def test_same_seed_same_proposals_different_seed_differs(name):
    b = BOUNDS[1]
    a1 = run(make_strategy(name, b, seed=7, **FAST[name]), 5)
    a2 = run(make_strategy(name, b, seed=7, **FAST[name]), 5)
    a3 = run(make_strategy(name, b, seed=8, **FAST[name]), 5)
    np.testing.assert_array_equal(np.concatenate(a1), np.concatenate(a2))
    assert not np.allclose(np.concatenate(a1), np.concatenate(a3))


@pytest.mark.parametrize("name", BLACK_BOX)
@pytest.mark.parametrize("n", [1, 2])
def test_resume_by_history_replay(name, n):
    b = BOUNDS[1]
    steps = 6 if name == "bo" else 8
    full = make_strategy(name, b, seed=11, **FAST[name])
    asked = run(full, steps, n)
    for cut in (0, 1, steps // 2, steps - 1):
        fresh = make_strategy(name, b, seed=11, **FAST[name])
        if cut:
            hx = np.concatenate(asked[:cut])
            fresh.tell(hx, objective(hx))
        np.testing.assert_array_equal(fresh.ask(n), asked[cut], err_msg=f"cut={cut}")
    # ask is stateless; telling in chunks equals telling at once
    assert np.array_equal(full.ask(n), full.ask(n))
    chunked = make_strategy(name, b, seed=11, **FAST[name])
    for x in asked:
        chunked.tell(x, objective(x))
    np.testing.assert_array_equal(chunked.ask(n), full.ask(n))


def test_random_is_uniform_in_box():
    b = np.array([[10.0, 20.0], [-3.0, -1.0]])
    x = make_strategy("random", b, seed=0).ask(4000)
    assert (np.abs(x.mean(0) - b.mean(1)) < 0.05 * (b[:, 1] - b[:, 0])).all()
    assert x[:, 0].min() < 10.1 and x[:, 0].max() > 19.9


def test_factory_and_argument_errors():
    b = BOUNDS[1]
    with pytest.raises(ConfigError, match="bo.*grid.*random"):
        make_strategy("cma", b)
    with pytest.raises(ConfigError, match="resolution"):
        make_strategy("random", b, resolution=3)
    with pytest.raises(ConfigError, match="warmup"):
        make_strategy("grid", b, warmup=3)
    with pytest.raises(ConfigError, match="warmup"):
        make_strategy("bo", b, warmup=-1)
    for bad in ([[0, 1, 2]], [[1.0, 0.0]], [[0.0, np.inf]], [[0.0, 0.0]], np.zeros((0, 2))):
        with pytest.raises(ConfigError, match="bounds"):
            make_strategy("random", np.array(bad, dtype=float))
    s = make_strategy("random", b, seed=0)
    for bad_seed in (-1, 1.5, True):
        with pytest.raises(ConfigError, match="seed"):
            make_strategy("random", b, seed=bad_seed)
    with pytest.raises(ConfigError, match="n must"):
        s.ask(0)
    with pytest.raises(ConfigError, match="x must have shape"):
        s.tell(np.zeros((2, 3)), np.zeros(2))
    with pytest.raises(ConfigError, match="y must have shape"):
        s.tell(np.zeros((2, 2)), np.zeros(3))
    with pytest.raises(ConfigError, match="finite"):
        s.tell(np.zeros((1, 2)), [np.nan])
    with pytest.raises(ConfigError, match="within bounds"):
        s.tell(np.array([[201.0, 0.0]]), [1.0])
    assert s.best is None and issubclass(ConfigError, AdverseError)
    s.tell(np.array([5.0, 6.0]), 2.0)  # single point as (d,) and scalar y
    assert s.n_told == 1 and s.best[1] == 2.0


@pytest.mark.parametrize("name", sorted(set(BLACK_BOX) - {"cmaes"}))   # cmaes: no categories
def test_categorical_dimension_is_whole_and_resumes(name):
    b = np.array([[0.0, 200.0], [0.0, 3.0]])
    steps = 6 if name in MODELLED else 12
    s = make_strategy(name, b, seed=5, categorical=[1], **FAST[name])
    asked = run(s, steps)
    cats = np.concatenate(asked)[:, 1]
    assert set(cats) <= {0.0, 1.0, 2.0, 3.0}
    fresh = make_strategy(name, b, seed=5, categorical=[1], **FAST[name])
    hx = np.concatenate(asked[:steps - 1])
    fresh.tell(hx, objective(hx))
    np.testing.assert_array_equal(fresh.ask(1), asked[-1])
    if name == "grid":                   # the categories vary fastest: all in 4 steps
        assert set(cats[:4]) == {0.0, 1.0, 2.0, 3.0}
    with pytest.raises(ConfigError, match="whole numbers"):
        s.tell(np.array([[1.0, 0.5]]), np.array([0.0]))


def test_categorical_bounds_are_checked_and_grid_takes_every_category():
    with pytest.raises(ConfigError, match="categorical dimension 1"):
        make_strategy("random", np.array([[0.0, 1.0], [1.0, 3.0]]), categorical=[1])
    with pytest.raises(ConfigError, match="categorical dimension 2"):
        make_strategy("random", np.array([[0.0, 1.0], [0.0, 3.0]]), categorical=[2])
    g = make_strategy("grid", np.array([[0.0, 1.0], [0.0, 2.0]]), categorical=[1], resolution=2)
    assert g.size == 6
    np.testing.assert_array_equal(g.ask(6), [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [1, 2]])
    x = make_strategy("random", np.array([[0.0, 2.0]]), categorical=[0]).ask(3000)[:, 0]
    assert all(abs((x == k).mean() - 1 / 3) < 0.04 for k in (0, 1, 2))


def test_bo_wrap_is_bo_with_the_periodic_dimensions_wrapped():
    bounds = np.array([[0.0, 200.0], [0.0, 180.0]])
    assert make_strategy("bo_wrap", bounds, periodic=(1,)).wrap
    assert not make_strategy("bo", bounds, periodic=(1,)).wrap
    assert not make_strategy("bo_wrap", bounds, periodic=(1,), wrap=False).wrap
