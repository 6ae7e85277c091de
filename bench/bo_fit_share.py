"""How much of a BO proposal is the GP fit (what warm-starting the fit could save at best):
per acquisition preset, proposals at 10, 20 and 30 told points of bench/bo_periodic.py's
objective (random points, 3 seeds each) with 2 points pending; CPU seconds, one torch thread.

Usage: python bench/bo_fit_share.py
"""
from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bo_periodic import BOUNDS, PERIODIC, VARIANTS, objective  # noqa: E402

from adverse_ros.search import BayesOpt  # noqa: E402


class TimedBO(BayesOpt):
    fit_s: list[float] = []

    def _fit_model(self):
        t0 = time.process_time()
        model = super()._fit_model()
        self.fit_s.append(time.process_time() - t0)
        return model


def main() -> None:
    import torch
    torch.set_num_threads(1)
    warnings.simplefilter("ignore")
    rng = np.random.default_rng(0)
    for name in ("plain", "qlogei_fewer", "qlogei_cheap", "logei"):
        TimedBO.fit_s, total = [], []
        for n in (10, 20, 30):
            for seed in range(3):
                s = TimedBO(BOUNDS, seed=seed, periodic=PERIODIC["two_lines"], **VARIANTS[name])
                x = BOUNDS[:, 0] + rng.random((n, 4)) * (BOUNDS[:, 1] - BOUNDS[:, 0])
                s.tell(x, objective(x, "wrap"))
                t0 = time.process_time()
                s.ask(1, pending=x[:2] + 1.0)
                total.append(time.process_time() - t0)
        fit = float(np.mean(TimedBO.fit_s))
        print(f"{name:<13} a proposal {np.mean(total):.2f} s CPU, the GP fit {fit:.2f} s "
              f"({100 * fit / np.mean(total):.0f} %)")


if __name__ == "__main__":
    main()
