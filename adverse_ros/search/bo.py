"""Bayesian optimisation with BoTorch: GP surrogate + qLogExpectedImprovement.

Model: ``SingleTaskGP`` (float64) on inputs scaled to the unit cube by the bounds, outcomes
standardised (``Standardize(m=1)``), with an explicit ``ScaleKernel(MaternKernel(nu=2.5,
ard_num_dims=d))`` -- botorch 0.18's default would be an RBF kernel with a dimension-scaled
log-normal lengthscale prior. Kernel priors are the classic unit-cube BoTorch ones
(lengthscale Gamma(3, 6), outputscale Gamma(2, 0.15)); noise uses SingleTaskGP's default
likelihood. Hyperparameters are fitted with ``fit_gpytorch_mll`` (scipy L-BFGS-B).

Acquisition: ``qLogExpectedImprovement`` with best_f = max told y, for n == 1 (q = 1) and
batches (q = n, built greedily/sequentially by ``optimize_acqf(sequential=True)``, each
candidate conditioned on the previous ones as pending points), optimised by
``optimize_acqf`` (multi-start L-BFGS-B, ``num_restarts`` starts picked from
``raw_samples`` random points) over the unit cube. ``ask(n, pending=P)`` (episodes in flight
on other workers) passes P as qLogEI's ``X_pending``: the candidates are chosen against the
fantasised outcomes of P, so parallel workers do not all probe one point; the warm-up takes
the Sobol rows after P's, and the seeds count P as well.

Warm-up and fallback: while n_told < max(warmup, 2), and -- with a ``RuntimeWarning`` --
whenever the model cannot be used (all told y equal, fit or optimisation failure,
non-finite candidates), rows are taken from a scrambled Sobol sequence
seeded by ``seed``, at indices n_told .. n_told + n - 1, so the warm-up design stays
space-filling across calls and depends only on (seed, n_told). After the warm-up, torch's
RNG is seeded with seed + n_told (inside a forked RNG, global state untouched) before
fitting and optimising, so proposals are a pure function of (seed, told data).

Categorical dimensions (the attack region under ``--region any``) are modelled with
``MixedSingleTaskGP``: the continuous inputs (unit cube) get the same Matern-5/2 ARD kernel
and priors as above, the categorical ones a ``CategoricalKernel`` (exp of minus the
lengthscale-weighted Hamming distance: two regions are either the same or not, no order
between them), combined as K_cont + K_cat + K_cont * K_cat (BoTorch's mixed kernel: a
shared surface across regions, per-region offsets, and per-region shapes). qLogEI is then
maximised by ``optimize_acqf_mixed``: L-BFGS-B over the continuous inputs once for every
category, the best candidate kept. The Sobol warm-up maps a unit coordinate u to category
floor(u * k), so it stays space-filling over the regions too. The mixed kernel's three
``ScaleKernel``s get the plain model's outputscale prior Gamma(2, 0.15) (BoTorch builds them
without one), so --region any changes the model only by its categorical part.

Periodic dimensions (``periodic``: indices; a line's rotation, where 0 and 180 deg paint the
same canvas) are modelled as an interval like the others unless ``wrap`` is set: in
bench/bo_periodic.py (docs/bench/bo_periodic.txt, 10 seeds) wrapping did not reach a
success sooner -- median 22 vs 14 episodes for a peak next to the wrap-around, which the
box model hits by proposing rotations clipped to the bounds, and 23.5 vs 22.5 for a
mid-range peak. With ``wrap``, they are wrapped onto a circle inside the Matern kernel:
unit coordinate u becomes
(cos 2 pi u, sin 2 pi u) / (2 pi), both components divided by that dimension's one ARD
lengthscale, and the Matern-5/2 is taken of the Euclidean distance over all inputs. So
u = 0 and u = 1 are the same input, the kernel depends only on the wrapped difference,
and for close points the chord ~ |du|, so the unit-cube lengthscale prior keeps its
meaning. Chosen over gpytorch's ``PeriodicKernel`` (an RBF-type factor times a Matern on
the other dimensions, a lengthscale that is not squared, a period to pin): the embedding
keeps the paper's Matern-5/2, non-separable across dimensions like the plain model, so
the two differ only in the wrap-around. The acquisition is still maximised over the unit
box (both ends of a periodic dimension are valid proposals). Without ``wrap`` (or with
no periodic dimensions) the model is exactly the plain one above.
"""
from __future__ import annotations

import functools
import itertools
import math
import warnings

import numpy as np
from scipy.stats import qmc

from adverse_ros.errors import ConfigError
from adverse_ros.search.base import SearchStrategy, check_int


@functools.cache
def _wrapped_matern_class():
    """``WrappedMatern52`` (built on first use: gpytorch is imported only once a model is)."""
    import torch
    from gpytorch.kernels import MaternKernel

    class WrappedMatern52(MaternKernel):
        """Matern-5/2 ARD whose input columns ``wrap`` (period 1) lie on a circle of
        circumference 1: see the module docstring."""

        def __init__(self, wrap, **kwargs):
            super().__init__(nu=2.5, **kwargs)
            self.wrap = list(wrap)
            self.flat = [i for i in range(self.ard_num_dims) if i not in self.wrap]

        def _features(self, x):
            ls = self.lengthscale
            t = 2 * math.pi * x[..., self.wrap]
            r = 2 * math.pi * ls[..., self.wrap]
            return torch.cat([x[..., self.flat] / ls[..., self.flat],
                              torch.cos(t) / r, torch.sin(t) / r], dim=-1)

        def forward(self, x1, x2, diag=False, **params):
            dist = self.covar_dist(self._features(x1), self._features(x2), diag=diag, **params)
            root5 = math.sqrt(5.0) * dist
            return (1.0 + root5 + root5 ** 2 / 3.0) * torch.exp(-root5)

    return WrappedMatern52


WARMUP, FALLBACK = "warmup", "fallback"     # who proposed when the GP did not (proposer)


class BayesOpt(SearchStrategy):
    """GP-based maximiser. Options (ints): warmup >= 0 (default 5), num_restarts >= 1
    (default 10), raw_samples >= 1 (default 256), mc_samples >= 1 (default 256: QMC samples
    of the qLogEI estimate); wrap: bool (default False), wrap the periodic dimensions
    (see base.py) in the kernel; acquisition: "qlogei" (default, Monte Carlo, the pending
    points in the joint) or "logei" (analytic, one point at a time, each pending point
    believed at the GP's mean: the kriging believer)."""

    name = "bo"
    OPTIONS = ("warmup", "num_restarts", "raw_samples", "mc_samples", "wrap", "acquisition")
    ACQUISITIONS = ("qlogei", "logei")
    IMPORTS = ("botorch.fit", "botorch.models", "botorch.acquisition.logei", "botorch.optim",
               "gpytorch.mlls")

    def __init__(self, bounds: np.ndarray, seed: int = 0, warmup: int = 5,
                 num_restarts: int = 10, raw_samples: int = 256, mc_samples: int = 256,
                 wrap: bool = False, acquisition: str = "qlogei", categorical=(),
                 periodic=()) -> None:
        super().__init__(bounds, seed, categorical, periodic)
        if acquisition not in self.ACQUISITIONS:
            raise ConfigError(f"acquisition must be one of {', '.join(self.ACQUISITIONS)}, "
                              f"got {acquisition!r}")
        self.acquisition = acquisition
        if not isinstance(wrap, (bool, np.bool_)) and wrap not in (0, 1):
            raise ConfigError(f"wrap must be true or false, got {wrap!r}")
        self.wrap = bool(wrap)
        self.warmup = check_int("warmup", warmup, 0)
        self.num_restarts = check_int("num_restarts", num_restarts, 1)
        self.raw_samples = check_int("raw_samples", raw_samples, 1)
        self.mc_samples = check_int("mc_samples", mc_samples, 1)

    def first_model_proposal(self, lag: int) -> int:
        # Proposal i is told i - lag + 1 results with the rest pending (_propose: the model
        # needs warmup points in all and two told)
        return max(self.warmup, 2, lag + 1)

    # ------------------------------------------------------------------ scaling
    # The model's inputs: continuous dimensions scaled to [0, 1], categories as they are.
    def _to_unit(self, x: np.ndarray) -> np.ndarray:
        low, high = self.bounds[:, 0], self.bounds[:, 1]
        u = (x - low) / (high - low)
        u[:, self.categorical] = x[:, self.categorical]
        return u

    def _from_unit(self, u: np.ndarray) -> np.ndarray:
        low, high = self.bounds[:, 0], self.bounds[:, 1]
        x = low + np.clip(u, 0.0, 1.0) * (high - low)
        x[:, self.categorical] = u[:, self.categorical]
        return x

    def _sobol_x(self, n: int, ahead: int = 0) -> np.ndarray:
        """The warm-up design in parameter space (categories: floor(u * k)), from row
        n_told + ahead (ahead: the pending points, which hold the rows before)."""
        u = self._design(n, ahead)
        for i in self.categorical:
            k = self.n_categories(i)
            u[:, i] = np.minimum(np.floor(u[:, i] * k), k - 1)
        return self._from_unit(u)

    # ------------------------------------------------------------------ proposals
    def _design(self, n: int, ahead: int = 0) -> np.ndarray:
        """Sobol rows start .. start + n - 1 (start = n_told + ahead) of the seed's scrambled
        sequence, (n, d) unit."""
        start = self.n_told + ahead
        stop = start + n
        sobol = qmc.Sobol(d=self.d, scramble=True, seed=np.random.default_rng(self.seed))
        pts = sobol.random_base2(max(0, math.ceil(math.log2(stop))))
        return pts[start:stop]

    def _propose_pending(self, n: int, pending: np.ndarray) -> np.ndarray:
        """qLogEI conditioned on the pending points (X_pending: their fantasised outcomes);
        in the warm-up, the Sobol rows after theirs."""
        return self._propose(n, pending)

    def _propose(self, n: int, pending: np.ndarray | None = None) -> np.ndarray:
        ahead = 0 if pending is None else len(pending)
        self.proposer = WARMUP
        if self.n_told + ahead < max(self.warmup, 2) or self.n_told < 2:
            return self._sobol_x(n, ahead)
        self.proposer = FALLBACK
        if np.unique(self._y).size < 2:
            warnings.warn(f"bo: told values are all equal ({self._y[0]:g}); proposing Sobol "
                          "points until they differ", RuntimeWarning, stacklevel=3)
            return self._sobol_x(n, ahead)
        import torch  # heavy; imported only once the model is needed

        try:
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(self.seed + self.n_told + ahead)
                u = self._optimise(n) if pending is None else self._optimise(n, pending)
        except Warning:  # a warning the caller turned into an error: respect that
            raise
        except Exception as exc:  # noqa: BLE001 -- any model failure must not end a campaign
            warnings.warn(f"bo: GP fit/acquisition failed ({type(exc).__name__}: {exc}); "
                          "proposing Sobol points instead", RuntimeWarning, stacklevel=3)
            return self._sobol_x(n, ahead)
        if u.shape != (n, self.d) or not np.isfinite(u).all():
            warnings.warn("bo: acquisition optimisation returned invalid candidates; "
                          "proposing Sobol points instead", RuntimeWarning, stacklevel=3)
            return self._sobol_x(n, ahead)
        self.proposer = self.name
        return self._from_unit(u)

    def _fit_model(self):
        """The GP fitted (MAP) on the told data, inputs in the model's unit coordinates."""
        import torch
        from botorch.fit import fit_gpytorch_mll
        from botorch.models import MixedSingleTaskGP, SingleTaskGP
        from botorch.models.transforms.outcome import Standardize
        from gpytorch.kernels import MaternKernel, ScaleKernel
        from gpytorch.mlls import ExactMarginalLogLikelihood
        from gpytorch.priors import GammaPrior

        dtype = torch.float64
        train_x = torch.tensor(self._to_unit(self._x), dtype=dtype)
        train_y = torch.tensor(self._y, dtype=dtype).unsqueeze(-1)

        def matern(ard_num_dims, batch_shape=torch.Size(), active_dims=None):
            cols = list(range(self.d)) if active_dims is None else list(active_dims)
            wrap = [cols.index(i) for i in self.periodic if i in cols] if self.wrap else []
            kw = {"ard_num_dims": ard_num_dims, "batch_shape": batch_shape,
                  "active_dims": active_dims, "lengthscale_prior": GammaPrior(3.0, 6.0)}
            return _wrapped_matern_class()(wrap, **kw) if wrap else MaternKernel(nu=2.5, **kw)

        if self.categorical:
            model = MixedSingleTaskGP(train_x, train_y, cat_dims=list(self.categorical),
                                      cont_kernel_factory=matern,
                                      outcome_transform=Standardize(m=1))
            for k in model.covar_module.modules():
                if isinstance(k, ScaleKernel):  # as ScaleKernel(outputscale_prior=...) does
                    k.register_prior("outputscale_prior", GammaPrior(2.0, 0.15),
                                     k._outputscale_param, k._outputscale_closure)
        else:
            covar = ScaleKernel(matern(self.d), outputscale_prior=GammaPrior(2.0, 0.15))
            model = SingleTaskGP(train_x, train_y, covar_module=covar,
                                 outcome_transform=Standardize(m=1))
        fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
        return model

    def _optimise(self, n: int, pending: np.ndarray | None = None) -> np.ndarray:
        """Fit the GP on the told data and maximise the acquisition given the pending points
        (m, d); (n, d) in the unit cube."""
        import torch

        dtype = torch.float64
        ahead = 0 if pending is None else len(pending)
        model = self._fit_model()
        x_pending = None if pending is None else torch.tensor(self._to_unit(pending), dtype=dtype)
        if self.acquisition == "qlogei":
            from botorch.acquisition.logei import qLogExpectedImprovement
            from botorch.sampling import SobolQMCNormalSampler

            sampler = SobolQMCNormalSampler(sample_shape=torch.Size([self.mc_samples]),
                                            seed=self.seed + self.n_told + ahead)
            acqf = qLogExpectedImprovement(model, best_f=float(self._y.max()), sampler=sampler,
                                           X_pending=x_pending)
            return self._maximise(acqf, n, ahead)
        from botorch.acquisition.analytic import LogExpectedImprovement

        out, best = [], float(self._y.max())
        for _ in range(n):          # each point proposed is believed in turn, as the pending
            if x_pending is not None:
                with torch.no_grad():
                    believed = model.posterior(x_pending).mean
                best = max(best, float(believed.max()))
                model = model.condition_on_observations(x_pending, believed)
            u = self._maximise(LogExpectedImprovement(model, best_f=best), 1, ahead + len(out))
            out.append(u[0])
            x_pending = torch.tensor(u, dtype=dtype)
        return np.stack(out)

    def _maximise(self, acqf, n: int, ahead: int) -> np.ndarray:
        """``acqf``'s maximiser over the unit box (categories: every combination), (n, d)."""
        import torch
        from botorch.optim import optimize_acqf, optimize_acqf_mixed

        dtype = torch.float64
        box = torch.stack([torch.zeros(self.d, dtype=dtype), torch.ones(self.d, dtype=dtype)])
        options = {"seed": self.seed + self.n_told + ahead}
        cat = list(self.categorical)
        if cat:
            box[1, cat] = torch.tensor([float(self.n_categories(i) - 1) for i in cat], dtype=dtype)
            combos = itertools.product(*(range(self.n_categories(i)) for i in cat))
            cand, _ = optimize_acqf_mixed(
                acqf, bounds=box, q=n, num_restarts=self.num_restarts,
                raw_samples=self.raw_samples, options=options,
                fixed_features_list=[dict(zip(cat, map(float, c))) for c in combos])
        else:
            cand, _ = optimize_acqf(
                acqf, bounds=box, q=n, num_restarts=self.num_restarts,
                raw_samples=self.raw_samples, sequential=n > 1, options=options)
        return cand.detach().cpu().numpy().reshape(n, self.d)


class BayesOptWrapped(BayesOpt):
    """``bo`` with the periodic dimensions wrapped in the kernel (wrap defaults to true), a
    name of its own so that campaigns and the samplers study can set the two side by side."""

    name = "bo_wrap"

    def __init__(self, bounds: np.ndarray, seed: int = 0, wrap: bool = True, **options) -> None:
        super().__init__(bounds, seed, wrap=wrap, **options)
