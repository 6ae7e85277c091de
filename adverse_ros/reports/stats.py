"""Numbers of a campaign report: class counts with Wilson intervals, mean driving scores with
t intervals, best-so-far curves and unique successful attacks over iterations. Pure functions of the stored episodes."""
from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.stats import t as student_t

from ..attack.store import EpisodeRecord
from ..contract import EPISODE_CLASSES as CLASSES
from ..errors import ConfigError
from ..patterns.canvas import render
from ..patterns.families import Pattern

Z_95 = 1.959963984540054          # two-sided 95 % normal quantile
CLASS_LABELS = {"safe": "safe", "collision": "collision", "offroad": "offroad",
                "opposite_lane": "opposite lane", "route_error": "route error"}


def wilson_interval(k: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a proportion k / n, as fractions in [0, 1]; (nan, nan) for n = 0."""
    if n <= 0:
        return math.nan, math.nan
    if not 0 <= k <= n:
        raise ValueError(f"k={k} must lie in [0, n={n}]")
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class ClassRow:
    """One class of the Table III block: count of n attacks, percentage, 95 % interval [%]."""

    name: str
    count: int
    n: int
    percent: float
    low: float
    high: float


def class_rows(records: Sequence[EpisodeRecord]) -> list[ClassRow]:
    """Table III: every infraction class over the attack episodes ``records``."""
    n = len(records)
    rows = []
    for c in CLASSES:
        k = sum(r.infraction_class == c for r in records)
        lo, hi = wilson_interval(k, n)
        rows.append(ClassRow(CLASS_LABELS[c], k, n, 100.0 * k / n if n else math.nan,
                             100.0 * lo, 100.0 * hi))
    return rows


@dataclass(frozen=True)
class SuccessRow:
    """How an optimizer fared: the 1-based attack episode of its first success (None: none
    in the budget), successes of n attacks, and their 95 % Wilson interval [%]."""

    first: int | None
    count: int
    n: int
    low: float
    high: float


def success_row(records: Sequence[EpisodeRecord]) -> SuccessRow:
    """Episodes to the first success and the success rate of the attacks ``records``."""
    ordered = sorted(records, key=lambda r: r.index)
    k, n = sum(bool(r.success) for r in ordered), len(ordered)
    lo, hi = wilson_interval(k, n)
    first = next((i + 1 for i, r in enumerate(ordered) if r.success), None)
    return SuccessRow(first, k, n, 100.0 * lo, 100.0 * hi)


def objectives(records: Sequence[EpisodeRecord]) -> np.ndarray:
    """Objective per attack episode (NaN where none was computed)."""
    return np.array([math.nan if r.objective is None else r.objective for r in records], float)


def best_so_far(values: np.ndarray) -> np.ndarray:
    """Running maximum, ignoring NaN (NaN until the first finite value)."""
    out = np.full(len(values), math.nan)
    best = -math.inf
    for i, v in enumerate(values):
        if math.isfinite(v):
            best = max(best, v)
        out[i] = best if math.isfinite(best) else math.nan
    return out


# One digest is a 64-character string; enough entries for every success of a large study.
_DIGEST_CACHE = 1 << 16


@functools.lru_cache(maxsize=_DIGEST_CACHE)
def _digest_of(pattern_json: str) -> str:
    canvas = render(Pattern.from_dict(json.loads(pattern_json)))
    return hashlib.sha256(np.ascontiguousarray(canvas).tobytes()).hexdigest()


def canvas_digest(pattern: dict | Pattern) -> str:
    """sha256 of the 200 x 200 RGBA canvas a pattern paints (patterns.render): what the car
    sees, so two parameter vectors painting the same pixels (single_line rotation 0 and 180,
    two_lines with its lines swapped) are one attack. ``pattern``: a stored pattern dict or a
    Pattern; rendered once per distinct dict (cached)."""
    d = pattern.to_dict() if isinstance(pattern, Pattern) else pattern
    if not isinstance(d, dict):
        raise ConfigError(f"canvas_digest needs a pattern dict, got {type(d).__name__}")
    return _digest_of(json.dumps(d, sort_keys=True))


def unique_successes(records: Sequence[EpisodeRecord]) -> np.ndarray:
    """Number of distinct successful canvases (canvas_digest) among the first i + 1 attacks
    (the paper's Fig. 6: a grid or BO that repeats a success, or paints it again from other
    parameters, does not count it twice)."""
    seen: set[str] = set()
    out = np.zeros(len(records), dtype=int)
    for i, r in enumerate(records):
        if r.success:
            if r.pattern is None:
                raise ConfigError(f"attack {r.index} has no stored pattern, so its canvas "
                                  f"cannot be told from the others")
            seen.add(canvas_digest(r.pattern))
        out[i] = len(seen)
    return out


def top_attacks(records: Sequence[EpisodeRecord], k: int) -> list[EpisodeRecord]:
    """The k attacks with the highest objective (objective-less ones excluded)."""
    scored = [r for r in records if r.objective is not None and math.isfinite(r.objective)]
    return sorted(scored, key=lambda r: -r.objective)[:k]


@dataclass(frozen=True)
class MeanRow:
    """Mean of n values with its two-sided 95 % Student t interval (nan where n < 2)."""

    mean: float
    n: int
    low: float
    high: float


def t_interval(values: Sequence[float], level: float = 0.95) -> MeanRow:
    """Mean and Student t interval of ``values`` (None/NaN dropped). A t interval, not a
    bootstrap: with a handful of clean episodes a bootstrap collapses to a point and hides
    how little is known; t widens instead. Scores are clipped to [0, 100] by definition, so
    the interval is clipped there too."""
    x = np.array([v for v in values if v is not None and math.isfinite(v)], float)
    n = len(x)
    if n == 0:
        return MeanRow(math.nan, 0, math.nan, math.nan)
    mean = float(x.mean())
    if n < 2:
        return MeanRow(mean, 1, math.nan, math.nan)
    half = float(student_t.ppf(0.5 + level / 2, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return MeanRow(mean, n, max(0.0, mean - half), min(100.0, mean + half))


def driving_scores(clean: Sequence[EpisodeRecord], attacked: Sequence[EpisodeRecord]
                   ) -> dict[str, MeanRow]:
    """Mean CARLA driving score [%] of the clean (baseline) and the attacked episodes, each
    with its 95 % t interval; rows from stores older than the score are left out."""
    return {"clean": t_interval([r.driving_score for r in clean]),
            "attacked": t_interval([r.driving_score for r in attacked])}


def spearman_interval(x: Sequence[float], y: Sequence[float],
                      z: float = Z_95) -> tuple[float, float, float]:
    """Spearman's rank correlation of x and y with its 95 % interval (Fisher's z with the
    standard error 1.06 / sqrt(n - 3) of Fieller, Hartley and Pearson 1957); NaNs when
    n < 4 or either side is constant."""
    from scipy.stats import spearmanr

    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 4 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan, math.nan, math.nan
    rho = float(spearmanr(x, y).statistic)
    half = z * 1.06 / math.sqrt(len(x) - 3)
    centre = math.atanh(min(max(rho, -0.999999), 0.999999))
    return rho, math.tanh(centre - half), math.tanh(centre + half)
