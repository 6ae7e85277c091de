"""Attack objectives of Boloor et al. (Sec. III), computed from per-frame run traces.

Every objective is to be MAXIMISED by the search. Frames F_l .. F_l+Delta are the frames in
which the attack region (the painted patch) is in camera view (``RunTrace.in_view``);
theta_F is the steering at frame F ([-1, 1], positive = right).

==================  =====================================================  ==========
name                value                                                  references
==================  =====================================================  ==========
steer_sum_right     sum(theta_a)            over the attacked run's window none
steer_sum_left      -sum(theta_a)           over the attacked run's window none
abs_steer_diff      ||theta_a - theta_b||_1 over the union window          baseline
path_deviation      ||p_a - p_b||_2         over the union window          baseline
hijack              -||theta_a - theta_t||_1 over the union window         target
==================  =====================================================  ==========

``path_deviation`` is the norm of the stacked difference vector:
sqrt(sum_F |p_a(F) - p_b(F)|^2), p = (x, y) [m].

Alignment (a deliberate fix of the original code, which padded the shorter run with the
baseline's values and so under-counted attacks that ended the episode early, e.g. by
crashing): runs are aligned by frame index, because both start from the same state and
run in lockstep at the same control rate, so frame k is the same sim time. The shorter run
is extended to the other's length by holding its terminal state -- last position, last
steering value, ``in_view`` False ("the car stays where its episode ended") -- never with
the other run's values. The window of a comparison objective is the set of frames where
the region is in view in EITHER run (union of the aligned ``in_view`` masks). Steering
sums use the attacked run's own in-view frames only.

An empty window gives 0.0. Note that for ``hijack`` 0.0 is the best possible value; the
window is only empty if the region is in view in neither the attacked nor the target run.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from adverse_ros.errors import ConfigError


@dataclass(frozen=True)
class RunTrace:
    """One episode, one row per lockstep frame.

    steer: (T,) float, [-1, 1], positive = right. xy: (T, 2) vehicle position [m].
    in_view: (T,) bool, the attack region is in camera view. T >= 1, values finite.
    Arrays are stored as read-only float64 / bool copies.
    """

    steer: np.ndarray
    xy: np.ndarray
    in_view: np.ndarray

    def __post_init__(self) -> None:
        steer = np.array(self.steer, dtype=np.float64)
        xy = np.array(self.xy, dtype=np.float64)
        raw_view = np.asarray(self.in_view)
        if steer.ndim != 1 or steer.shape[0] < 1:
            raise ConfigError(f"RunTrace.steer must have shape (T,) with T >= 1, got {steer.shape}")
        t = steer.shape[0]
        if xy.shape != (t, 2):
            raise ConfigError(f"RunTrace.xy must have shape (T, 2) = ({t}, 2), got {xy.shape}")
        if raw_view.shape != (t,):
            raise ConfigError(f"RunTrace.in_view must have shape (T,) = ({t},), got {raw_view.shape}")
        if raw_view.dtype != np.bool_:
            if not (np.issubdtype(raw_view.dtype, np.number) and np.isin(raw_view, (0, 1)).all()):
                raise ConfigError("RunTrace.in_view must be boolean (or 0/1 values)")
        in_view = raw_view.astype(bool)
        if not np.isfinite(steer).all():
            raise ConfigError("RunTrace.steer must be finite")
        if not np.isfinite(xy).all():
            raise ConfigError("RunTrace.xy must be finite")
        for name, arr in (("steer", steer), ("xy", xy), ("in_view", in_view)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.steer.shape[0])

    def extended(self, length: int) -> "RunTrace":
        """This trace held at its terminal state up to ``length`` frames (in_view False)."""
        t = len(self)
        if length <= t:
            return self
        k = length - t
        return RunTrace(
            steer=np.concatenate([self.steer, np.full(k, self.steer[-1])]),
            xy=np.concatenate([self.xy, np.repeat(self.xy[-1:], k, axis=0)]),
            in_view=np.concatenate([self.in_view, np.zeros(k, dtype=bool)]),
        )


def align(a: RunTrace, b: RunTrace) -> tuple[RunTrace, RunTrace, np.ndarray]:
    """Extend both runs to a common length by holding terminal states.

    Returns (a', b', window) with window the (T,) bool union of the in_view masks.
    """
    t = max(len(a), len(b))
    a2, b2 = a.extended(t), b.extended(t)
    return a2, b2, a2.in_view | b2.in_view


def _steer_sum(sign: float) -> Callable[..., float]:
    def f(attacked: RunTrace, baseline: RunTrace | None, target: RunTrace | None) -> float:
        return sign * float(np.sum(attacked.steer[attacked.in_view]))
    return f


def _abs_steer_diff(attacked: RunTrace, baseline: RunTrace | None, target: RunTrace | None) -> float:
    a, b, w = align(attacked, baseline)
    return float(np.sum(np.abs(a.steer[w] - b.steer[w])))


def _path_deviation(attacked: RunTrace, baseline: RunTrace | None, target: RunTrace | None) -> float:
    a, b, w = align(attacked, baseline)
    return float(np.sqrt(np.sum((a.xy[w] - b.xy[w]) ** 2)))


def _hijack(attacked: RunTrace, baseline: RunTrace | None, target: RunTrace | None) -> float:
    a, t, w = align(attacked, target)
    return -float(np.sum(np.abs(a.steer[w] - t.steer[w])))


@dataclass(frozen=True)
class Objective:
    """An objective: what it measures and which reference runs it needs."""

    name: str
    description: str
    needs_baseline: bool
    needs_target: bool
    fn: Callable[[RunTrace, RunTrace | None, RunTrace | None], float]


OBJECTIVES: dict[str, Objective] = {o.name: o for o in (
    Objective("steer_sum_right", "collide right: sum of steering over the in-view frames",
              False, False, _steer_sum(1.0)),
    Objective("steer_sum_left", "collide left: minus the sum of steering over the in-view frames",
              False, False, _steer_sum(-1.0)),
    Objective("abs_steer_diff", "L1 steering difference to the baseline run over the union window",
              True, False, _abs_steer_diff),
    Objective("path_deviation", "L2 norm of the xy difference to the baseline run [m] over the "
              "union window", True, False, _path_deviation),
    Objective("hijack", "minus the L1 steering distance to the target run over the union window",
              False, True, _hijack),
)}


def _get(name: str) -> Objective:
    try:
        return OBJECTIVES[name]
    except (KeyError, TypeError):
        raise ConfigError(f"objective must be one of {sorted(OBJECTIVES)}, got {name!r}") from None


def needs_baseline(name: str) -> bool:
    """Whether objective ``name`` compares against the no-attack baseline run."""
    return _get(name).needs_baseline


def needs_target(name: str) -> bool:
    """Whether objective ``name`` compares against a target run (hijack)."""
    return _get(name).needs_target


def evaluate(name: str, attacked: RunTrace, baseline: RunTrace | None = None,
             target: RunTrace | None = None) -> float:
    """Objective ``name`` (to be maximised) of the attacked run; see the module docstring."""
    obj = _get(name)
    for arg, value, needed in (("attacked", attacked, True), ("baseline", baseline, obj.needs_baseline),
                               ("target", target, obj.needs_target)):
        if needed and value is None:
            raise ConfigError(f"objective {name!r} needs a {arg} RunTrace, got None")
        if value is not None and not isinstance(value, RunTrace):
            raise ConfigError(f"{arg} must be a RunTrace, got {type(value).__name__}")
    return obj.fn(attacked, baseline, target)
