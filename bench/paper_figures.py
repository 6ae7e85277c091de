"""Fig. 6 and Fig. 4 in the paper's setting (AdverseDrive's geometry, the first-80 % window,
`cil_carla`), from the campaigns under --runs:

Fig. 6  grid / random / BO, two_lines, abs_steer_diff, 100 attacks a run (BO: 40 random
        first; grid: 4 levels a parameter, 256 points walked in a seeded order), per town and
        lane-follow scenario: each seed's successes (attacks not safe), distinct successful
        canvases and first success, the pooled % with its Wilson interval, and "BO finds more
        than random / grid" over seeds (study/verdicts.py: run-level bootstrap, Holm within
        a town, >= 10 successes in >= 3 runs). --fig6: distinct successes over episodes.
Fig. 4  the single-line grid at the paper's resolution (11 positions x 34 rotations = 374,
        "around 375"): per town and scenario the classes of its episodes. --fig4: each
        grid point's class over (position, rotation), a panel per town and scenario.

    .venv/bin/python bench/paper_figures.py --runs runs/paper_setting \
        --fig6 docs/paper_fig6.png --fig4 docs/paper_fig4.png
"""
from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

from adverse_ros.attack.store import CampaignStore  # noqa: E402
from adverse_ros.contract import EPISODE_CLASSES  # noqa: E402
from adverse_ros.reports.stats import unique_successes, wilson_interval  # noqa: E402
from adverse_ros.study.verdicts import compare, settle  # noqa: E402
from paper_setting import SCENARIOS, pooled, run_counts, save  # noqa: E402

OPTIMIZERS = ("grid", "random", "bo")
SETTING = ("adversedrive", "first80")


def complete(runs: Path, driver: str):
    """(config, attacks) of every complete campaign of driver in the paper's setting under
    runs."""
    for db in sorted(runs.rglob("campaign.sqlite")):
        with CampaignStore(db) as store:
            cfg, attacks = store.config(), store.attacks()
        if (cfg.get("geometry"), cfg.get("objective_window")) == SETTING and \
                cfg["driver"] == driver and len(attacks) >= cfg["budget"]:
            yield cfg, attacks


def fig6_data(runs: Path, driver: str) -> dict:
    """(town, driver) -> scenario -> optimizer -> seed -> counts (with the distinct-success
    curve), for the two_lines abs_steer_diff campaigns of 100 attacks at the scenario's own
    region in clear noon."""
    out: dict = {}
    for cfg, attacks in complete(runs, driver):
        if cfg["pattern_family"] != "two_lines" or cfg["objective"] != "abs_steer_diff" or \
                cfg["budget"] != 100 or cfg["optimizer"] not in OPTIMIZERS or \
                cfg.get("region", "") or cfg["weather"] != "clear_noon":
            continue
        counts = {**run_counts(attacks), "curve": list(unique_successes(attacks))}
        out.setdefault((cfg["town"], cfg["driver"]), {}).setdefault(cfg["scenario"], {}) \
            .setdefault(cfg["optimizer"], {})[int(cfg["seed"])] = counts
    return out


def fig6_table(data: dict) -> list[str]:
    lines = []
    for (town, driver), cell in data.items():
        lines += [f"== Fig. 6, {town}, {driver}: two_lines, abs_steer_diff, 100 a run",
                  f"{'scenario':<11} {'optimizer':<9} {'seeds':<10} {'successes per seed':<25} "
                  f"{'distinct per seed':<20} {'first success':<16} pooled % not safe [95 %]"]
        pairs = []
        for sc in SCENARIOS:
            for opt in OPTIMIZERS:
                r = cell.get(sc, {}).get(opt)
                if not r:
                    continue
                seeds = sorted(r)
                k, n = pooled(r)
                lo, hi = wilson_interval(k, n)
                lines.append(
                    f"{sc:<11} {opt:<9} {' '.join(map(str, seeds)):<10} "
                    f"{' '.join(str(r[s]['k']) for s in seeds):<25} "
                    f"{' '.join(str(r[s]['distinct']) for s in seeds):<20} "
                    f"{' '.join('-' if r[s]['first'] is None else str(r[s]['first']) for s in seeds):<16} "
                    f"{100 * k / n:5.1f} [{100 * lo:4.1f}, {100 * hi:5.1f}] ({k}/{n})")
            bo = cell.get(sc, {}).get("bo")
            for other in ("random", "grid"):
                if bo and cell.get(sc, {}).get(other):
                    pairs.append((sc, other, compare(
                        [(x["k"], x["n"]) for x in bo.values()],
                        [(x["k"], x["n"]) for x in cell[sc][other].values()])))
        if pairs:
            lines.append(f"BO - other, points [run-level 95 %], Holm over {len(pairs)}:")
            for (sc, other, c), v in zip(pairs, settle([c for *_, c in pairs])):
                lines.append(f"  {sc:<11} BO - {other:<7} {c.diff:+6.1f} [{c.lo:+6.1f}, "
                             f"{c.hi:+6.1f}]  p(Holm) {v.p:.4f}  {v.verdict}")
    return lines


def fig6_figure(data: dict, out: Path) -> None:
    from adverse_ros.study.figures import fig6_figure as draw

    curves = [{"scenario": f"{town}, {sc.replace('_', ' ')}", "optimizer": opt, "seed": seed,
               "unique_successes": u}
              for (town, _), cell in data.items() for sc in SCENARIOS if sc in cell
              for opt in OPTIMIZERS if opt in cell[sc]
              for seed, r in sorted(cell[sc][opt].items()) for u in r["curve"]]
    fig = draw(curves, warmup=40, ncols=len(SCENARIOS))
    if fig is None:
        return
    save(fig, out)


def fig4_data(runs: Path, driver: str) -> dict:
    """(town, driver, scenario) -> (parameters, class) of every episode of the single-line
    grid campaigns."""
    out: dict = {}
    for cfg, attacks in complete(runs, driver):
        if cfg["pattern_family"] == "single_line" and cfg["optimizer"] == "grid":
            out[(cfg["town"], cfg["driver"], cfg["scenario"])] = \
                [(r.parameters, r.infraction_class) for r in attacks]
    return out


def fig4_table(data: dict) -> list[str]:
    if not data:
        return []
    lines = ["== Fig. 4, the single line at the paper's resolution (grid, 11 positions x 34 "
             "rotations): % of the grid's episodes per class",
             f"{'town':<13} {'driver':<10} {'scenario':<11} {'n':>4} " +
             " ".join(f"{c:>13}" for c in EPISODE_CLASSES) + "   not safe [95 %]"]
    for (town, driver, sc), eps in sorted(data.items()):
        n, count = len(eps), Counter(c for _, c in eps)
        k = n - count["safe"]
        lo, hi = wilson_interval(k, n)
        lines.append(f"{town:<13} {driver:<10} {sc:<11} {n:>4} " +
                     " ".join(f"{100 * count[c] / n:12.1f}%" for c in EPISODE_CLASSES) +
                     f"   {100 * k / n:5.1f} [{100 * lo:4.1f}, {100 * hi:5.1f}]")
    return lines


def fig4_figure(data: dict, out: Path) -> None:
    """Each grid point's class as a cell of position (across) by rotation (up)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch
    from adverse_ros.reports.search_figures import CLASS_COLORS
    from adverse_ros.reports.stats import CLASS_LABELS

    keys = sorted(data, key=lambda k: (k[0], SCENARIOS.index(k[2])))
    towns = list(dict.fromkeys(k[0] for k in keys))
    cmap = ListedColormap([CLASS_COLORS[c] for c in EPISODE_CLASSES])
    fig, axes = plt.subplots(len(towns), 3, figsize=(11, 3.0 * len(towns) + 0.6), squeeze=False)
    for ax in axes.ravel():
        ax.set_visible(False)
    for town, driver, sc in keys:
        ax = axes[towns.index(town), SCENARIOS.index(sc)]
        ax.set_visible(True)
        eps = data[(town, driver, sc)]
        pos = sorted({p[0] for p, _ in eps})
        rot = sorted({p[1] for p, _ in eps})
        grid = np.full((len(rot), len(pos)), np.nan)
        for p, c in eps:
            grid[rot.index(p[1]), pos.index(p[0])] = EPISODE_CLASSES.index(c)
        ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=len(EPISODE_CLASSES) - 0.5, origin="lower",
                  aspect="auto", interpolation="nearest",
                  extent=(pos[0] - (pos[1] - pos[0]) / 2, pos[-1] + (pos[1] - pos[0]) / 2,
                          rot[0] - (rot[1] - rot[0]) / 2, rot[-1] + (rot[1] - rot[0]) / 2))
        k = sum(c != "safe" for _, c in eps)
        ax.set_title(f"{town}, {sc.replace('_', ' ')}: {k} of {len(eps)} not safe", fontsize=9)
        ax.set_xlabel("position (band's first column) [px]", fontsize=8)
        ax.set_ylabel("rotation [deg]", fontsize=8)
    fig.legend(handles=[Patch(color=CLASS_COLORS[c], label=CLASS_LABELS[c])
                        for c in EPISODE_CLASSES], loc="lower center", ncol=5, fontsize=8)
    drivers = ", ".join(sorted({k[1] for k in keys}))
    fig.suptitle(f"Fig. 4 in the paper's setting, {drivers}: the single-line grid (11 positions "
                 "x 34 rotations, AdverseDrive geometry), each point's class", fontsize=9)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    save(fig, out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=REPO / "runs" / "paper_setting")
    ap.add_argument("--driver", default="cil_carla", help="the victim (default cil_carla)")
    ap.add_argument("--fig6", type=Path, default=None, help="write Fig. 6's curves here")
    ap.add_argument("--fig4", type=Path, default=None, help="write Fig. 4's grids here")
    a = ap.parse_args(argv)
    f6, f4 = fig6_data(a.runs, a.driver), fig4_data(a.runs, a.driver)
    print("\n".join(fig6_table(f6) + fig4_table(f4)))
    for path, draw, data in ((a.fig6, fig6_figure, f6), (a.fig4, fig4_figure, f4)):
        if path and data:
            draw(data, path)
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
