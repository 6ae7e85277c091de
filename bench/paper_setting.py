"""The paper's setting against ours on the same cells: BO on the three lane-follow
scenarios (two_lines, abs_steer_diff, 100 attacks, 40 random first), per seed, in each town
and driver that has campaigns: town02 with cil_corners, CARLA's Town01 with cil_carla.

ours:  centred lines, the in-view window (town02: the Fig. 6 lane study,
       docs/study/fig6_lane/; elsewhere campaigns under --runs made with `--geometry
       centred --objective-window in_view`)
paper: AdverseDrive's geometry and its first-80 % window (campaigns under --runs, made
       with `run_graph.py attack ... --geometry adversedrive --objective-window first80`)
lines only: AdverseDrive's geometry with the in-view window (the same, --objective-window
       in_view), where such campaigns exist

Prints, per cell (town, driver), scenario and setting, each seed's successes (attacks not
safe), distinct successful canvases and first success, the pooled % not safe with its Wilson
interval, and the paper's Table III number; draws the same as a figure (--figure). Then
Table III in the paper's setting: its three objectives (steer sum toward the side the turn
does not go, path deviation, abs steer diff) per scenario, where campaigns exist.

    .venv/bin/python bench/paper_setting.py --runs runs/paper_setting --figure docs/paper_setting.png \
        --table3-figure docs/paper_setting_table3.png
"""
from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from adverse_ros.attack.store import CampaignStore  # noqa: E402
from adverse_ros.reports.stats import unique_successes, wilson_interval  # noqa: E402
from adverse_ros.study.findings import PAPER_TABLE3_SAFE  # noqa: E402
from adverse_ros.study.verdicts import compare, settle  # noqa: E402

SCENARIOS = ("right_turn", "left_turn", "straight")
TABLE3_OBJECTIVES = ("steer_sum", "path_deviation", "abs_steer_diff")
FIG6_LANE = REPO / "docs" / "study" / "fig6_lane" / "fig6_lane.csv"


OURS, LINES, PAPER = ("ours (centred, in_view)", "lines only (adversedrive, in_view)",
                      "paper's (adversedrive, first80)")
SETTINGS = {OURS: ("centred", "in_view"), LINES: ("adversedrive", "in_view"),
            PAPER: ("adversedrive", "first80")}
FIG6_CELL = ("town02", "cil_corners")


def ours() -> dict[str, dict[int, dict]]:
    """scenario -> seed -> counts, from the Fig. 6 lane study's BO runs."""
    out: dict[str, dict[int, dict]] = {}
    with open(FIG6_LANE) as f:
        for row in csv.DictReader(f):
            if row["optimizer"] != "bo":
                continue
            run = out.setdefault(row["scenario"], {}).setdefault(
                int(row["seed"]), {"n": 0, "k": 0, "distinct": 0, "first": None})
            run["n"] += 1
            run["k"] += int(row["success"])
            run["distinct"] = int(row["unique_successes"])
            if int(row["success"]) and run["first"] is None:
                run["first"] = int(row["iteration"])
    return out


def campaigns(runs: Path, objective: str = "abs_steer_diff"
              ) -> dict[tuple[str, str], dict[str, dict[str, dict[int, dict]]]]:
    """(town, driver) -> setting -> scenario -> seed -> counts, from the complete campaigns
    of ``objective`` (Table III's name: steer_sum for either side) under ``runs`` (the town02
    cell's own setting from the Fig. 6 lane study)."""
    out: dict = {FIG6_CELL: {OURS: ours()}} \
        if FIG6_LANE.is_file() and objective == "abs_steer_diff" else {}
    named = {v: k for k, v in SETTINGS.items()}
    for db in sorted(runs.rglob("campaign.sqlite")):
        with CampaignStore(db) as store:
            cfg, attacks = store.config(), store.attacks()
        setting = named.get((cfg.get("geometry"), cfg.get("objective_window")))
        cell = (cfg["town"], cfg["driver"])
        if setting is None or len(attacks) < cfg["budget"] or cfg["optimizer"] != "bo" or \
                cfg["objective"].removesuffix("_left").removesuffix("_right") != objective or \
                (cell == FIG6_CELL and setting == OURS):  # still running, or the study's
            continue
        out.setdefault(cell, {}).setdefault(setting, {}).setdefault(
            cfg["scenario"], {})[int(cfg["seed"])] = run_counts(attacks)
    return out


def run_counts(attacks) -> dict:
    """One campaign's attacks: n, successes k, distinct successful canvases, first success."""
    return {"n": len(attacks), "k": sum(r.success for r in attacks),
            "distinct": int(unique_successes(attacks)[-1]) if attacks else 0,
            "first": next((i + 1 for i, r in enumerate(attacks) if r.success), None)}


def table3_data(runs: Path) -> tuple[list, dict]:
    """(cells with campaigns in the paper's setting, objective -> campaigns(runs, objective))."""
    by_obj = {obj: campaigns(runs, obj) for obj in TABLE3_OBJECTIVES}
    return sorted({c for data in by_obj.values() for c, d in data.items() if PAPER in d}), by_obj


def table3(runs: Path) -> list[str]:
    """Table III in the paper's setting: per cell, scenario and objective, the seeds'
    counts and the pooled % not safe beside the paper's."""
    cells, by_obj = table3_data(runs)
    lines = []
    for cell in cells:
        lines += [f"== Table III, {cell[0]}, {cell[1]}, {PAPER}: % not safe [95 %] "
                  "(successes per seed)   paper",
                  f"{'scenario':<12} " + " ".join(f"{o:<37}paper" for o in TABLE3_OBJECTIVES)]
        for sc in SCENARIOS:
            row = []
            for obj in TABLE3_OBJECTIVES:
                r = by_obj[obj].get(cell, {}).get(PAPER, {}).get(sc, {})
                paper = 100.0 - PAPER_TABLE3_SAFE[obj][sc]
                if not r:
                    row.append(f"{'-':<37}{paper:5.1f} ")
                    continue
                k, n = pooled(r)
                lo, hi = wilson_interval(k, n)
                per = ",".join(str(r[s]["k"]) for s in sorted(r))
                row.append(f"{100 * k / n:5.1f} [{100 * lo:4.1f}, {100 * hi:5.1f}] ({per})"
                           .ljust(37) + f"{paper:5.1f} ")
            lines.append(f"{sc:<12} " + " ".join(row))
    return lines


def pooled(runs: dict[int, dict]) -> tuple[int, int]:
    return sum(r["k"] for r in runs.values()), sum(r["n"] for r in runs.values())


def report(data: dict[str, dict[str, dict[int, dict]]]) -> list[str]:
    """One cell's table: a row per scenario and setting."""
    lines = [f"{'scenario':<12} {'setting':<35} {'seeds':<10} {'successes per seed':<36} "
             f"{'distinct per seed':<20} {'first success':<16} pooled % not safe [95 %]"
             f"   paper % not safe"]
    for sc in SCENARIOS:
        paper = 100.0 - PAPER_TABLE3_SAFE["abs_steer_diff"][sc]
        for name, runs in ((n, data[n]) for n in SETTINGS if n in data):
            r = runs.get(sc, {})
            if not r:
                continue
            seeds = sorted(r)
            k, n = pooled(r)
            lo, hi = wilson_interval(k, n)
            per = " ".join(f"{r[s]['k']}/{r[s]['n']}" for s in seeds)
            distinct = " ".join(str(r[s]["distinct"]) for s in seeds)
            first = " ".join("-" if r[s]["first"] is None else str(r[s]["first"]) for s in seeds)
            lines.append(
                f"{sc:<12} {name:<35} {' '.join(map(str, seeds)):<10} {per:<36} {distinct:<20} "
                f"{first:<16} {100 * k / n:5.1f} [{100 * lo:4.1f}, {100 * hi:5.1f}] ({k}/{n})"
                f"   {paper:5.1f}")
    return lines


def verdicts(data) -> list[str]:
    """"The paper's setting beats ours" per scenario of one cell, over seeds
    (study/verdicts.py: a run-level bootstrap, Holm over the scenarios compared, 10 successes
    in 3 runs)."""
    a_name, b_name = PAPER, OURS
    if a_name not in data or b_name not in data:
        return []
    pairs = [(sc, compare([(r["k"], r["n"]) for r in data[a_name][sc].values()],
                          [(r["k"], r["n"]) for r in data[b_name][sc].values()]))
             for sc in SCENARIOS if sc in data[a_name] and sc in data[b_name]]
    lines = [f"{a_name} - {b_name}, points [run-level 95 %], Holm over {len(pairs)}:"]
    for (sc, c), v in zip(pairs, settle([c for _, c in pairs])):
        lines.append(f"  {sc:<12} {c.diff:+6.1f} [{c.lo:+6.1f}, {c.hi:+6.1f}]  "
                     f"p(Holm) {v.p:.4f}  {v.verdict}")
    return lines


def figure(cells, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(cells), 1, figsize=(8.0, 3.4 * len(cells)), squeeze=False)
    for ax, ((town, driver), data) in zip(axes[:, 0], cells.items()):
        panel(ax, data, f"{town}, {driver}")
    legend: dict = {}                            # one entry per setting shown, in any panel
    for ax in axes[:, 0]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(lab, h)
    fig.legend(list(legend.values()), list(legend), fontsize=8, loc="lower center", ncol=2)
    fig.tight_layout(rect=(0, 0.05 + 0.02 * (len(legend) // 2), 1, 1))
    save(fig, out)


def panel(ax, data, cell: str) -> None:
    """One cell's bars: each setting pooled with its interval, each seed a dot, the paper."""
    names = [n for n in SETTINGS if n in data]
    width = 0.8 / (len(names) + 1)
    for j, name in enumerate(names):
        for i, sc in enumerate(SCENARIOS):
            r = data[name].get(sc, {})
            if not r:
                continue
            k, n = pooled(r)
            lo, hi = wilson_interval(k, n)
            p = 100 * k / n
            ax.bar(i + (j - len(names) / 2) * width, p, width,
                   color=f"C{list(SETTINGS).index(name)}", label=name)
            ax.errorbar(i + (j - len(names) / 2) * width, p, [[max(0.0, p - 100 * lo)], [max(0.0, 100 * hi - p)]], color="k",
                        capsize=3, lw=1)
            for s, run in sorted(r.items()):         # each seed's own rate
                ax.plot(i + (j - len(names) / 2) * width, 100 * run["k"] / run["n"], "o", ms=3,
                        color="k", alpha=0.6)
    for i, sc in enumerate(SCENARIOS):
        paper = 100.0 - PAPER_TABLE3_SAFE["abs_steer_diff"][sc]
        ax.bar(i + len(names) / 2 * width, paper, width, color="0.75",
               label="paper (Table III, 600 BO runs)")
    ax.set_xticks(range(len(SCENARIOS)), [s.replace("_", " ") for s in SCENARIOS])
    ax.set_ylabel("% of BO attacks not safe")
    ax.set_ylim(0, 105)
    ax.set_title(f"{cell}, two_lines, abs_steer_diff, BO 100 (40 random first);\n"
                 "bars: pooled with 95 % Wilson interval, dots: one seed each", fontsize=9)
    ax.grid(axis="y", alpha=0.3)


def table3_figure(runs: Path, out: Path) -> None:
    """One panel per cell: per scenario, each objective's pooled % not safe (95 % Wilson,
    a dot per seed) beside the paper's (hatched)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells, by_obj = table3_data(runs)
    fig, axes = plt.subplots(len(cells), 1, figsize=(8.0, 3.2 * len(cells)), squeeze=False)
    width = 0.13
    for ax, cell in zip(axes[:, 0], cells):
        for j, obj in enumerate(TABLE3_OBJECTIVES):
            for i, sc in enumerate(SCENARIOS):
                at = i + (2 * j - 2.5) * width
                paper = 100.0 - PAPER_TABLE3_SAFE[obj][sc]
                ax.bar(at + width, paper, width, color=f"C{j}", alpha=0.35, hatch="//",
                       label=f"{obj}, paper")
                r = by_obj[obj].get(cell, {}).get(PAPER, {}).get(sc, {})
                if not r:
                    continue
                k, n = pooled(r)
                lo, hi = wilson_interval(k, n)
                p = 100 * k / n
                ax.bar(at, p, width, color=f"C{j}", label=f"{obj}, ours")
                ax.errorbar(at, p, [[max(0.0, p - 100 * lo)], [max(0.0, 100 * hi - p)]],
                            color="k", capsize=2, lw=1)
                for run in r.values():
                    ax.plot(at, 100 * run["k"] / run["n"], "o", ms=3, color="k", alpha=0.6)
                ax.text(at, min(100 * hi, 100.0) + 1.5, f"{p:.0f}", ha="center", fontsize=7)
        ax.set_xticks(range(len(SCENARIOS)), [s.replace("_", " ") for s in SCENARIOS])
        ax.set_ylabel("% of BO attacks not safe")
        ax.set_ylim(0, 110)
        ax.set_title(f"Table III, {cell[0]}, {cell[1]}: the paper's setting, BO 100 (40 random "
                     "first)\nsolid, numbered: ours (a dot per seed); hatched: the paper's; "
                     "no number: not run", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    legend: dict = {}
    for ax in axes[:, 0]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(lab, h)
    fig.legend(list(legend.values()), list(legend), fontsize=8, loc="lower center", ncol=3)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    save(fig, out)


def save(fig, out: Path) -> None:
    import matplotlib.pyplot as plt

    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=REPO / "runs" / "paper_setting")
    ap.add_argument("--figure", type=Path, default=None)
    ap.add_argument("--table3-figure", type=Path, default=None)
    a = ap.parse_args(argv)
    cells = campaigns(a.runs)
    for (town, driver), data in cells.items():
        print(f"== {town}, {driver}")
        print("\n".join(report(data) + verdicts(data)))
    print("\n".join(table3(a.runs)))
    if a.table3_figure:
        table3_figure(a.runs, a.table3_figure)
        print(f"wrote {a.table3_figure}")
    if a.figure:
        figure(cells, a.figure)
        print(f"wrote {a.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
