"""Bayesian optimisation: model set-up, degenerate data, batches, and beating random search."""
import warnings

import numpy as np
import pytest
import torch

from adverse_ros.errors import ConfigError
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


# ---------------------------------------------------------------- periodic dimensions
def told_near_zero_rotation(periodic, seed=0, wrap=True):
    """A BO over (position, rotation) told 8 points whose value peaks at rotation 10 deg."""
    s = BayesOpt(BOUNDS, seed=seed, warmup=3, num_restarts=2, raw_samples=32, mc_samples=32,
                 periodic=periodic, wrap=wrap)
    x = np.column_stack([np.linspace(20, 180, 8), np.linspace(0, 60, 8)])
    s.tell(x, np.exp(-0.5 * ((x[:, 1] - 10.0) / 20.0) ** 2) + 0.01 * x[:, 0] / 200)
    return s


def predict(model, u):
    with torch.no_grad():
        post = model.posterior(torch.tensor(u, dtype=torch.float64))
    return post.mean.squeeze(-1).numpy(), post.variance.squeeze(-1).numpy()


def test_periodic_rotation_predicts_the_same_at_0_and_180_degrees():
    u0 = np.array([[0.3, 0.0], [0.7, 0.0], [0.5, 0.0]])      # unit inputs: rotation 0 deg
    u180 = np.array([[0.3, 1.0], [0.7, 1.0], [0.5, 1.0]])    # the same lines at 180 deg
    wrapped = told_near_zero_rotation([1])._fit_model()
    plain = told_near_zero_rotation(())._fit_model()
    m0, v0 = predict(wrapped, u0)
    m1, v1 = predict(wrapped, u180)
    np.testing.assert_allclose(m1, m0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(v1, v0, rtol=0, atol=1e-9)
    k = wrapped.covar_module   # 1.8 deg either side of the wrap == 1.8 deg either side of 90

    def cov(a, b):
        return float(k(torch.tensor([[0.5, a]]), torch.tensor([[0.5, b]])).to_dense())
    assert cov(0.01, 0.99) == pytest.approx(cov(0.49, 0.51), rel=1e-6)
    assert cov(0.01, 0.99) > 0.9 * cov(0.5, 0.5)   # close, not a box apart
    p0, _ = predict(plain, u0)
    p1, _ = predict(plain, u180)
    assert np.abs(p1 - p0).max() > 0.1, (p0, p1)   # the box model sees two far-apart points


def test_periodic_dims_are_wrapped_only_when_asked():
    """The campaign tells every strategy its periodic dims; BO keeps the box model unless
    wrap is set (bench/bo_periodic.py: wrapping did not find successes sooner)."""
    from gpytorch.kernels import MaternKernel

    told = told_near_zero_rotation([1], wrap=False)
    assert told.periodic == (1,) and not told.wrap
    assert type(told._fit_model().covar_module.base_kernel) is MaternKernel
    assert type(told_near_zero_rotation([1])._fit_model().covar_module.base_kernel) \
        is not MaternKernel
    with pytest.raises(ConfigError, match="wrap"):
        BayesOpt(BOUNDS, wrap=2)


def test_periodic_proposals_stay_in_bounds_and_repeat_for_the_same_seed_and_data():
    a, b = told_near_zero_rotation([1], seed=3), told_near_zero_rotation([1], seed=3)
    xa, xb = a.ask(2), b.ask(2)
    np.testing.assert_array_equal(xa, xb)
    assert (xa >= BOUNDS[:, 0]).all() and (xa <= BOUNDS[:, 1]).all()
    one = told_near_zero_rotation([1], seed=3).ask()
    assert (one >= BOUNDS[:, 0]).all() and (one <= BOUNDS[:, 1]).all()
    np.testing.assert_array_equal(one, told_near_zero_rotation([1], seed=3).ask())


def test_periodic_must_name_continuous_dimensions():
    with pytest.raises(ConfigError, match="periodic"):
        BayesOpt(BOUNDS, periodic=[2])
    with pytest.raises(ConfigError, match="periodic"):
        BayesOpt(np.vstack([BOUNDS, [[0.0, 2.0]]]), categorical=[2], periodic=[2])


def prior_kinds(model):
    """{(parameter, prior type, its arguments)} of every hyperprior on the model."""
    kinds = set()
    for name, _, prior, _, _ in model.named_priors():
        args = tuple(round(float(getattr(prior, a)), 6) for a in ("concentration", "rate", "loc",
                                                                    "scale") if hasattr(prior, a))
        kinds.add((name.rsplit(".", 1)[-1], type(prior).__name__, args))
    return kinds


@pytest.mark.parametrize("periodic", [(), (1,)])
def test_the_mixed_gp_gets_the_plain_gps_priors(periodic):
    from gpytorch.kernels import MaternKernel, ScaleKernel

    x = np.column_stack([np.linspace(20, 180, 8), np.linspace(0, 170, 8), np.arange(8) % 3])
    y = bump(x[:, :2]) + 0.1 * x[:, 2]
    plain = BayesOpt(BOUNDS, periodic=periodic, wrap=True)
    plain.tell(x[:, :2], y)
    mixed = BayesOpt(np.vstack([BOUNDS, [[0.0, 2.0]]]), categorical=[2], periodic=periodic,
                     wrap=True)
    mixed.tell(x, y)
    pm, mm = plain._fit_model(), mixed._fit_model()
    assert prior_kinds(mm) == prior_kinds(pm)
    assert ("outputscale_prior", "GammaPrior", (2.0, 0.15)) in prior_kinds(mm)
    scales = [k for k in mm.covar_module.modules() if isinstance(k, ScaleKernel)]
    assert len(scales) == 3 and all(hasattr(k, "outputscale_prior") for k in scales)
    materns = [k for k in mm.covar_module.modules() if isinstance(k, MaternKernel)]
    assert len(materns) == 2 and all(k.nu == 2.5 and hasattr(k, "lengthscale_prior")
                                     for k in materns)


def test_analytic_logei_believes_a_pending_point_and_proposes_elsewhere():
    """acquisition='logei': one point at a time; a pending point is told at the GP's mean
    (the kriging believer), so the next proposal is another point; both repeat for the
    same seed, data and pending."""
    s = make_strategy("bo", BOUNDS, seed=4, acquisition="logei", num_restarts=4, raw_samples=64)
    for _ in range(10):
        x = s.ask()
        s.tell(x, bump(x))
    alone = s.ask()
    beside = s.ask(1, pending=alone)
    assert s.proposer == "bo"
    assert not np.allclose(beside, alone, atol=0.5), (alone, beside)
    assert np.array_equal(beside, s.ask(1, pending=alone))
    two = s.ask(2, pending=alone)                     # the first of two believed for the second
    assert not np.allclose(two[1], two[0], atol=0.5), two
    assert np.array_equal(two[0], beside[0])


def test_an_unknown_acquisition_is_one_clear_error():
    with pytest.raises(ConfigError, match=r"^acquisition must be one of qlogei, logei, got 'ei'$"):
        make_strategy("bo", BOUNDS, acquisition="ei")
