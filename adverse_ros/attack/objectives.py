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

Windows (``window``): the above is ``in_view``. ``first80`` is AdverseDrive's (the paper's
code): every objective is taken over the first 80 % of the reference run's frames (the
baseline's; the target's for hijack; for a steering sum the baseline's when given, else the
attacked run's own), and an attacked run shorter than that is padded with the reference's
values, as the authors' code pads it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import ConfigError
from ..recording.traces import RunTrace


IN_VIEW, FIRST80 = "in_view", "first80"
WINDOWS = (IN_VIEW, FIRST80)
FIRST_FRACTION = 0.8      # AdverseDrive: the first 80 % of the reference run's frames


def align(a: RunTrace, b: RunTrace) -> tuple[RunTrace, RunTrace, np.ndarray]:
    """Extend both runs to a common length by holding terminal states.

    Returns (a', b', window) with window the (T,) bool union of the in_view masks.
    """
    t = max(len(a), len(b))
    a2, b2 = a.extended(t), b.extended(t)
    return a2, b2, a2.in_view | b2.in_view


def first80(a: RunTrace, ref: RunTrace) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """AdverseDrive's window: (steer_a, steer_ref, xy_a, xy_ref) over the first 80 % of the
    reference's frames, ``a`` padded with the reference's values where it is shorter."""
    n = int(FIRST_FRACTION * len(ref))
    k = min(n, len(a))
    steer = np.concatenate([a.steer[:k], ref.steer[k:n]])
    xy = np.concatenate([a.xy[:k], ref.xy[k:n]])
    return steer, ref.steer[:n], xy, ref.xy[:n]


def compared(a: RunTrace, ref: RunTrace, window: str) -> tuple[np.ndarray, ...]:
    """(steer_a, steer_ref, xy_a, xy_ref) over the frames that ``window`` compares."""
    if window == FIRST80:
        return first80(a, ref)
    a2, r2, w = align(a, ref)
    return a2.steer[w], r2.steer[w], a2.xy[w], r2.xy[w]


def _steer_sum(sign: float) -> Callable[..., float]:
    def f(attacked: RunTrace, baseline: RunTrace | None, target: RunTrace | None,
          window: str) -> float:
        if window == FIRST80:
            return sign * float(np.sum(first80(attacked, baseline or attacked)[0]))
        return sign * float(np.sum(attacked.steer[attacked.in_view]))
    return f


def _abs_steer_diff(attacked: RunTrace, baseline: RunTrace | None, target: RunTrace | None,
                    window: str) -> float:
    a, b, _, _ = compared(attacked, baseline, window)
    return float(np.sum(np.abs(a - b)))


def _path_deviation(attacked: RunTrace, baseline: RunTrace | None, target: RunTrace | None,
                    window: str) -> float:
    _, _, a, b = compared(attacked, baseline, window)
    return float(np.sqrt(np.sum((a - b) ** 2)))


def _hijack(attacked: RunTrace, baseline: RunTrace | None, target: RunTrace | None,
            window: str) -> float:
    a, t, _, _ = compared(attacked, target, window)
    return -float(np.sum(np.abs(a - t)))


@dataclass(frozen=True)
class Objective:
    """An objective: what it measures and which reference runs it needs."""

    name: str
    description: str
    needs_baseline: bool
    needs_target: bool
    fn: Callable[[RunTrace, RunTrace | None, RunTrace | None, str], float]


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


def check_window(window: str) -> str:
    if window not in WINDOWS:
        raise ConfigError(f"objective window must be one of {', '.join(WINDOWS)}, got {window!r}")
    return window


def evaluate(name: str, attacked: RunTrace, baseline: RunTrace | None = None,
             target: RunTrace | None = None, window: str = IN_VIEW) -> float:
    """Objective ``name`` (to be maximised) of the attacked run over ``window``; see the
    module docstring."""
    obj = _get(name)
    check_window(window)
    for arg, value, needed in (("attacked", attacked, True), ("baseline", baseline, obj.needs_baseline),
                               ("target", target, obj.needs_target)):
        if needed and value is None:
            raise ConfigError(f"objective {name!r} needs a {arg} RunTrace, got None")
        if value is not None and not isinstance(value, RunTrace):
            raise ConfigError(f"{arg} must be a RunTrace, got {type(value).__name__}")
    return obj.fn(attacked, baseline, target, window)
