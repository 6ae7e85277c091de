"""The samplers study's results (``run_graph.py study samplers``): which search strategy finds
physical attacks first, on the same cells, budget and seeds (plan.samplers_plan).

    <out>/results/results.md        the page: the comparisons with verdicts, the table, figure
    <out>/results/results.json      every table and comparison
    <out>/results/samplers.csv      per cell and strategy: first success (median, range over
                                    seeds), new distinct successful canvases per episode with a
                                    95 % interval, best objective, CPU per proposal
    <out>/results/curves.csv        per run and episode: distinct successes, best objective
    <out>/results/comparisons.csv   each strategy against random and against bo
                                    (verdicts.py's rules: the seed the unit, Holm over the
                                    pairs compared), and the default campaign's strategy
                                    by the rule of DEFAULT
    <out>/results/figures/samplers.png

Each cell is kept apart in the table; the comparisons pool the cells both strategies ran,
each run (cell and seed) one unit.
Written from whatever the stores hold, so it also reports a study that is not finished.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from . import tables, verdicts
from .findings import covers, settle, show_diff, show_runs
from .findings import runs as runs_of
from .verdicts import MIN_RUNS, MIN_SUCCESSES, compare
from .manifest import Study
from .plan import SAMPLERS, TOWNS
from .results import md_table, write_csv

DPI = 100
# Comparisons made, fixed before the run: every strategy against random search and against
# BO (the default campaign's).
PAIRS = ([(s, "random") for s in SAMPLERS if s != "random"]
         + [(s, "bo") for s in SAMPLERS if s not in ("bo", "random")])
DEFAULT = "bo"
# The default campaign's strategy changes only to a black-box strategy (the default attack
# must work against any driver, external nodes included: not gradient) whose "beats bo" is
# confirmed, pooled over the cells run (each run a unit, Holm over the pairs compared); of
# several, the one with the highest rate. Fixed before the run.


def _loaded(study: Study) -> list[tables.Loaded]:
    return [tables.load(study.folder(s), s) for s in study.specs if s.section == "samplers"]


def summary(runs: list[tables.Loaded]) -> list[dict]:
    """One tables.optimizer_row per (cell, strategy), cells and strategies in plan order."""
    groups: dict[tuple[str, str], list[tables.Loaded]] = {}
    for d in runs:
        groups.setdefault((d.spec.config.scenario, d.spec.tag), []).append(d)
    return [{"cell": cell, **tables.optimizer_row(opt, ds)} for (cell, opt), ds in groups.items()]


def curves(runs: list[tables.Loaded]) -> list[dict]:
    return [row for d in runs for row in tables.search_curves([d], cell=d.spec.config.scenario)]


def comparisons(rows: list[dict]) -> list[dict]:
    """"A finds distinct successful canvases faster than B", pooled over the cells both ran
    (with episodes), per PAIRS. The seed (run) is the unit: each side is its runs' distinct
    successes of their episodes, with a cluster-bootstrap interval, and the pairs compared
    are one family (Holm's adjustment over them; findings.settle, verdicts.py)."""
    out = []
    for a, b in PAIRS:
        ra = {r["cell"]: r for r in rows if r["optimizer"] == a and r["unique_n"]}
        rb = {r["cell"]: r for r in rows if r["optimizer"] == b and r["unique_n"]}
        both = [c for c in ra if c in rb]
        if not both:
            continue
        ua, ub = (runs_of([by[c] for c in both], "unique") for by in (ra, rb))
        ka, na = verdicts.successes(ua), verdicts.episodes(ua)
        c, unit = compare(ua, ub), "seed" if len(both) == 1 else "run"
        out.append({"finding": f"{a} beats {b}", "strategy": a, "against": b,
                    "rate": ka / na, "cells": " ".join(both),
                    "ours": f"{a} {show_runs(ua, unit)}, {b} {show_runs(ub, unit)}; "
                            f"{a} - {b} {show_diff(c)}",
                    "verdict": "", "covers": covers(len(both), ka + verdicts.successes(ub),
                                                    by=ua + ub),
                    "first_success": f"{a} {_firsts(ra, both)}; {b} {_firsts(rb, both)}",
                    "_tests": [(f"{a} - {b}", c)]})
    return settle(out)


def default_choice(pairs: list[dict]) -> dict:
    """The default campaign's strategy by the rule above, as a row like the comparisons'."""
    won = [p for p in pairs if p["against"] == DEFAULT and p["verdict"] == "confirmed"
           and p["strategy"] != "gradient"]
    best = max(won, key=lambda p: p["rate"], default=None)
    name = best["strategy"] if best else DEFAULT
    why = (f"{name} beats {DEFAULT} (confirmed)" if best else
           f"no black-box strategy is confirmed to beat {DEFAULT}")
    return {"finding": "the default campaign's strategy", "cells": best["cells"] if best else "",
            "ours": why, "verdict": name, "covers": best["covers"] if best else "",
            "first_success": ""}


def _firsts(by_cell: dict, cells: list[str]) -> str:
    return "; ".join(f"{c} {by_cell[c]['first_success']}" for c in cells)


def figure(curve_rows: list[dict], town: str = TOWNS[0]):
    """Per cell (columns) of ``town``: the best objective so far (median over seeds) and the
    distinct successful canvases so far (mean over seeds) against attack episodes, one line
    per strategy."""
    cells = list(dict.fromkeys(r["cell"] for r in curve_rows))
    if not cells:
        return None
    fig, axes = plt.subplots(2, len(cells), figsize=(3.6 * len(cells) + 1.2, 6.0),
                             squeeze=False, sharex=True)
    for j, cell in enumerate(cells):
        for k, opt in enumerate(SAMPLERS):
            mine = [r for r in curve_rows if r["cell"] == cell and r["optimizer"] == opt]
            seeds = sorted({r["seed"] for r in mine})
            if not seeds:
                continue
            runs = [[r for r in mine if r["seed"] == s] for s in seeds]
            n = min(len(r) for r in runs)
            best = np.array([[r["best_objective"] for r in run[:n]] for run in runs], float)
            uniq = np.array([[r["unique_successes"] for r in run[:n]] for run in runs], float)
            x = np.arange(1, n + 1)
            style = {"color": plt.get_cmap("tab10")(k), "lw": 1.6,
                     "ls": "--" if opt in ("bo_wrap", "gradient") else "-"}
            with np.errstate(all="ignore"):
                axes[0, j].plot(x, np.nanmedian(best, 0), label=f"{opt} ({len(seeds)})", **style)
            axes[1, j].plot(x, uniq.mean(0), **style)
        axes[0, j].set_title(cell, fontsize=9)
        axes[1, j].set_ylim(0, max(1.0, axes[1, j].get_ylim()[1]))   # counts: never below 0
        axes[1, j].set_xlabel("attack episode")
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("best objective so far\n(median over seeds)")
    axes[1, 0].set_ylabel("distinct successful canvases\n(mean over seeds)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=8, title="strategy (seeds)",
               title_fontsize=8)
    fig.suptitle(f"Which sampler finds attacks first\n({town}, two_lines, abs_steer_diff)",
                 fontsize=10)
    fig.tight_layout(rect=(0, 0, 1 - 1.2 / (3.6 * len(cells) + 1.2), 0.93))
    return fig


def _cell_view(r: dict) -> dict:
    first = ("-" if not r["runs_with_success"] else
             f"{_fmt(r['first_success_median'])} ({r['first_success_min']:.0f}-"
             f"{r['first_success_max']:.0f})")
    rate = "-" if not r["unique_n"] else (f"{r['unique_pct']:.1f} [{r['unique_lo']:.1f}, "
                                          f"{r['unique_hi']:.1f}]")
    return {"cell": r["cell"], "optimizer": r["optimizer"], "runs": r["runs"],
            "first": first, "with": f"{r['runs_with_success']}/{r['runs']}",
            "per_run": r["unique_final"], "rate": rate,
            "best": _fmt(r["best_objective_median"], 2),
            "cpu": _fmt(r["propose_s_mean"], 3), "fallbacks": r["fallback_proposals"],
            "left_out": r["left_out"]}


def _fmt(v: float, digits: int = 1) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return "after the budget" if v == math.inf else f"{v:.{digits}f}"


def render(study: Study, rows: list[dict], pairs: list[dict], fig: str | None) -> str:
    m = study.manifest()
    done, planned = study.progress()
    view = [_cell_view(r) for r in rows]
    lines = ["# Which sampler finds physical attacks first", "",
             f"Study `samplers` at scale {m.get('scale')}, driver {', '.join(m['drivers'])}, "
             f"town {m.get('towns', TOWNS)[0]}, cells {', '.join(m['sections'])}; code commit "
             f"`{m.get('commit', '')[:12]}`; "
             f"{done} of {planned} attack episodes run.", "",
             "A success is the campaign's rule (not safe). Rates count each distinct painted "
             "canvas once (a hash of the canvas). First success: the attack episode of the "
             "first success, median over the seeds (a run without one counts as after the "
             "budget) and the range over the runs that had one. CPU: the campaign process's "
             "CPU to propose one attack, the mean (a round-based strategy spends it on "
             "one proposal in a round; the median is in samplers.csv).", "",
             "## Comparisons (rules fixed before the run)", "",
             "Each run (a cell and seed) is one unit: a side's rate pools its runs, with each "
             "run's distinct successes beside it; the difference has a 95 % interval from "
             "resampling the runs of each side and each picked run's successes from its own "
             f"rate ({verdicts.RESAMPLES:,} times, a fixed seed), and a bootstrap p, "
             f"Holm-adjusted over the {sum('against' in p for p in pairs)} pairs compared. "
             "Confirmed: the interval above 0 and the adjusted p below 0.05; refuted: below 0 "
             f"likewise; a verdict needs {MIN_SUCCESSES} successes, from at least {MIN_RUNS} "
             "runs.", "",
             md_table(pairs, [("finding", "comparison"), ("ours", "ours"),
                               ("verdict", "verdict"), ("covers", "covers")]), ""]
    if fig:
        lines += [f"![samplers]({fig})", ""]
    lines += ["## Per cell and strategy", "",
              md_table(view, [("cell", "cell"), ("optimizer", "strategy"), ("runs", "runs"),
                               ("first", "first success, median (range)"),
                               ("with", "runs with a success"),
                               ("per_run", "distinct successes per run"),
                               ("rate", "% of episodes a new distinct success [95 %]"),
                               ("best", "best objective (median)"),
                               ("cpu", "CPU per proposal, mean [s]"),
                               ("fallbacks", "proposals by BO's Sobol fallback"),
                               ("left_out", "left out")])]
    return "\n".join(lines) + "\n"


def write_samplers_results(study: Study, reports: bool = False,
                           out: str | Path | None = None) -> Path:
    """Write the samplers study's results under ``out`` (default <study>/results); returns
    the page's path. reports: unused (the campaigns are reported by ``report``)."""
    out = Path(out) if out is not None else study.out / "results"
    (out / "figures").mkdir(parents=True, exist_ok=True)
    runs = _loaded(study)
    rows, curve_rows = summary(runs), curves(runs)
    pairs = comparisons(rows)
    pairs.append(default_choice(pairs))
    for name, data in (("samplers", rows), ("curves", curve_rows), ("comparisons", pairs)):
        write_csv(out / f"{name}.csv", data)
    (out / "results.json").write_text(json.dumps(
        {"manifest": {k: v for k, v in study.manifest().items() if k != "specs"},
         "samplers": rows, "findings": pairs}, indent=1, default=str))
    fig, link = figure(curve_rows, study.meta.get("towns", TOWNS)[0]), None
    if fig is not None:
        fig.savefig(out / "figures" / "samplers.png", dpi=DPI)
        plt.close(fig)
        link = "figures/samplers.png"
    page = out / "results.md"
    page.write_text(render(study, rows, pairs, link))
    return page
