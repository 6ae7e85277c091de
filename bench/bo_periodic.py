"""Plain vs periodic BO on a cheap stand-in for the two_lines space (position1, rotation1,
position2, rotation2; bounds and periodic dims from patterns.py): does wrapping rotation in
the GP's kernel find successes sooner?

The objective is a bump over the canvas each pair of lines paints, so it is periodic in
rotation (period 180 deg) and unchanged when the two lines swap: peak 1 at (60 px, 176 deg,
150 px, 4 deg), i.e. both rotations next to the wrap-around, plus a broad decoy of height
0.4 at (140 px, 45 deg, 40 px, 135 deg) (``--decoy`` sets its rotations, ``--decoy-height``
its height, 0: none). "Success":
objective >= --threshold (random search: ~0.3 % of the box). ``--case mid`` moves the
peak's rotations to 86 / 94 deg, where the wrap should not matter (a control; with the
default decoy its rotations are about as far from the peak's as in ``wrap``).

Per variant and seed: one BO run of --budget episodes with the campaign's defaults (warmup
5, num_restarts 10, raw_samples 256, mc_samples 256) and the variant's options (VARIANTS:
the acquisition presets of attack/config.py ACQUISITIONS, and ``periodic``); the same seeds
for every variant, so their Sobol warm-ups are identical. ``--lag L`` proposes as a campaign
with L = workers + lead does (attack/proposals.py: proposal i told results 0 .. i - L, the
points after it pending; 3 = two workers, one ahead). Prints episodes-to-threshold (median,
range, successes), the best value after N episodes, and the CPU seconds a proposal took.

Usage: python bench/bo_periodic.py [--seeds 10] [--budget 30] [--threshold 0.5]
       [--case wrap|mid] [--decoy 45 135] [--decoy-height 0.4] [--threads 1]
       [--variants plain periodic qlogei_fewer qlogei_cheap logei] [--lag 3]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from adverse_ros.attack.config import ACQUISITIONS  # noqa: E402
from adverse_ros.attack.proposals import ProposalBook  # noqa: E402
from adverse_ros.patterns.families import PERIODIC, family  # noqa: E402
from adverse_ros.search import BayesOpt  # noqa: E402

SPACE = family("two_lines")
BOUNDS, PERIOD = SPACE.bounds, 180.0
PEAKS = {"wrap": (60.0, 176.0, 150.0, 4.0), "mid": (60.0, 86.0, 150.0, 94.0)}
WIDTH = np.array([30.0, 15.0, 30.0, 15.0])  # px, deg


def bump(x: np.ndarray, centre, height: float, scale: float) -> np.ndarray:
    d = x - np.asarray(centre)
    for i in PERIODIC["two_lines"]:  # rotation: the shorter way round
        d[:, i] = (d[:, i] + PERIOD / 2) % PERIOD - PERIOD / 2
    return height * np.exp(-0.5 * np.sum((d / (scale * WIDTH)) ** 2, axis=1))


def objective(x: np.ndarray, case: str, decoy=(45.0, 135.0), decoy_height=0.4) -> np.ndarray:
    swapped = x[:, [2, 3, 0, 1]]  # the same two lines listed the other way round
    dec = (140.0, decoy[0], 40.0, decoy[1])
    return np.max([bump(v, c, h, s) for v in (x, swapped)
                   for c, h, s in ((PEAKS[case], 1.0, 1.0), (dec, decoy_height, 2.5))], axis=0)


# BO variants by name: BayesOpt options over the campaign's defaults ("plain" is qlogei).
VARIANTS = {"plain": {}, "periodic": {"wrap": True},
            **{k: v for k, v in ACQUISITIONS.items() if k != "qlogei"}}


class Maker:
    """A fresh BayesOpt of one variant and seed (picklable, as ProposalBook wants)."""

    def __init__(self, seed: int, options: dict):
        self.seed, self.options = seed, options

    def __call__(self) -> BayesOpt:
        return BayesOpt(BOUNDS, seed=self.seed, periodic=PERIODIC["two_lines"], **self.options)


def run(seed: int, options: dict, budget: int, case: str, decoy, decoy_height,
        lag: int = 1) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """(points (budget, 4), objective values (budget,), CPU seconds of each model
    proposal) of the episodes, in order, proposed under the campaign's rule with ``lag``."""
    book = ProposalBook(Maker(seed, options), lag)
    for i in range(budget):
        x = book.propose(i)
        book.y[i] = float(objective(x[None], case, decoy, decoy_height)[0])
    cpu = [book.cpu_s[i] for i in range(budget) if book.proposer[i] == "bo"]
    return (np.array([book.x[i] for i in range(budget)]),
            np.array([book.y[i] for i in range(budget)]), cpu)


def near_bound(xs: list[np.ndarray], deg: float, warmup: int = 5) -> float:
    """Share of the model's proposed rotations (after the warm-up) within ``deg`` of 0 or
    180: how much the box model probes next to the rotation bounds."""
    rot = np.concatenate([x[warmup:, list(PERIODIC["two_lines"])] for x in xs])
    return float(np.mean((rot < deg) | (rot > PERIOD - deg)))


def summary(label: str, runs: list[tuple[np.ndarray, np.ndarray, list]], threshold: float,
            at: list[int]) -> str:
    traces = [y for _, y, _ in runs]
    cpu = [c for _, _, cs in runs for c in cs]
    budget = len(traces[0])
    hits = [int(np.argmax(t >= threshold)) + 1 if (t >= threshold).any() else None
            for t in traces]
    found = [h for h in hits if h is not None]
    # runs that never succeed count as budget + 1, so the median stays honest
    med = statistics.median([h if h is not None else budget + 1 for h in hits])
    rng = f"{min(found)}-{max(found)}" if found else "-"
    best = "  ".join(f"best@{n} {np.median([t[:n].max() for t in traces]):.3f} "
                     f"[{min(t[:n].max() for t in traces):.3f}, "
                     f"{max(t[:n].max() for t in traces):.3f}]" for n in at)
    shown = " ".join(str(h) if h is not None else f">{budget}" for h in hits)
    return (f"{label:9s} success {len(found)}/{len(hits)}  episodes-to-threshold median "
            f"{med:g} (range of successes {rng})  {best}\n{'':9s} per seed: {shown}  "
            "rotations within 1 / 10 deg of a bound: "
            + " / ".join(f"{near_bound([x for x, _, _ in runs], d):.0%}" for d in (1.0, 10.0))
            + f" (uniform: 1% / 11%)\n{'':9s} a model proposal: {statistics.mean(cpu):.2f} s CPU "
            f"(median {statistics.median(cpu):.2f}, max {max(cpu):.2f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--budget", type=int, default=30)
    ap.add_argument("--threshold", type=float, default=0.5)
    ap.add_argument("--case", choices=sorted(PEAKS), default="wrap")
    ap.add_argument("--decoy", type=float, nargs=2, default=[45.0, 135.0],
                    metavar=("ROT1", "ROT2"), help="the decoy's rotations, deg")
    ap.add_argument("--decoy-height", type=float, default=0.4)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--variants", nargs="+", choices=sorted(VARIANTS),
                    default=["plain", "periodic"], help="BO variants compared (VARIANTS)")
    ap.add_argument("--lag", type=int, default=1,
                    help="proposals' lag L (workers + lead; 1: sequential)")
    a = ap.parse_args()
    import torch

    torch.set_num_threads(a.threads)
    warnings.simplefilter("ignore")  # botorch's fit/optimiser chatter; the numbers speak
    print(f"case {a.case}: peak {PEAKS[a.case]}, decoy (140, {a.decoy[0]:g}, 40, "
          f"{a.decoy[1]:g}) x{a.decoy_height:g}, threshold {a.threshold}, "
          f"budget {a.budget}, seeds 0..{a.seeds - 1}, lag {a.lag}, periodic dims "
          f"{PERIODIC['two_lines']} of {SPACE.names}", flush=True)
    at = sorted({n for n in (10, 20, a.budget) if n <= a.budget})
    for label in a.variants:
        t0, cpu0 = time.perf_counter(), time.process_time()
        runs = [run(s, VARIANTS[label], a.budget, a.case, a.decoy, a.decoy_height, a.lag)
                for s in range(a.seeds)]
        print(summary(label, runs, a.threshold, at), flush=True)
        print(f"{'':9s} {time.perf_counter() - t0:.0f} s wall, "
              f"{time.process_time() - cpu0:.0f} s CPU", flush=True)


if __name__ == "__main__":
    main()
