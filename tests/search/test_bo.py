"""Bayesian optimisation: model set-up, degenerate data, batches, and beating random search."""
import warnings

import numpy as np
import pytest
import torch

from adverse_ros.search import BayesOpt, make_strategy

torch.set_num_threads(1)

BOUNDS = np.array([[0.0, 200.0], [0.0, 180.0]])
CENTRE, WIDTH = np.array([137.0, 52.0]), np.array([40.0, 36.0])


def bump(x):
    """Gaussian bump on BOUNDS, max 1 at CENTRE; (n, 2) -> (n,)."""
    return np.exp(-0.5 * np.sum(((np.atleast_2d(x) - CENTRE) / WIDTH) ** 2, axis=1))


def evals_to_target(name, seed, budget=30, target=0.99, **opts):
    """1-based number of evaluations until bump >= target, budget + 1 if never."""
    s = make_strategy(name, BOUNDS, seed=seed, **opts)
    for i in range(budget):
        x = s.ask()
        y = bump(x)
        s.tell(x, y)
        if y[0] >= target:
            return i + 1
    return budget + 1


def test_bo_beats_random_on_smooth_bump():
    # Random hits the target region (~0.25 % of the box) within 30 evaluations ~7 % of
    # the time; BO typically needs ~10-15.
    opts = {"warmup": 5, "num_restarts": 4, "raw_samples": 128, "mc_samples": 128}
    seeds = range(5)
    bo = [evals_to_target("bo", s, **opts) for s in seeds]
    rnd = [evals_to_target("random", s) for s in seeds]
    assert sum(e <= 30 for e in bo) >= 4, bo
    assert np.median(bo) <= 25 and np.median(bo) < np.median(rnd), (bo, rnd)


def test_model_is_matern52_ard_scaled_standardised():
    from botorch.models import SingleTaskGP
    from gpytorch.kernels import MaternKernel, ScaleKernel

    captured = {}
    orig = SingleTaskGP.__init__

    def spy(self, *a, **k):
        orig(self, *a, **k)
        captured["model"] = self

    s = BayesOpt(BOUNDS, seed=0, warmup=3, num_restarts=2, raw_samples=16, mc_samples=16)
    x = s.ask(3)
    s.tell(x, bump(x) + np.arange(3))
    SingleTaskGP.__init__ = spy
    try:
        s.ask()
    finally:
        SingleTaskGP.__init__ = orig
    m = captured["model"]
    assert isinstance(m.covar_module, ScaleKernel)
    base = m.covar_module.base_kernel
    assert isinstance(base, MaternKernel) and base.nu == 2.5 and base.ard_num_dims == 2
    assert m.train_inputs[0].dtype == torch.float64
    assert float(m.train_inputs[0].min()) >= 0.0 and float(m.train_inputs[0].max()) <= 1.0
    assert type(m.outcome_transform).__name__ == "Standardize"


def test_warmup_is_sobol_and_batches_are_distinct():
    s = BayesOpt(BOUNDS, seed=1, warmup=4, num_restarts=2, raw_samples=32, mc_samples=32)
    x = s.ask(4)
    assert len(np.unique(x, axis=0)) == 4
    s.tell(x, bump(x))
    xb = s.ask(3)  # batch qLogEI
    assert xb.shape == (3, 2) and len(np.unique(np.round(xb, 6), axis=0)) == 3
    assert (xb >= BOUNDS[:, 0]).all() and (xb <= BOUNDS[:, 1]).all()


def test_all_equal_values_fall_back_with_warning():
    s = BayesOpt(BOUNDS, seed=2, warmup=2)
    x = s.ask(3)
    s.tell(x, np.zeros(3))
    with pytest.warns(RuntimeWarning, match="all equal"):
        x2 = s.ask(2)
    assert x2.shape == (2, 2) and (x2 >= BOUNDS[:, 0]).all() and (x2 <= BOUNDS[:, 1]).all()


def test_fit_failure_falls_back_with_warning(monkeypatch):
    s = BayesOpt(BOUNDS, seed=2, warmup=2)
    x = s.ask(3)
    s.tell(x, bump(x))

    def boom(self, n):
        raise RuntimeError("not PSD")

    monkeypatch.setattr(BayesOpt, "_optimise", boom)
    with pytest.warns(RuntimeWarning, match="not PSD"):
        x2 = s.ask()
    assert x2.shape == (1, 2) and (x2 >= BOUNDS[:, 0]).all() and (x2 <= BOUNDS[:, 1]).all()
    monkeypatch.setattr(BayesOpt, "_optimise", lambda self, n: np.full((n, 2), np.nan))
    with pytest.warns(RuntimeWarning, match="invalid"):
        assert np.isfinite(s.ask()).all()


def test_no_warning_in_normal_operation():
    s = BayesOpt(BOUNDS, seed=4, warmup=3, num_restarts=2, raw_samples=32, mc_samples=32)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        for _ in range(5):
            x = s.ask()
            s.tell(x, bump(x))


def test_a_categorical_dimension_gets_a_mixed_gp_and_the_better_category():
    """The region under --region any: a category 0..2 next to two continuous inputs. The
    bump only exists in category 2; BO must find it (MixedSingleTaskGP, one L-BFGS-B per
    category) and propose whole categories throughout."""
    from botorch.models import MixedSingleTaskGP

    bounds = np.vstack([BOUNDS, [[0.0, 2.0]]])

    def f(x):
        return bump(x[:, :2]) * (x[:, 2] == 2) + 0.05 * x[:, 2]

    s = make_strategy("bo", bounds, seed=2, categorical=[2], warmup=6, num_restarts=2,
                      raw_samples=32, mc_samples=32)
    seen = []
    orig = MixedSingleTaskGP.__init__

    def spy(self, *a, **k):
        orig(self, *a, **k)
        seen.append(k.get("cat_dims"))

    MixedSingleTaskGP.__init__ = spy
    try:
        for _ in range(16):
            x = s.ask()
            s.tell(x, f(x))
    finally:
        MixedSingleTaskGP.__init__ = orig
    assert seen and all(c == [2] for c in seen)
    assert set(s.x_told[:, 2]) <= {0.0, 1.0, 2.0}
    assert (s.x_told[6:, 2] == 2).mean() >= 0.7           # the model picked the category
    assert s.best[1] >= 0.6
