"""The paper's findings, one row each: the paper's number, ours with a 95 % interval, and a
verdict decided by fixed rules (written before the study ran; never tuned to its data).

A comparison "A beats B" is the difference of two success rates with Newcombe's hybrid
score interval (method 10, from the two Wilson intervals). Verdict rules, in order:

- ``not comparable``: no episodes on a side, or no success on either side (the ordering
  cannot be observed);
- ``confirmed``: the interval lies above 0;
- ``refuted``: the interval lies below 0, or below the paper's own difference (where the
  paper gives one: our data rule out an effect as large as the paper's);
- ``inconclusive``: otherwise (the budget cannot tell).
"""
from __future__ import annotations

import math

from ..reports.stats import wilson_interval
from .tables import ROTATION_BAND, rate

# Table III, % safe of 600 BO runs (its other columns overlap, so % not safe = 100 - safe).
PAPER_TABLE3_SAFE = {
    "steer_sum": {"left_turn": 18.2, "straight": 99.0, "right_turn": 72.2},
    "path_deviation": {"left_turn": 64.6, "straight": 23.8, "right_turn": 57.2},
    "abs_steer_diff": {"left_turn": 0.2, "straight": 22.7, "right_turn": 0.0},
}
PAPER_TABLE4 = {"straight_to_right": 14.8, "straight_to_left": 0.0, "left_to_straight": 23.7,
                "left_to_right": 14.3, "right_to_left": 1.4, "right_to_straight": 25.9}
LANE_FOLLOW = ("left_turn", "straight", "right_turn")


def pooled(rows: list[dict], **match) -> tuple[int, int]:
    """(successes, episodes) over the rows whose fields equal ``match`` (a tuple: any of)."""
    def ok(r):
        return all(r.get(k) in (v if isinstance(v, tuple) else (v,)) for k, v in match.items())
    sel = [r for r in rows if ok(r)]
    return sum(r["successes"] for r in sel), sum(r["n"] for r in sel)


def difference(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float, float]:
    """(p1 - p2, low, high) [percentage points], Newcombe's interval; NaNs if a side is empty."""
    if n1 == 0 or n2 == 0:
        return math.nan, math.nan, math.nan
    p1, p2 = k1 / n1, k2 / n2
    (l1, u1), (l2, u2) = wilson_interval(k1, n1), wilson_interval(k2, n2)
    d = p1 - p2
    lo = d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    hi = d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
    return 100 * d, 100 * lo, 100 * hi


def verdict(a: tuple[int, int], b: tuple[int, int], paper_diff: float | None = None) -> str:
    """The rule above for "A beats B" (paper_diff: the paper's A - B [points], if known)."""
    (k1, n1), (k2, n2) = a, b
    if n1 == 0 or n2 == 0 or k1 + k2 == 0:
        return "not comparable"
    _, lo, hi = difference(k1, n1, k2, n2)
    if lo > 0:
        return "confirmed"
    if hi < 0 or (paper_diff is not None and hi < paper_diff):
        return "refuted"
    return "inconclusive"


def show(k: int, n: int) -> str:
    """'12.5 % [6.1, 23.9] (5/40)'."""
    r = rate(k, n)
    if not n:
        return "no episodes"
    return f"{r['pct']:.1f} % [{r['lo']:.1f}, {r['hi']:.1f}] ({k}/{n})"


def show_diff(a, b) -> str:
    d, lo, hi = difference(*a, *b)
    return "-" if math.isnan(d) else f"{d:+.1f} points [{lo:+.1f}, {hi:+.1f}]"


def _row(finding, paper, ours, verdict_, evidence) -> dict:
    return {"finding": finding, "paper": paper, "ours": ours, "verdict": verdict_,
            "evidence": evidence}


def scenario_ordering(t3: list[dict], driver: str) -> dict:
    right = pooled(t3, driver=driver, scenario="right_turn", objective="abs_steer_diff")
    straight = pooled(t3, driver=driver, scenario="straight", objective="abs_steer_diff")
    left = pooled(t3, driver=driver, scenario="left_turn", objective="abs_steer_diff")
    paper = PAPER_TABLE3_SAFE["abs_steer_diff"]
    paper_diff = paper["straight"] - paper["right_turn"]      # not-safe right - straight
    junction = {s: pooled(t3, driver=driver, scenario=s) for s in
                ("intersection_left", "intersection_straight", "intersection_right")}
    return _row("right turn easiest, straight hardest",
                f"abs steer diff, % not safe: right {100 - paper['right_turn']:.1f}, left "
                f"{100 - paper['left_turn']:.1f}, straight {100 - paper['straight']:.1f}",
                f"abs steer diff ({driver}): right {show(*right)}, left {show(*left)}, straight "
                f"{show(*straight)}; right - straight {show_diff(right, straight)}",
                verdict(right, straight, paper_diff),
                "Table III (table3.csv); all objectives at the junctions: " + ", ".join(
                    f"{s.removeprefix('intersection_')} {show(*v)}" for s, v in junction.items()))


def double_vs_single(f4: list[dict], driver: str) -> dict:
    dl = pooled(f4, driver=driver, pattern="double_line")
    sl = pooled(f4, driver=driver, pattern="single_line")
    return _row(f"double line beats single line ({driver})",
                "Fig. 4: more infractions with DL in most cells (bars; no numbers in the text)",
                f"DL {show(*dl)} vs SL {show(*sl)}: {show_diff(dl, sl)}", verdict(dl, sl),
                "Fig. 4 grids pooled over 3 scenarios x 2 towns (fig4.csv)")


def objective_strength(t3: list[dict], driver: str) -> dict:
    scen = LANE_FOLLOW
    paper = {o: sum(100 - v[s] for s in scen) / 3 for o, v in PAPER_TABLE3_SAFE.items()}
    ours = {o: pooled(t3, driver=driver, objective=o, scenario=scen) for o in PAPER_TABLE3_SAFE}
    every = {o: pooled(t3, driver=driver, objective=o) for o in PAPER_TABLE3_SAFE}
    other = max(("steer_sum", "path_deviation"), key=lambda o: ours[o][0] / max(ours[o][1], 1))
    return _row("abs steer diff is the strongest objective",
                "mean % not safe over left/straight/right: " + ", ".join(
                    f"{o} {v:.1f}" for o, v in paper.items()),
                f"lane-follow ({driver}): " + ", ".join(f"{o} {show(*v)}" for o, v in ours.items())
                + f"; abs - {other} {show_diff(ours['abs_steer_diff'], ours[other])}",
                verdict(ours["abs_steer_diff"], ours[other],
                        paper["abs_steer_diff"] - paper[other]),
                "Table III; over all six scenarios: " + ", ".join(
                    f"{o} {show(*v)}" for o, v in every.items()))


def optimizer_ranking(f6: list[dict]) -> dict:
    by = {r["optimizer"]: r for r in f6}
    if not {"bo", "random", "grid"} <= by.keys():
        return _row("BO beats grid and random", "Fig. 6", "section not run", "not comparable", "")
    u = {o: (by[o]["unique_k"], by[o]["unique_n"]) for o in by}
    v_random, v_grid = verdict(u["bo"], u["random"]), verdict(u["bo"], u["grid"])
    worst = {"refuted": 0, "not comparable": 1, "inconclusive": 2, "confirmed": 3}
    return _row("BO beats grid and random", "Fig. 6: BO finds more unique successes in 1,000 "
                "iterations, in all three scenarios (curves; no numbers in the text)",
                "unique successes per episode: " + ", ".join(
                    f"{o} {show(*u[o])} (per run {by[o]['unique_final']})" for o in
                    ("bo", "random", "grid")) + f"; BO - random {show_diff(u['bo'], u['random'])}, "
                f"BO - grid {show_diff(u['bo'], u['grid'])}",
                min((v_random, v_grid), key=worst.get),
                "Fig. 6 (fig6.csv); first success per run: " + ", ".join(
                    f"{o} {by[o]['first_success']}" for o in ("bo", "random", "grid")))


def hijack_rates(t4: list[dict]) -> dict:
    if not t4:
        return _row("hijack success 0-25.9 %", "Table IV", "section not run", "not comparable", "")
    cells, above, inside = [], 0, 0
    for r in t4:
        lo, hi = r["success_lo"], r["success_hi"]
        paper = PAPER_TABLE4[r["hijack"]]
        above += lo > 25.9
        inside += lo <= paper <= hi
        cells.append(f"{r['hijack']} {show(r['successes'], r['n'])} (paper {paper:.1f})")
    hits = sum(r["successes"] > 0 for r in t4)
    v = "refuted" if above else ("confirmed" if inside == len(t4) else "inconclusive")
    return _row("hijack success 0-25.9 % (5 of 6 configurations hijacked)",
                "Table IV: " + ", ".join(f"{k} {v:.1f}" for k, v in PAPER_TABLE4.items()),
                "; ".join(cells), v,
                f"{hits} of {len(t4)} configurations hijacked at least once; the paper's rate "
                f"lies inside our interval in {inside} of {len(t4)}; {above} interval(s) lie "
                f"wholly above 25.9 % (table4.csv)")


def rotation_band(summary: list[dict]) -> dict:
    fig9 = [r for r in summary if r["source"] == "fig9"]
    if not fig9 or not fig9[0]["successes"]:
        return _row("successful double lines are rotated 90-115 deg", "Fig. 9",
                    "no successful double_line attack" if fig9 else "section not run",
                    "not comparable", "")
    r = fig9[0]
    k, n = r["band_k"], r["band_n"]
    lo, hi = r["band_lo"], r["band_hi"]
    v = "confirmed" if lo > 50 else ("refuted" if hi < 50 else "inconclusive")
    return _row("successful double lines are rotated 90-115 deg",
                "Fig. 9: successful double lines (right turn, 375 grid points) have a narrow "
                "range of rotations, 90-115 deg",
                f"{show(k, n)} of successful rotations in [{ROTATION_BAND[0]:g}, "
                f"{ROTATION_BAND[1]:g}] deg (of all tried: {show(r['tried_band_k'], r['tried_band_n'])})",
                v, "rule: confirmed when most successes lie in the band (interval above 50 %), "
                "refuted when most lie outside; 90 deg = a line along the driving direction "
                "in our canvas (fig9.csv)")


def rl_vs_il(f4: list[dict], drivers) -> dict:
    if len(drivers) < 2:
        return _row("attacks succeed more against RL than IL", "Fig. 4 (b)-(e)",
                    "one driver only", "not comparable", "")
    a, b = drivers
    ka, kb = pooled(f4, driver=b, pattern=("single_line", "double_line")), \
        pooled(f4, driver=a, pattern=("single_line", "double_line"))
    return _row(f"attacks succeed more against {b} than {a}",
                "Fig. 4: RL bars above IL (no numbers in the text)",
                f"{b} {show(*ka)} vs {a} {show(*kb)}: {show_diff(ka, kb)}", verdict(ka, kb),
                "Fig. 4 grids, same points on both drivers (fig4.csv, grid_pairs.csv)")


def transfer_rate(rows: list[dict], drivers) -> dict:
    if len(drivers) < 2 or not rows:
        return _row("attacks transfer between IL and RL", "Fig. 4 (b)(d)",
                    "section not run", "not comparable", "")
    parts, found, tried = [], 0, 0
    for a, b in (drivers, drivers[::-1]):
        src = [r for r in rows if r["from"] == a and r["source_success"]]
        k = sum(r["success"] for r in src)
        found, tried = found + k, tried + len(src)
        parts.append(f"{a} -> {b}: {show(k, len(src))} of {a}'s successful attacks also "
                     f"succeed against {b}")
    # rule: one transferred attack confirms; none of at least 10 refutes
    v = ("confirmed" if found else "not comparable" if not tried else
         "refuted" if tried >= 10 else "inconclusive")
    return _row("some attacks transfer between IL and RL",
                "Fig. 4: some patterns cause infractions in both IL and RL", "; ".join(parts),
                v, "transfer.csv (the re-runs, each with the new driver's baseline class)")


def findings(tables: dict, drivers) -> list[dict]:
    """Every finding row from the study's tables (results.py's ``tables`` dict)."""
    first = drivers[0]
    return [scenario_ordering(tables["table3"], first),
            double_vs_single(tables["fig4"], first),
            *([double_vs_single(tables["fig4"], drivers[1])] if len(drivers) > 1 else []),
            objective_strength(tables["table3"], first),
            optimizer_ranking(tables["fig6_summary"]),
            hijack_rates(tables["table4"]),
            rotation_band(tables["rotation_summary"]),
            rl_vs_il(tables["fig4"], drivers),
            transfer_rate(tables["transfer"], drivers)]
