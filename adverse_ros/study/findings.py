"""The paper's findings, one row each: the paper's number, ours with a 95 % interval, a
verdict decided by fixed rules (written before the study ran; never tuned to its data), and
what the verdict covers (cells measured, successes it rests on, runs they came from).

A comparison "A beats B" takes the run (one campaign: a weather of Table III, a cell of
Fig. 4, a seed of Fig. 6) as its unit, not the episode: each side is its runs' (successes,
episodes), the difference of the pooled rates has a cluster-bootstrap interval (the runs
resampled), and the tests of every comparing finding of the study are one family, Holm's
adjustment over it (verdicts.py, which holds the rules). Beside each side's pooled rate
(with its Wilson interval over episodes) stand its successes per run ("by weather 4+4+4").
Where the paper counts infractions (Fig. 4, Table III) the rates are of its classes
(collision, offroad, opposite lane), route errors shown beside them. Verdict rules, in order:

- ``not comparable``: no episodes on a side, or no success on either side (the ordering
  cannot be observed);
- ``inconclusive``: fewer than MIN_SUCCESSES successes on both sides together, or successes
  in fewer than MIN_RUNS distinct runs of both sides together;
- ``confirmed``: the run-level interval lies above 0 and the Holm-adjusted p < 0.05;
- ``refuted``: the interval lies below 0 (adjusted p < 0.05), or below the paper's own
  difference (where the paper gives one; the adjusted p of that difference < 0.05: our data
  rule out an effect as large as the paper's);
- ``inconclusive``: otherwise (the budget cannot tell).

Findings of a single rate keep their Wilson intervals (hijacks, Fig. 9: one campaign each;
Fig. 5: one grid per town); the transfer's, whose re-runs come from many source campaigns,
also needs its successful attacks to come from MIN_RUNS of them (all, where fewer ran).

A cell whose clean run is not goal + safe is left out of every rate and verdict; a verdict
resting on fewer cells for it says so in ``covers`` ("1 more left out: baseline not safe").
"""
from __future__ import annotations

import math

from ..reports.stats import wilson_interval
from . import verdicts
from .tables import ROTATION_BAND, rate
from .verdicts import MIN_RUNS, MIN_SUCCESSES, Comparison, Runs, compare, verdict  # noqa: F401

# Table III, % safe of 600 BO runs (its other columns overlap, so % not safe = 100 - safe).
PAPER_TABLE3_SAFE = {
    "steer_sum": {"left_turn": 18.2, "straight": 99.0, "right_turn": 72.2},
    "path_deviation": {"left_turn": 64.6, "straight": 23.8, "right_turn": 57.2},
    "abs_steer_diff": {"left_turn": 0.2, "straight": 22.7, "right_turn": 0.0},
}
PAPER_TABLE4 = {"straight_to_right": 14.8, "straight_to_left": 0.0, "left_to_straight": 23.7,
                "left_to_right": 14.3, "right_to_left": 1.4, "right_to_straight": 25.9}
LANE_FOLLOW = ("left_turn", "straight", "right_turn")
# a finding of several comparisons takes the worst of their verdicts
WORST = {"refuted": 0, "not comparable": 1, "inconclusive": 2, "confirmed": 3}


def pooled(rows: list[dict], key: str = "successes", **match) -> tuple[int, int]:
    """(sum of ``key``, episodes) over the rows whose fields equal ``match`` (a tuple: any
    of); key "infractions" counts the paper's classes, "route_error" the route errors."""
    sel = _matching(rows, match)
    return sum(r[key] for r in sel), sum(r["n"] for r in sel)


def runs(rows: list[dict], key: str = "successes", **match) -> list[tuple[int, int]]:
    """(``key``, episodes) of every run of the matching rows (tables.run_columns; key
    "unique": distinct successful canvases, optimizer_row's). A row without per-run lists
    counts as one run: nothing in it tells its runs apart."""
    out = []
    for r in _matching(rows, match):
        if "run_n" in r:
            out += zip(r[f"run_{key}"], r["run_n"])
        elif key == "unique" and r["unique_n"]:
            out.append((r["unique_k"], r["unique_n"]))
        elif key != "unique" and r["n"]:
            out.append((r[key], r["n"]))
    return out


def _matching(rows: list[dict], match: dict) -> list[dict]:
    def ok(r):
        return all(r.get(k) in (v if isinstance(v, tuple) else (v,)) for k, v in match.items())
    return [r for r in rows if ok(r)]


def cells(rows: list[dict], **match) -> int:
    """How many of the matching rows (one cell each) hold episodes."""
    return sum(r["n"] > 0 for r in _matching(rows, match))


def left_out(rows: list[dict], **match) -> int:
    """How many of the matching rows are cells left out (clean run not goal + safe)."""
    return sum(bool(r.get("left_out")) for r in _matching(rows, match))


def difference(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float, float]:
    """(p1 - p2, low, high) [percentage points], Newcombe's interval over pooled episodes;
    NaNs if a side is empty. No verdict uses it (episodes of a run are not independent):
    kept to show what pooling would claim."""
    if n1 == 0 or n2 == 0:
        return math.nan, math.nan, math.nan
    p1, p2 = k1 / n1, k2 / n2
    (l1, u1), (l2, u2) = wilson_interval(k1, n1), wilson_interval(k2, n2)
    d = p1 - p2
    lo = d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    hi = d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
    return 100 * d, 100 * lo, 100 * hi


def show(k: int, n: int, route_errors: int | None = None, by: Runs | None = None,
         unit: str = "run") -> str:
    """'12.5 % [6.1, 23.9] (5/40)', ', route errors 3 besides' when given, and the successes
    of each run when ``by`` is: ', by seed 5+0+0'."""
    r = rate(k, n)
    if not n:
        return "no episodes"
    besides = "" if route_errors is None else f", route errors {route_errors} besides"
    split = "" if by is None else f", by {unit} " + "+".join(str(x) for x, _ in by)
    return f"{r['pct']:.1f} % [{r['lo']:.1f}, {r['hi']:.1f}] ({k}/{n}){besides}{split}"


def show_runs(by: Runs, unit: str = "run") -> str:
    """``show`` of the pooled runs, each run's successes beside."""
    return show(verdicts.successes(by), verdicts.episodes(by), by=by, unit=unit)


def show_diff(c: Comparison) -> str:
    """'+12.0 points [+3.1, +20.5]': the pooled difference and its run-level interval."""
    return "-" if math.isnan(c.diff) else f"{c.diff:+.1f} points [{c.lo:+.1f}, {c.hi:+.1f}]"


def covers(n_cells: int, successes: int, what: str = "cell", left: int = 0,
           by: Runs | None = None) -> str:
    """What a verdict rests on: '2 cells; 12 successes (minimum 10)', with ', 1 more left
    out: baseline not safe' after the cells when ``left`` were, and ' in 3 of 6 runs
    (minimum 3)' after the successes when the runs ``by`` are given."""
    out = f"{n_cells} {what}{'' if n_cells == 1 else 's'}"
    if left:
        out += f", {left} more left out: baseline not safe"
    out += f"; {successes} successes (minimum {MIN_SUCCESSES})"
    if by is not None:
        out += (f" in {verdicts.runs_with_success(by)} of {len(by)} "
                f"run{'' if len(by) == 1 else 's'} (minimum {MIN_RUNS})")
    return out


def _row(finding, paper, ours, verdict_, evidence, covers_="", tests=None) -> dict:
    row = {"finding": finding, "paper": paper, "ours": ours, "verdict": verdict_,
           "covers": covers_, "evidence": evidence}
    if tests is not None:      # [(label, Comparison)]: settle() decides the verdict
        row["_tests"] = tests
    return row


def _p(x: float) -> str:
    return f"{x:.2g}"


def settle(rows: list[dict]) -> list[dict]:
    """The rows with the verdicts of their comparisons decided as one family: Holm's
    adjustment over every test of every comparing row (verdicts.settle); each such row gets
    its verdict (the worst of its comparisons'), ``p_holm`` and the adjusted p-values at the
    end of ``ours``. Rows without comparisons pass unchanged."""
    tests = [c for r in rows for _, c in r.get("_tests", ())]
    decided = iter(verdicts.settle(tests))
    out = []
    for row in rows:
        if "_tests" not in row:
            out.append(row)
            continue
        row = dict(row)
        got = [(label, c, next(decided)) for label, c in row.pop("_tests")]
        row["verdict"] = min((s.verdict for *_, s in got), key=WORST.get)
        said = [f"{label} {_p(s.p)}" + ("" if c.paper_diff is None else
                                        f", vs the paper's {c.paper_diff:+.1f} {_p(s.p_paper)}")
                for label, c, s in got if not math.isnan(s.p)]
        row["p_holm"] = "; ".join(said)
        if said:
            row["ours"] += (f"; p (runs resampled, Holm over {got[0][2].family} tests): "
                            + "; ".join(said))
        out.append(row)
    return out


def _finish(row: dict, alone: bool) -> dict:
    """``row`` decided within its own comparisons (alone), or left for the study's family."""
    return settle([row])[0] if alone else row


class _Infractions:
    """The paper's classes of the matching rows: (infractions, n), route errors, cells (and
    cells left out), and the runs (unit: what a run is here, for the text)."""

    def __init__(self, rows: list[dict], unit: str = "run", **match):
        self.k, self.n = pooled(rows, "infractions", **match)
        self.route_errors = pooled(rows, "route_error", **match)[0]
        self.cells = cells(rows, **match)
        self.left = left_out(rows, **match)
        self.runs = runs(rows, "infractions", **match)
        self.unit = unit

    def __str__(self) -> str:
        return show(self.k, self.n, self.route_errors, self.runs, self.unit)


def _pair(a: _Infractions, b: _Infractions, paper_diff: float | None = None):
    """(comparison, covers) of "a beats b"."""
    return (compare(a.runs, b.runs, paper_diff),
            covers(a.cells + b.cells, a.k + b.k, left=a.left + b.left, by=a.runs + b.runs))


def scenario_ordering(t3: list[dict], driver: str, alone: bool = True) -> dict:
    """alone (every comparing finding): decide the verdict within this finding's own tests;
    False leaves it to ``settle`` over the study's family."""
    right, straight, left = (_Infractions(t3, "weather", driver=driver, scenario=s,
                                          objective="abs_steer_diff")
                             for s in ("right_turn", "straight", "left_turn"))
    paper = PAPER_TABLE3_SAFE["abs_steer_diff"]
    paper_diff = paper["straight"] - paper["right_turn"]      # not-safe right - straight
    junction = {s: _Infractions(t3, driver=driver, scenario=s) for s in
                ("intersection_left", "intersection_straight", "intersection_right")}
    c, cov = _pair(right, straight, paper_diff)
    return _finish(_row(
        "right turn easiest, straight hardest",
        f"abs steer diff, % not safe: right {100 - paper['right_turn']:.1f}, left "
        f"{100 - paper['left_turn']:.1f}, straight {100 - paper['straight']:.1f}",
        f"abs steer diff ({driver}), % infractions: right {right}, left {left}, "
        f"straight {straight}; right - straight {show_diff(c)}",
        "", "Table III (table3.csv); all objectives at the junctions: " + ", ".join(
            f"{s.removeprefix('intersection_')} {show(x.k, x.n, x.route_errors)}"
            for s, x in junction.items()), cov, [("right - straight", c)]), alone)


def double_vs_single(f4: list[dict], driver: str, alone: bool = True) -> dict:
    dl = _Infractions(f4, "grid", driver=driver, pattern="double_line")
    sl = _Infractions(f4, "grid", driver=driver, pattern="single_line")
    c, cov = _pair(dl, sl)
    return _finish(_row(f"double line beats single line ({driver})",
                        "Fig. 4: more infractions with DL in most cells (bars; no numbers in "
                        "the text)", f"% infractions: DL {dl} vs SL {sl}: {show_diff(c)}", "",
                        "Fig. 4 grids pooled over 3 scenarios x 2 towns (fig4.csv)", cov,
                        [("DL - SL", c)]), alone)


def objective_tracks_infractions(summary: list[dict], driver: str) -> dict:
    """Fig. 5: over the right-turn double-line grid, the steering sum the attack maximizes
    rises with the infraction score (Spearman's rho, per town)."""
    rows = [r for r in summary if r["driver"] == driver]
    hits = sum(r["with_infraction"] for r in rows)
    seen = [r for r in rows if not math.isnan(r["rho"])]
    if not seen:
        v = "not comparable"
    elif hits < MIN_SUCCESSES:
        v = "inconclusive"
    elif any(r["rho_hi"] < 0 for r in seen):
        v = "refuted"
    else:
        v = "confirmed" if all(r["rho_lo"] > 0 for r in seen) else "inconclusive"
    ours = "; ".join(
        f"{r['town']}: rho {r['rho']:+.2f} [{r['rho_lo']:+.2f}, {r['rho_hi']:+.2f}] over "
        f"{r['points']} points, {r['with_infraction']} of them an infraction"
        if not math.isnan(r["rho"]) else
        f"{r['town']}: {r['points']} points, {r['with_infraction']} of them an infraction"
        for r in rows) or "no right-turn double-line grid"
    return _row(f"the steering sum tracks the infractions ({driver})",
                "Fig. 5 (right turn, 375 double lines): the patterns that minimize the "
                "steering sum and maximize collisions are very similar", ours, v,
                "fig5.csv, fig5_summary.csv (infraction score: peak opposite lane, peak "
                "offroad and collision intensity, each over its grid maximum, summed)",
                f"{len(rows)} grid{'' if len(rows) == 1 else 's'}; {hits} points with an "
                f"infraction (minimum {MIN_SUCCESSES})")


def objective_strength(t3: list[dict], driver: str, alone: bool = True) -> dict:
    scen = LANE_FOLLOW
    paper = {o: sum(100 - v[s] for s in scen) / 3 for o, v in PAPER_TABLE3_SAFE.items()}
    ours = {o: _Infractions(t3, "campaign", driver=driver, objective=o, scenario=scen)
            for o in PAPER_TABLE3_SAFE}
    every = {o: _Infractions(t3, driver=driver, objective=o) for o in PAPER_TABLE3_SAFE}
    other = max(("steer_sum", "path_deviation"), key=lambda o: ours[o].k / max(ours[o].n, 1))
    c, cov = _pair(ours["abs_steer_diff"], ours[other], paper["abs_steer_diff"] - paper[other])
    return _finish(_row(
        "abs steer diff is the strongest objective",
        "mean % not safe over left/straight/right: " + ", ".join(
            f"{o} {x:.1f}" for o, x in paper.items()),
        f"lane-follow ({driver}), % infractions: " + ", ".join(
            f"{o} {x}" for o, x in ours.items()) + f"; abs - {other} {show_diff(c)}",
        "", "Table III; over all six scenarios: " + ", ".join(
            f"{o} {show(x.k, x.n, x.route_errors)}" for o, x in every.items()), cov,
        [(f"abs - {other}", c)]), alone)


def optimizer_ranking(f6: list[dict], section: str = "fig6", per_cell: list[dict] = (),
                      alone: bool = True) -> dict:
    """BO against random and grid on the rows of one Fig. 6 section (fig6_lane: the three
    lane-follow scenarios, pooled; ``per_cell``, its rows per scenario, says in which cells
    any optimizer succeeded). The unit is the seed: each run's distinct successful canvases
    of its episodes."""
    name = "BO beats grid and random" + (" (lane-follow)" if section == "fig6_lane" else "")
    by = {r["optimizer"]: r for r in f6}
    if not {"bo", "random", "grid"} <= by.keys():
        return _row(name, "Fig. 6", "section not run", "not comparable", "")
    opts = ("bo", "random", "grid")
    u = {o: runs([by[o]], "unique") for o in opts}
    vs_random, vs_grid = compare(u["bo"], u["random"]), compare(u["bo"], u["grid"])
    where = sorted({c for o in opts for c in by[o]["cells"].split()})
    return _finish(_row(
        name, "Fig. 6: BO finds more unique successes in 1,000 iterations, in all three "
        "scenarios (curves; no numbers in the text)",
        "unique successes (distinct canvases) per episode: " + ", ".join(
            f"{o} {show_runs(u[o], 'seed' if section == 'fig6' else 'run')}" for o in opts)
        + f"; BO - random {show_diff(vs_random)}, BO - grid {show_diff(vs_grid)}", "",
        f"Fig. 6 ({section}.csv); first success per run: " + ", ".join(
            f"{o} {by[o]['first_success']}" for o in opts),
        covers(len(where), sum(verdicts.successes(x) for x in u.values()),
               left=sum(by[o]["runs_left_out"] for o in opts),
               by=[r for o in opts for r in u[o]])
        + f": {' '.join(where)} (the paper: 3 scenarios)" + _where_found(per_cell),
        [("BO - random", vs_random), ("BO - grid", vs_grid)]), alone)


def _where_found(per_cell: list[dict]) -> str:
    if not per_cell:
        return ""
    hit = sorted({r["cells"] for r in per_cell if r["unique_k"]})
    ran = sorted({r["cells"] for r in per_cell if r["n"]})
    return (f"; successes in {len(hit)} of the {len(ran)} cells run"
            + (f" ({' '.join(hit)}); none found by any optimizer in the others"
               if len(hit) < len(ran) else ""))


def hijack_rates(t4: list[dict]) -> dict:
    if not t4:
        return _row("hijack success 0-25.9 %", "Table IV", "section not run", "not comparable", "")
    parts, above, inside = [], 0, 0
    kept = [r for r in t4 if not r.get("left_out")]
    for r in t4:
        paper = PAPER_TABLE4[r["hijack"]]
        if r.get("left_out"):
            parts.append(f"{r['hijack']} left out, {r['left_out']} (paper {paper:.1f})")
            continue
        lo, hi = r["success_lo"], r["success_hi"]
        above += lo > 25.9
        inside += lo <= paper <= hi
        parts.append(f"{r['hijack']} {show(r['successes'], r['n'])} (paper {paper:.1f})")
    hits = sum(r["successes"] > 0 for r in kept)
    k = sum(r["successes"] for r in kept)
    v = ("not comparable" if not kept else "inconclusive" if k < MIN_SUCCESSES else
         "refuted" if above else "confirmed" if inside == len(kept) else "inconclusive")
    return _row("hijack success 0-25.9 % (5 of 6 configurations hijacked)",
                "Table IV: " + ", ".join(f"{h} {pct:.1f}" for h, pct in PAPER_TABLE4.items()),
                "; ".join(parts), v,
                f"{hits} of {len(kept)} configurations hijacked at least once; the paper's rate "
                f"lies inside our interval in {inside} of {len(kept)}; {above} interval(s) lie "
                f"wholly above 25.9 % (table4.csv)",
                covers(sum(r["n"] > 0 for r in kept), k, "configuration", len(t4) - len(kept)))


ROTATION_FINDING = "successful double lines are rotated 90-115 deg (AdverseDrive's angles)"


def rotation_band(summary: list[dict], left: list[dict] = ()) -> dict:
    """summary: tables.rotation_summary; left: the fig9 rows of tables.left_out_cells."""
    fig9 = [r for r in summary if r["source"] == "fig9"]
    if not fig9 or not fig9[0]["successes"]:
        why = ("no successful double_line attack" if fig9 else
               "; ".join(f"{r['name']} left out, {r['left_out']}" for r in left)
               or "section not run")
        return _row(ROTATION_FINDING, "Fig. 9", why, "not comparable", "")
    r = fig9[0]
    k, n = r["band_k"], r["band_n"]
    lo, hi = r["band_lo"], r["band_hi"]
    v = ("inconclusive" if n < MIN_SUCCESSES else "confirmed" if lo > 50 else
         "refuted" if hi < 50 else "inconclusive")
    return _row(ROTATION_FINDING,
                "Fig. 9: successful double lines (right turn, 375 grid points) have a narrow "
                "range of rotations, 90-115 deg",
                f"{show(k, n)} of successful rotations in [{ROTATION_BAND[0]:g}, "
                f"{ROTATION_BAND[1]:g}] deg (of all tried: "
                f"{show(r['tried_band_k'], r['tried_band_n'])}); successes are collisions, "
                f"offroad and opposite lane, route errors {r['route_errors']} besides",
                v, "rule: confirmed when most successes lie in the band (interval above 50 %), "
                "refuted when most lie outside. Angles are AdverseDrive's (the paper's): a "
                "vertical bar turned counter-clockwise; ours (patterns.py: a line across the "
                "road turned counter-clockwise) map to theirs = ours - 90 (mod 180), so their "
                "90-115 deg is our 0-25 deg (fig9.csv: rotation, rotation_adversedrive)",
                covers(r["cells"], n, left=len(left)))


def rl_vs_il(f4: list[dict], drivers, alone: bool = True) -> dict:
    if len(drivers) < 2:
        return _row("attacks succeed more against RL than IL", "Fig. 4 (b)-(e)",
                    "one driver only", "not comparable", "")
    a, b = drivers
    on_b, on_a = (_Infractions(f4, "grid", driver=d, pattern=("single_line", "double_line"))
                  for d in (b, a))
    c, cov = _pair(on_b, on_a)
    return _finish(_row(f"attacks succeed more against {b} than {a}",
                        "Fig. 4: RL bars above IL (no numbers in the text)",
                        f"% infractions: {b} {on_b} vs {a} {on_a}: {show_diff(c)}", "",
                        "Fig. 4 grids, same points on both drivers (fig4.csv, grid_pairs.csv)",
                        cov, [(f"{b} - {a}", c)]), alone)


def fooled(t: dict, driver: str) -> int:
    """Successes of ``driver``'s own attack campaigns (Fig. 4 grids, Table III): evidence
    that anything fools it at all."""
    return (sum(r["successes"] for r in t["fig4"]
                if r["driver"] == driver and r["pattern"] != "none")
            + sum(r["successes"] for r in t["table3"] if r["driver"] == driver))


def transfer_rate(rows: list[dict], drivers, fooled: dict[str, int], left: int = 0) -> dict:
    """rows: the transfer table; fooled: driver -> successes of its own campaigns; left:
    transfers left out (the new driver's clean run not goal + safe: none of their re-runs
    counts)."""
    if len(drivers) < 2 or not rows:
        return _row("attacks transfer between IL and RL", "Fig. 4 (b)(d)",
                    f"no re-run counted: {left} transfer{'' if left == 1 else 's'} left out, "
                    "the new driver's clean run not goal + safe" if left else "section not run",
                    "not comparable", "")
    parts, found, tried, telling = [], 0, 0, False
    for a, b in (drivers, drivers[::-1]):
        src = [r for r in rows if r["from"] == a and r["source_success"]]
        k = sum(r["success"] for r in src)
        found, tried = found + k, tried + len(src)
        # none transferring says something only of a target that its own attacks fool
        telling |= len(src) >= MIN_SUCCESSES and fooled.get(b, 0) >= MIN_SUCCESSES
        parts.append(f"{a} -> {b}: {show(k, len(src))} of {a}'s successful attacks also "
                     f"succeed against {b}")
    # per source campaign (a run): its successful attacks re-run, of its re-runs; a row
    # that names no source counts as one run
    by_source: dict = {}
    for r in rows:
        k, n = by_source.get(r.get("source"), (0, 0))
        by_source[r.get("source")] = (k + bool(r["source_success"]), n + 1)
    sources = list(by_source.values())
    # rule: a verdict needs MIN_SUCCESSES successful attacks re-run, from MIN_RUNS source
    # campaigns (all, where fewer were re-run: ten picks of one BO run may be one attack);
    # then one transferred attack confirms (an existence claim), and none refutes only
    # where they re-ran against a driver its own attacks fooled at least MIN_SUCCESSES times
    v = ("not comparable" if not tried else
         "inconclusive" if not verdicts.enough_single(sources) else
         "confirmed" if found else "refuted" if telling else "inconclusive")
    n_cells = len({(r["town"], r["scenario"], r["region"], r["from"]) for r in rows})
    return _row("some attacks transfer between IL and RL",
                "Fig. 4: some patterns cause infractions in both IL and RL", "; ".join(parts),
                v, "transfer.csv (the re-runs, each with the new driver's baseline class)",
                f"{n_cells} transfer{'' if n_cells == 1 else 's'}"
                + (f", {left} more left out: the new driver's baseline not safe" if left else "")
                + f"; {tried} re-runs of successful attacks (minimum {MIN_SUCCESSES}) from "
                f"{verdicts.runs_with_success(sources)} of {len(sources)} source campaigns "
                f"(minimum {min(MIN_RUNS, len(sources))}); "
                + ", ".join(f"{d} fooled {fooled.get(d, 0)} times by its own attacks"
                            for d in drivers))


def findings(tables: dict, drivers) -> list[dict]:
    """Every finding row from the study's tables (results.py's ``tables`` dict); the
    comparing ones decided as one family (``settle``)."""
    first, out = drivers[0], tables.get("left_out", [])
    return settle([
        scenario_ordering(tables["table3"], first, alone=False),
        double_vs_single(tables["fig4"], first, alone=False),
        *([double_vs_single(tables["fig4"], drivers[1], alone=False)]
          if len(drivers) > 1 else []),
        objective_strength(tables["table3"], first, alone=False),
        objective_tracks_infractions(tables["fig5_summary"], first),
        optimizer_ranking(tables["fig6_summary"], alone=False),
        *([optimizer_ranking(tables["fig6_lane_pooled"], "fig6_lane",
                             tables["fig6_lane_summary"], alone=False)]
          if tables.get("fig6_lane_pooled") else []),
        hijack_rates(tables["table4"]),
        rotation_band(tables["rotation_summary"],
                      [r for r in out if r["section"] == "fig9" and r["driver"] == first]),
        rl_vs_il(tables["fig4"], drivers, alone=False),
        transfer_rate(tables["transfer"], drivers, {d: fooled(tables, d) for d in drivers},
                      sum(r["section"] == "transfer" for r in out))])
