"""IL against RL in the paper's setting, where both drive clean: the CIL (`cil_carla`) and
an agent from reward (`rl_lanes` unless --rl says) on the same cells at the same budgets.

Table III  BO, two_lines, abs_steer_diff, 100 attacks (40 random first), the three
           lane-follow scenarios, seeds 1-3 (right turn 1-5), per town: each seed's
           successes (attacks not safe) per driver, and "attacks succeed more against RL"
           per scenario with the seed as the unit (study/verdicts.py: run-level bootstrap,
           Holm over every scenario of every town, >= 10 successes in >= 3 runs)
Fig. 4     the single-line grid (11 positions x 34 rotations), per town and scenario: each
           driver's share not safe; RL - IL with each scenario's grid as a run (a grid has
           no seed); and where both drivers' grids are known point by point, how many of
           the points that fool one fool the other (a CIL grid logged all safe fools none)
transfer   `run_graph.py rerun CAMPAIGN --driver OTHER --top-k K --out DIR` folders under
           --transfers: the successful source attacks re-run against the other driver
           (findings.transfer_rate: one transferred attack confirms, given 10 successful
           sources from 3 campaigns)

Campaigns come from --runs (bench/paper_campaigns.sh RUNS DRIVER table3 fig4); a campaign
(cell and seed) not there comes from --counts, the counts this script writes with --save
(the CIL's were first copied from docs/bench/paper_setting.txt and paper_figures.txt at
de67490, whose campaign folders are gone; the source column says which).

    .venv/bin/python bench/il_vs_rl.py --runs runs/paper_setting --save docs/study/il_vs_rl
"""
from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

from adverse_ros.attack.rerun import recorded_class  # noqa: E402
from adverse_ros.recording.bags import list_episodes, read_episode  # noqa: E402
from adverse_ros.reports.stats import wilson_interval  # noqa: E402
from adverse_ros.study.findings import transfer_rate  # noqa: E402
from adverse_ros.study.verdicts import compare, settle  # noqa: E402
from paper_figures import fig4_data  # noqa: E402
from paper_setting import PAPER, SCENARIOS, campaigns  # noqa: E402

COUNTS = REPO / "docs" / "study" / "il_vs_rl"
FIELDS = ("section", "town", "driver", "scenario", "seed", "n", "k", "source")


def from_runs(runs: Path, drivers) -> list[dict]:
    """One row per complete campaign of ``drivers`` under runs: Table III's BO seeds, Fig. 4's
    grids."""
    rows, where = [], shown(runs)
    for (town, driver), data in campaigns(runs).items():
        if driver in drivers:
            for sc, seeds in data.get(PAPER, {}).items():
                rows += [{"section": "table3", "town": town, "driver": driver, "scenario": sc,
                          "seed": s, "n": r["n"], "k": r["k"], "source": where}
                         for s, r in sorted(seeds.items())]
    for driver in drivers:
        for (town, _, sc), eps in fig4_data(runs, driver).items():
            rows.append({"section": "fig4", "town": town, "driver": driver, "scenario": sc,
                         "seed": "", "n": len(eps), "k": sum(c != "safe" for _, c in eps),
                         "source": where})
    return rows


def shown(path: Path) -> str:
    """path relative to the repository where it lies inside it (the counts file is shared)."""
    p = path.resolve()
    return str(p.relative_to(REPO)) if p.is_relative_to(REPO) else str(path)


def read_counts(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with open(path) as f:
        return [{**r, "n": int(r["n"]), "k": int(r["k"])} for r in csv.DictReader(f)]


def merged(runs: Path, counts: Path, drivers) -> list[dict]:
    """The runs' rows, then the counts file's rows of any campaign (section, town, driver,
    scenario, seed) the runs lack."""
    rows = from_runs(runs, drivers)
    have = {cell(r) for r in rows}
    return rows + [r for r in read_counts(counts) if r["driver"] in drivers and cell(r) not in have]


def cell(r: dict) -> tuple:
    return r["section"], r["town"], r["driver"], r["scenario"], str(r["seed"])


def side(rows, section, town, driver, scenario=None) -> list[tuple[int, int]]:
    return [(r["k"], r["n"]) for r in rows if r["section"] == section and r["town"] == town
            and r["driver"] == driver and scenario in (None, r["scenario"])]


def rate(runs: list[tuple[int, int]]) -> str:
    k, n = sum(x for x, _ in runs), sum(y for _, y in runs)
    lo, hi = wilson_interval(k, n)
    return f"{100 * k / n:5.1f} [{100 * lo:4.1f}, {100 * hi:5.1f}] ({k}/{n})"


def tables(rows: list[dict], il: str, rl: str) -> list[str]:
    towns = list(dict.fromkeys(r["town"] for r in rows))
    lines, pairs = [], []
    for town in towns:
        lines += [f"== Table III, {town}: BO two_lines abs_steer_diff, 100 a seed; successes per "
                  "seed, pooled % not safe [95 %]",
                  f"{'scenario':<11} {il + ' per seed':<24} {il:<28} {rl + ' per seed':<24} {rl}"]
        for sc in SCENARIOS:
            a, b = side(rows, "table3", town, rl, sc), side(rows, "table3", town, il, sc)
            if not a or not b:
                continue
            lines.append(f"{sc:<11} {' '.join(str(k) for k, _ in b):<24} {rate(b):<28} "
                         f"{' '.join(str(k) for k, _ in a):<24} {rate(a)}")
            pairs.append((f"Table III {town} {sc}", compare(a, b)))
    for town in towns:
        lines += [f"== Fig. 4, {town}: the single-line grid (11 x 34), % of its points not safe",
                  f"{'scenario':<11} {il:<28} {rl}"]
        for sc in SCENARIOS:
            a, b = side(rows, "fig4", town, rl, sc), side(rows, "fig4", town, il, sc)
            if a and b:
                lines.append(f"{sc:<11} {rate(b):<28} {rate(a)}")
        a, b = side(rows, "fig4", town, rl), side(rows, "fig4", town, il)
        if a and b:
            pairs.append((f"Fig. 4 {town} (a grid a run)", compare(a, b)))
    if pairs:
        lines.append(f"{rl} - {il}, points [run-level 95 %], Holm over {len(pairs)}: "
                     "attacks succeed more against RL")
        for (name, c), v in zip(pairs, settle([c for _, c in pairs])):
            lines.append(f"  {name:<32} {c.diff:+6.1f} [{c.lo:+6.1f}, {c.hi:+6.1f}]  "
                         f"p(Holm) {v.p:.4f}  {v.verdict}")
    return lines


def point_transfer(runs: Path, rows: list[dict], il: str, rl: str) -> list[str]:
    """Per Fig. 4 grid known for both drivers: of the points that fool one, how many fool
    the other. A driver known only by counts with no success fools none."""
    pts = {d: fig4_data(runs, d) for d in (il, rl)}
    lines = []
    for (town, _, sc), eps in sorted(pts[rl].items()):
        mine = {tuple(p) for p, c in eps if c != "safe"}
        other, logged = pts[il].get((town, il, sc)), side(rows, "fig4", town, il, sc)
        if other is not None:
            theirs = {tuple(p) for p, c in other if c != "safe"}
        elif logged and not any(k for k, _ in logged):
            theirs = set()
        else:
            continue
        lines.append(f"  {town:<13} {sc:<11} {rl} fooled at {len(mine):>3}, {il} at "
                     f"{len(theirs):>3}, both at {len(mine & theirs):>3} of {len(eps)} points")
    head = ["== Fig. 4 point by point: the same grid points on both drivers"]
    return head + lines if lines else []


def transfers(folder: Path, il: str, rl: str) -> list[dict]:
    """findings.transfer_rate's rows from rerun folders: each re-run with its source's
    class."""
    rows = []
    for bag in list_episodes(folder) if folder.is_dir() else []:
        new = read_episode(bag)
        src_path = Path(new.metadata.get("rerun_of", ""))
        if not src_path.is_file():
            continue
        src = read_episode(src_path)
        rows.append({"from": src.metadata.get("driver"), "to": new.metadata.get("driver"),
                     "source": shown(src_path.parents[1]), "town": new.metadata.get("town"),
                     "scenario": new.metadata.get("scenario"),
                     "region": new.metadata.get("region", ""),
                     "source_success": recorded_class(src) != "safe",
                     "success": recorded_class(new) != "safe"})
    return [r for r in rows if {r["from"], r["to"]} == {il, rl}]


TRANSFER_FIELDS = ("from", "to", "source", "town", "scenario", "region", "source_success",
                   "success")


def read_transfers(path: Path, il: str, rl: str) -> list[dict]:
    """transfer.csv as --save wrote it (where the rerun folders are gone)."""
    if not path.is_file():
        return []
    with open(path) as f:
        rows = [{**r, "source_success": r["source_success"] == "True",
                 "success": r["success"] == "True"} for r in csv.DictReader(f)]
    return [r for r in rows if {r["from"], r["to"]} == {il, rl}]


def transfer_lines(tr: list[dict], rows: list[dict], il: str, rl: str) -> list[str]:
    if not tr:
        return []
    fooled = {d: sum(r["k"] for r in rows if r["driver"] == d) for d in (il, rl)}
    row = transfer_rate(tr, (il, rl), fooled)
    return ["== transfer: successful attacks re-run against the other driver (closed loop)",
            f"  {row['ours']}", f"  verdict: {row['verdict']}; covers: {row['covers']}"]


def figure(rows: list[dict], il: str, rl: str, out: Path) -> None:
    """A panel per town: per scenario each driver's Table III rate (95 % Wilson, a dot per
    seed) and its Fig. 4 grid's rate (hatched)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from paper_setting import save as save_figure

    towns = list(dict.fromkeys(r["town"] for r in rows))
    fig, axes = plt.subplots(1, len(towns), figsize=(5.2 * len(towns), 3.6), squeeze=False)
    width, bars = 0.2, [(s, d) for s in ("table3", "fig4") for d in (il, rl)]
    for ax, town in zip(axes[0], towns):
        for j, (section, driver) in enumerate(bars):
            for i, sc in enumerate(SCENARIOS):
                runs = side(rows, section, town, driver, sc)
                if not runs:
                    continue
                k, n = sum(x for x, _ in runs), sum(y for _, y in runs)
                lo, hi = wilson_interval(k, n)
                at, p = i + (j - 1.5) * width, 100 * k / n
                ax.bar(at, p, width, color="C0" if driver == il else "C3",
                       hatch="//" if section == "fig4" else None,
                       alpha=0.5 if section == "fig4" else 1.0,
                       label=f"{driver}, " + ("Table III BO (seeds)" if section == "table3"
                                              else "Fig. 4 single-line grid"))
                ax.errorbar(at, p, [[max(0.0, p - 100 * lo)], [max(0.0, 100 * hi - p)]], color="k",
                            capsize=2, lw=1)
                if section == "table3":
                    for kk, nn in runs:
                        ax.plot(at, 100 * kk / nn, "o", ms=3, color="k", alpha=0.6)
                ax.text(at, min(100 * hi, 100.0) + 1.5, f"{p:.0f}", ha="center", fontsize=7)
        ax.set_xticks(range(len(SCENARIOS)), [s.replace("_", " ") for s in SCENARIOS])
        ax.set_ylim(0, 110)
        ax.set_ylabel("% of attacks not safe")
        ax.set_title(f"{town}: {il} (IL) against {rl} (RL)", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    legend = dict(zip(labels, handles))
    fig.legend(list(legend.values()), list(legend), fontsize=8, loc="lower center", ncol=4)
    fig.suptitle("IL against RL in the paper's setting (AdverseDrive lines, first-80 % window, "
                 "clear noon): bars pooled with 95 % Wilson intervals, dots one BO seed each",
                 fontsize=9)
    fig.tight_layout(rect=(0, 0.08, 1, 0.95))
    save_figure(fig, out)


def save(rows: list[dict], folder: Path, name: str = "campaigns.csv",
         fields=FIELDS) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fields)
        w.writeheader()
        w.writerows({k: r[k] for k in fields} for r in rows)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=REPO / "runs" / "paper_setting")
    ap.add_argument("--counts", type=Path, default=COUNTS / "campaigns.csv",
                    help="per-seed counts of drivers whose campaigns --runs lacks")
    ap.add_argument("--transfers", type=Path, default=None,
                    help="folder of rerun folders (default RUNS/transfer, else transfer.csv "
                         "beside --counts)")
    ap.add_argument("--il", default="cil_carla")
    ap.add_argument("--rl", default="rl_lanes")
    ap.add_argument("--save", type=Path, default=None, help="write campaigns.csv here")
    ap.add_argument("--figure", type=Path, default=None, help="draw the rates here")
    a = ap.parse_args(argv)
    rows = merged(a.runs, a.counts, (a.il, a.rl))
    if not rows:
        print(f"il_vs_rl: no campaigns of {a.il} or {a.rl} under {a.runs} or in {a.counts}",
              file=sys.stderr)
        return 2
    tr = transfers(a.transfers or a.runs / "transfer", a.il, a.rl) or \
        read_transfers(a.counts.with_name("transfer.csv"), a.il, a.rl)
    print("\n".join(tables(rows, a.il, a.rl) + point_transfer(a.runs, rows, a.il, a.rl)
                    + transfer_lines(tr, rows, a.il, a.rl)))
    if a.save:
        print(f"wrote {save(rows, a.save)}")
        if tr:
            print(f"wrote {save(tr, a.save, 'transfer.csv', TRANSFER_FIELDS)}")
    if a.figure:
        figure(rows, a.il, a.rl, a.figure)
        print(f"wrote {a.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
