"""The campaign's result as text: Table III's percentages per class, and how many episodes
it took to the first success (bench/campaign.py)."""
from __future__ import annotations

import math


def episodes_to_first_success(classes: list[str]) -> int | None:
    """1-based index of the first non-safe episode, None if there is none."""
    return next((i + 1 for i, c in enumerate(classes) if c != "safe"), None)


def summary_table(summary: dict) -> str:
    """Table III style: percentage of attack episodes per class (route errors last)."""
    pct = summary["percent"]
    rows = [("safe", pct["safe"]), ("collision", pct["collision"]), ("offroad", pct["offroad"]),
            ("opposite lane", pct["opposite_lane"]), ("route error", pct.get("route_error", 0.0))]
    best = summary["best_objective"]
    lines = [f"{'class':<15}{'% of episodes':>15}", "-" * 30]
    lines += [f"{name:<15}{value:>14.1f}%" for name, value in rows]
    lines += ["-" * 30, f"attacks {summary['attacks']}, successful {summary['successes']}, "
              f"best objective {best if best is None or not math.isfinite(best) else round(best, 4)}"]
    if summary.get("success_rule"):
        lines.append(f"success: {summary['success_rule']}")
    return "\n".join(lines)
