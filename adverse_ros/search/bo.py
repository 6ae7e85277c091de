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
``raw_samples`` random points) over the unit cube.

Warm-up and fallback: while n_told < max(warmup, 2), and -- with a ``RuntimeWarning`` --
whenever the model cannot be used (all told y equal, fit or optimisation failure,
non-finite candidates), rows are taken from a scrambled Sobol sequence
seeded by ``seed``, at indices n_told .. n_told + n - 1, so the warm-up design stays
space-filling across calls and depends only on (seed, n_told). After the warm-up, torch's
RNG is seeded with seed + n_told (inside a forked RNG, global state untouched) before
fitting and optimising, so proposals are a pure function of (seed, told data).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.stats import qmc

from adverse_ros.search.base import SearchStrategy, check_int


class BayesOpt(SearchStrategy):
    """GP-based maximiser. Options (ints): warmup >= 0 (default 5), num_restarts >= 1
    (default 10), raw_samples >= 1 (default 256), mc_samples >= 1 (default 256: QMC samples
    of the qLogEI estimate)."""

    name = "bo"
    OPTIONS = ("warmup", "num_restarts", "raw_samples", "mc_samples")

    def __init__(self, bounds: np.ndarray, seed: int = 0, warmup: int = 5,
                 num_restarts: int = 10, raw_samples: int = 256, mc_samples: int = 256) -> None:
        super().__init__(bounds, seed)
        self.warmup = check_int("warmup", warmup, 0)
        self.num_restarts = check_int("num_restarts", num_restarts, 1)
        self.raw_samples = check_int("raw_samples", raw_samples, 1)
        self.mc_samples = check_int("mc_samples", mc_samples, 1)

    # ------------------------------------------------------------------ scaling
    def _to_unit(self, x: np.ndarray) -> np.ndarray:
        low, high = self.bounds[:, 0], self.bounds[:, 1]
        return (x - low) / (high - low)

    def _from_unit(self, u: np.ndarray) -> np.ndarray:
        low, high = self.bounds[:, 0], self.bounds[:, 1]
        return low + np.clip(u, 0.0, 1.0) * (high - low)

    # ------------------------------------------------------------------ proposals
    def _design(self, n: int) -> np.ndarray:
        """Sobol rows n_told .. n_told + n - 1 of the seed's scrambled sequence, (n, d) unit."""
        stop = self.n_told + n
        sobol = qmc.Sobol(d=self.d, scramble=True, seed=np.random.default_rng(self.seed))
        pts = sobol.random_base2(max(0, math.ceil(math.log2(stop))))
        return pts[self.n_told:stop]

    def _propose(self, n: int) -> np.ndarray:
        if self.n_told < max(self.warmup, 2):
            return self._from_unit(self._design(n))
        if np.unique(self._y).size < 2:
            warnings.warn(f"bo: told values are all equal ({self._y[0]:g}); proposing Sobol "
                          "points until they differ", RuntimeWarning, stacklevel=3)
            return self._from_unit(self._design(n))
        import torch  # heavy; imported only once the model is needed

        try:
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(self.seed + self.n_told)
                u = self._optimise(n)
        except Warning:  # a warning the caller turned into an error: respect that
            raise
        except Exception as exc:  # noqa: BLE001 -- any model failure must not end a campaign
            warnings.warn(f"bo: GP fit/acquisition failed ({type(exc).__name__}: {exc}); "
                          "proposing Sobol points instead", RuntimeWarning, stacklevel=3)
            return self._from_unit(self._design(n))
        if u.shape != (n, self.d) or not np.isfinite(u).all():
            warnings.warn("bo: acquisition optimisation returned invalid candidates; "
                          "proposing Sobol points instead", RuntimeWarning, stacklevel=3)
            return self._from_unit(self._design(n))
        return self._from_unit(u)

    def _optimise(self, n: int) -> np.ndarray:
        """Fit the GP on the told data and maximise qLogEI; (n, d) in the unit cube."""
        import torch
        from botorch.acquisition.logei import qLogExpectedImprovement
        from botorch.fit import fit_gpytorch_mll
        from botorch.models import SingleTaskGP
        from botorch.models.transforms.outcome import Standardize
        from botorch.optim import optimize_acqf
        from botorch.sampling import SobolQMCNormalSampler
        from gpytorch.kernels import MaternKernel, ScaleKernel
        from gpytorch.mlls import ExactMarginalLogLikelihood
        from gpytorch.priors import GammaPrior

        dtype = torch.float64
        train_x = torch.tensor(self._to_unit(self._x), dtype=dtype)
        train_y = torch.tensor(self._y, dtype=dtype).unsqueeze(-1)
        covar = ScaleKernel(
            MaternKernel(nu=2.5, ard_num_dims=self.d, lengthscale_prior=GammaPrior(3.0, 6.0)),
            outputscale_prior=GammaPrior(2.0, 0.15),
        )
        model = SingleTaskGP(train_x, train_y, covar_module=covar,
                             outcome_transform=Standardize(m=1))
        fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
        sampler = SobolQMCNormalSampler(sample_shape=torch.Size([self.mc_samples]),
                                        seed=self.seed + self.n_told)
        acqf = qLogExpectedImprovement(model, best_f=train_y.max(), sampler=sampler)
        unit = torch.stack([torch.zeros(self.d, dtype=dtype), torch.ones(self.d, dtype=dtype)])
        cand, _ = optimize_acqf(
            acqf, bounds=unit, q=n, num_restarts=self.num_restarts,
            raw_samples=self.raw_samples, sequential=n > 1,
            options={"seed": self.seed + self.n_told},
        )
        return cand.detach().cpu().numpy().reshape(n, self.d)
