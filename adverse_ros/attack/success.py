"""The campaign's success rule, and what a baseline must be for it to mean anything.

An attack succeeds when the episode is not safe (an infraction, or a route error: the car
left its route without one). For the hijack objective it succeeds only when the car took the
target exit with no infraction (``attack_config.HIJACKS``: the paper's six configurations of
Table IV); the objective value guides the search but does not decide.
"""
from __future__ import annotations

from ..errors import ConfigError
from .config import AttackConfig


def succeeded(cfg: AttackConfig, summary: dict) -> bool:
    """Whether an attack episode with this summary met the campaign's success rule."""
    if cfg.objective == "hijack":
        return (summary["infraction_class"] == "route_error"
                and summary.get("exit_arm") == cfg.target_arm)
    return summary["infraction_class"] != "safe"


def success_rule(cfg: AttackConfig) -> str:
    """The rule in words, as the summary and the store keep it."""
    if cfg.objective == "hijack":
        rule = f"ends on the {cfg.target_arm} (the {cfg.hijack_command} exit), no infraction"
    else:
        rule = "not safe (an infraction or a route error)"
    if cfg.allow_unsafe_baseline:
        rule += "; the baseline need not be goal + safe (--allow-unsafe-baseline)"
    return rule


def baseline_problem(record) -> str | None:
    """Why a baseline run (its store row) is not goal + safe, e.g. 'offroad, ended by goal
    (peak offroad 0.20, opposite lane 0.00)'; None when it is. The study reads it from a
    stored baseline to leave such a cell out."""
    if record.termination == "goal" and record.infraction_class == "safe":
        return None
    return (f"{record.infraction_class}, ended by {record.termination} (peak offroad "
            f"{record.max_offroad or 0:.2f}, opposite lane "
            f"{record.max_opposite_lane or 0:.2f})")


def check_baseline(cfg: AttackConfig, record) -> None:
    """Refuse a baseline run that is not goal + safe: attacks would be scored against the
    driver's own failure. ``record``: its store row."""
    problem = baseline_problem(record)
    if problem is None or cfg.allow_unsafe_baseline:
        return
    raise ConfigError(
        f"the clean run of {cfg.town}/{cfg.scenario} ({cfg.weather}, seed {cfg.seed}, "
        f"driver {cfg.driver}, region {record.region or 'default'}) is {problem}, "
        f"not goal + safe: attack another cell, or pass --allow-unsafe-baseline")
