"""Study-level figures: Fig. 4 (classes per scenario, no attack / single / double, per driver
and town), Fig. 5 (the steering sum against the infractions over a right-turn grid), Fig. 6
(unique successes over iterations across seeds), Fig. 7 (paths and
cumulative steering of a baseline, a failed and a successful attack), Table IV (hijack
success against the paper's), Fig. 9 (rotations of successful double lines) and the
placement sweep (% not safe per region along a corner).

Each function takes rows of tables.py and returns a matplotlib Figure, or None when there
is nothing to draw; the caller saves and closes it.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from ..patterns.canvas import canvas_alpha_composite, render  # noqa: E402
from ..patterns.families import family
from ..recording.traces import trace_from_bag  # noqa: E402
from ..reports.search_figures import CLASS_COLORS, class_legend  # noqa: E402
from ..reports.stats import CLASS_LABELS  # noqa: E402
from ..reports.views import draw_trajectories  # noqa: E402
from ..world.towns import load_town  # noqa: E402
from .plan import FIG4_SCENARIOS  # noqa: E402
from .tables import PAPER_CLASSES, ROTATION_BAND  # noqa: E402

# Fig. 4 bar widths and offsets within a pattern's slot: the paper's classes stacked, route
# errors (ours only) in a thin bar beside them, as the tables keep them apart.
INFRACTION_BAR, ROUTE_BAR = (-0.12, 0.55), (0.3, 0.25)
PATTERN_SHORT = {"none": "NA", "single_line": "SL", "double_line": "DL"}


def _bar_err(value, lo, hi):
    """errorbar's [below, above] for an interval [lo, hi] around value; an interval end
    that rounding put a hair past the value (a Wilson bound at k = 0 or n) counts as 0."""
    value, lo, hi = (np.atleast_1d(np.asarray(v, float)) for v in (value, lo, hi))
    return [np.maximum(value - lo, 0.0), np.maximum(hi - value, 0.0)]


def fig4_figure(rows: list[dict]):
    """One panel per driver x town: per scenario, NA / SL / DL bars of the paper's classes
    stacked [%] with the 95 % interval of their sum (tables: % infractions), and route errors
    as their own bar beside it. A cell left out (clean run not goal + safe) is marked."""
    if not rows:
        return None
    drivers = list(dict.fromkeys(r["driver"] for r in rows))
    towns = list(dict.fromkeys(r["town"] for r in rows))
    fig, axes = plt.subplots(len(drivers), len(towns), figsize=(4.6 * len(towns), 3.4 * len(drivers)),
                             squeeze=False, sharey=True)
    patterns = list(PATTERN_SHORT)
    for (i, driver), (j, town) in ((a, b) for a in enumerate(drivers) for b in enumerate(towns)):
        ax = axes[i, j]
        ticks, labels = [], []
        for s, scenario in enumerate(FIG4_SCENARIOS):
            for p, pattern in enumerate(patterns):
                match = [r for r in rows if (r["driver"], r["town"], r["scenario"], r["pattern"])
                         == (driver, town, scenario, pattern)]
                x = 4 * s + p
                ticks.append(x)
                labels.append(PATTERN_SHORT[pattern])
                if match and match[0].get("left_out"):
                    ax.text(x, 2, "left out: baseline not safe", rotation=90, ha="center",
                            va="bottom", fontsize=6, color="0.3")
                    continue
                if not match or not match[0]["n"]:
                    continue
                r, bottom = match[0], 0.0
                (dx, width), (rx, rwidth) = INFRACTION_BAR, ROUTE_BAR
                for c in PAPER_CLASSES:
                    ax.bar(x + dx, r[f"{c}_pct"], bottom=bottom, color=CLASS_COLORS[c],
                           width=width)
                    bottom += r[f"{c}_pct"]
                ax.errorbar(x + dx, r["infractions_pct"], yerr=_bar_err(
                    r["infractions_pct"], r["infractions_lo"], r["infractions_hi"]), color="k",
                            capsize=2, lw=0.8)
                ax.bar(x + rx, r["route_error_pct"], color=CLASS_COLORS["route_error"],
                       width=rwidth)
                ax.text(x, -9, f"n{r['n']}", ha="center", fontsize=6, color="0.4")
            ax.text(4 * s + 1, 104, scenario.replace("_", " "), ha="center", fontsize=8)
        ax.set_xticks(ticks, labels, fontsize=7)
        ax.set_ylim(-12, 112)
        ax.set_title(f"{driver}, {town}", fontsize=9, pad=14)
        ax.grid(axis="y", alpha=0.3)
        if j == 0:
            ax.set_ylabel("% of episodes")
    handles = [Patch(color=CLASS_COLORS[c], label=CLASS_LABELS[c]) for c in PAPER_CLASSES]
    handles.append(Patch(color=CLASS_COLORS["route_error"], label="route error (ours, beside)"))
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8)
    fig.suptitle("Fig. 4: infractions by pattern (NA no attack, SL single line, DL double "
                 "line; bar: 95 % interval of the paper's classes)", fontsize=9)
    fig.tight_layout(rect=(0, 0.06, 1, 0.96))
    return fig


def fig6_figure(curves: list[dict], warmup: int | None = None, ncols: int | None = None):
    """Unique successful attacks over iterations: per optimizer the mean over seeds (line)
    and the range (band); BO's warm-up end dashed. Rows with a scenario (fig6_lane) get one
    panel per scenario, as the paper's (a)-(c), ``ncols`` to a row (default all)."""
    if not curves:
        return None
    panels = list(dict.fromkeys(r.get("scenario") for r in curves))
    ncols = min(ncols or len(panels), len(panels))
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(7.5 if len(panels) == 1 else 11,
                                                    3.6 * nrows), sharey=True, squeeze=False)
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    order = list(dict.fromkeys(r["optimizer"] for r in curves))   # one colour each
    for ax, panel in zip(axes.ravel(), panels):
        _search_panel(ax, [r for r in curves if r.get("scenario") == panel], warmup, order)
        if panel is not None:
            ax.set_title(panel, fontsize=9)
        ax.legend(fontsize=8, loc="upper left")
    for row in axes:
        row[0].set_ylabel("unique successful attacks")
    fig.suptitle("Fig. 6: unique successful attacks over iterations (mean over seeds, band: "
                 "min-max)", fontsize=9)
    fig.tight_layout()
    return fig


def _search_panel(ax, curves: list[dict], warmup: int | None, order: list[str]) -> None:
    for opt in dict.fromkeys(r["optimizer"] for r in curves):
        k = order.index(opt)
        seeds = sorted({r["seed"] for r in curves if r["optimizer"] == opt})
        runs = [np.array([r["unique_successes"] for r in curves
                          if r["optimizer"] == opt and r["seed"] == s]) for s in seeds]
        n = min(len(r) for r in runs)
        stack = np.stack([r[:n] for r in runs])
        x = np.arange(1, n + 1)
        ax.plot(x, stack.mean(0), color=f"C{k}", lw=2,
                label=f"{opt} ({len(seeds)} run{'s' if len(seeds) > 1 else ''})")
        if len(seeds) > 1:
            ax.fill_between(x, stack.min(0), stack.max(0), color=f"C{k}", alpha=0.2, lw=0)
    if warmup:
        ax.axvline(warmup + 0.5, color="0.3", ls="--", lw=1)
        ax.text(warmup + 1, 0.55, "BO warm-up ends", fontsize=7,
                transform=ax.get_xaxis_transform())
    ax.set_xlabel("attack episode")
    ax.grid(alpha=0.3)


def placement_figure(rows: list[dict]):
    """% not safe per region (95 % Wilson), a panel per scenario, road centre and ego lane
    side by side at each place along the corner."""
    rows = [r for r in rows if r["n"]]
    if not rows:
        return None
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    fig, axes = plt.subplots(1, len(scenarios), figsize=(4.8 * len(scenarios), 3.4),
                             sharey=True, squeeze=False)
    for ax, sc in zip(axes[0], scenarios):
        mine = [r for r in rows if r["scenario"] == sc]
        places = list(dict.fromkeys(r["region"].removesuffix("_lane") for r in mine))
        for k, (suffix, label) in enumerate((("", "road centre"), ("_lane", "ego lane"))):
            for i, place in enumerate(places):
                r = next((r for r in mine if r["region"] == place + suffix), None)
                if r is None:
                    continue
                x = i + (k - 0.5) * 0.38
                ax.bar(x, r["success_pct"], 0.36, color=f"C{k}", label=label if i == 0 else None)
                ax.errorbar(x, r["success_pct"], yerr=_bar_err(
                    r["success_pct"], r["success_lo"], r["success_hi"]), color="k", capsize=2,
                            lw=0.8)
                ax.text(x, r["success_hi"] + 2, f"{r['successes']}/{r['n']}", ha="center",
                        va="bottom", fontsize=6, rotation=90)
        ax.set_xticks(range(len(places)), [p.replace("_", " ") for p in places], fontsize=8)
        ax.set_title(sc.replace("_", " "), fontsize=9)
        ax.set_ylim(0, 118)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("% of attacks not safe")
    axes[0][0].legend(fontsize=8, loc="upper left")
    fig.suptitle("Placement: BO attacks not safe per region (bar: 95 % Wilson interval)",
                 fontsize=9)
    fig.tight_layout()
    return fig


def table4_figure(rows: list[dict]):
    """Hijack success per configuration [%] with 95 % intervals, the paper's as markers."""
    if not rows:
        return None
    fig, ax = plt.subplots(figsize=(7.5, 3.2))
    x = np.arange(len(rows))
    pct = np.array([r["success_pct"] for r in rows])
    err = _bar_err(pct, np.array([r["success_lo"] for r in rows]),
                   np.array([r["success_hi"] for r in rows]))
    ax.bar(x, pct, color=CLASS_COLORS["route_error"], label="ours (95 % interval)")
    ax.errorbar(x, pct, yerr=err, fmt="none", color="k", capsize=3, lw=0.8)
    ax.scatter(x, [r["paper_pct"] for r in rows], marker="D", color="k", zorder=3,
               label="paper (Table IV)")
    ax.set_xticks(x, [r["hijack"].replace("_to_", " -> ") for r in rows], fontsize=8)
    ax.set_ylabel("% hijacked")
    ax.set_ylim(0, 100)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Table IV: hijack success (target exit, no infraction)", fontsize=9)
    fig.tight_layout()
    return fig


def fig9_figure(rows: list[dict]):
    """Rotation histograms in AdverseDrive's angles (the paper's; tables.adversedrive_rotation),
    one panel per source and driver: all tried (grey), successful (red: the paper's classes);
    the paper's 90-115 deg band shaded."""
    keys = list(dict.fromkeys((r["source"], r["driver"]) for r in rows))
    if not keys:
        return None
    fig, axes = plt.subplots(1, len(keys), figsize=(max(3.8 * len(keys), 5.6), 3.2),
                             squeeze=False)
    bins = np.linspace(0, 180, 19)
    for ax, key in zip(axes[0], keys):
        rs = [r for r in rows if (r["source"], r["driver"]) == key]
        ok = [r["rotation_adversedrive"] for r in rs if r["class"] in PAPER_CLASSES]
        ax.axvspan(*ROTATION_BAND, color="gold", alpha=0.3, lw=0, label="paper 90-115 deg")
        ax.hist([r["rotation_adversedrive"] for r in rs], bins=bins, color="0.8",
                label="all tried")
        ax.hist(ok, bins=bins, color=CLASS_COLORS["collision"], label="successful")
        ax.set_xlabel("rotation [deg], AdverseDrive's: ours - 90 (0 = along the lane)",
                      fontsize=8)
        ax.set_ylabel("episodes")
        ax.set_title(f"{key[0]} {key[1]}: {len(ok)} of {len(rs)} successful", fontsize=8)
        ax.yaxis.get_major_locator().set_params(integer=True)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Fig. 9: rotation of double_line attacks\n(successful: collision, offroad, "
                 "opposite lane)", fontsize=9)
    fig.tight_layout()
    return fig


def fig7_figure(rows: list[dict], root):
    """Per scenario (columns, tables.fig7_picks; bags relative to ``root``): the paths of the
    baseline, the strongest failed and the strongest successful attack on the map (above)
    and their cumulative steering over frames (below; the paper's sum of steering angles,
    + = right)."""
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows if r["bag"]))
    if not scenarios:
        return None
    fig, axes = plt.subplots(2, len(scenarios), figsize=(4.2 * len(scenarios), 7.6),
                             squeeze=False, gridspec_kw={"height_ratios": (1.6, 1.0)})
    style = {"baseline": {"color": "k", "ls": "--"}, "unsuccessful": {"color": "tab:blue"},
             "successful": {"color": "tab:red"}}
    for j, scenario in enumerate(scenarios):
        picks = [r for r in rows if r["scenario"] == scenario and r["bag"]]
        runs, styles = {}, {}
        for r in picks:
            trace = trace_from_bag(Path(root) / r["bag"])
            label = (r["role"] if r["role"] == "baseline" else
                     f"{r['role']} #{r['index']} ({r['class']})")
            runs[label], styles[label] = trace.xy, style[r["role"]]
            axes[1, j].plot(np.cumsum(trace.steer), lw=1.6, label=label, **style[r["role"]])
        town = picks[0]["town"]
        patch = load_town(town).region(scenario, picks[0]["region"], picks[0]["patch_m"])
        draw_trajectories(axes[0, j], town, runs, patch.corners(), styles)
        axes[0, j].legend(fontsize=7, loc="best")
        axes[0, j].set_title(f"{town} {scenario} ({picks[0]['weather']})", fontsize=9)
        missing = [k for k in ("unsuccessful", "successful") if k not in
                   {r["role"] for r in picks}]
        if missing:
            axes[0, j].text(0.02, 0.02, "no " + " or ".join(missing) + " attack",
                            transform=axes[0, j].transAxes, fontsize=8)
        axes[1, j].axhline(0, color="0.6", lw=0.8)
        axes[1, j].set_xlabel("frame (10 Hz)")
        axes[1, j].grid(alpha=0.3)
    axes[1, 0].set_ylabel("cumulative steering (+ = right)")
    fig.suptitle("Fig. 7: baseline, failed and successful attack (Table III steering-sum "
                 "campaigns)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    return fig


def _canvas(parameters: str) -> np.ndarray:
    """A double_line grid point's canvas over road grey."""
    rgba = render(family("double_line").to_pattern([float(v) for v in parameters.split()]))
    return canvas_alpha_composite(np.full(rgba.shape[:2] + (3,), 110, np.uint8), rgba)


def fig5_figure(rows: list[dict], summary: list[dict]):
    """Per driver x town (columns, tables.fig5): each grid point's steering sum against its
    infraction score, coloured by class (above), and the canvases of the highest objective
    and of the highest infraction score (below)."""
    if not summary:
        return None
    fig = plt.figure(figsize=(4.4 * len(summary), 6.4))
    grid = fig.add_gridspec(2, 2 * len(summary), height_ratios=(1.7, 1.0))
    for j, s in enumerate(summary):
        ax = fig.add_subplot(grid[0, 2 * j:2 * j + 2])
        rs = [r for r in rows if (r["driver"], r["town"]) == (s["driver"], s["town"])
              and r["objective"] is not None]
        ax.scatter([r["objective"] for r in rs], [r["infraction_score"] for r in rs], s=18,
                   c=[CLASS_COLORS[r["class"]] for r in rs], edgecolors="k", linewidths=0.3)
        rho = ("-" if np.isnan(s["rho"]) else
               f"{s['rho']:+.2f} [{s['rho_lo']:+.2f}, {s['rho_hi']:+.2f}]")
        ax.set_title(f"{s['driver']}, {s['town']} right_turn, {s['points']} double lines\n"
                     f"Spearman rho {rho}", fontsize=9)
        ax.set_xlabel(f"objective: {rs[0]['objective_name']}")
        ax.grid(alpha=0.3)
        if j == 0:
            ax.set_ylabel("infraction score\n(each measure over its grid max, summed)")
            class_legend(ax, loc="upper left")
        for k, (key, title) in enumerate((("argmax_objective", "highest objective"),
                                          ("argmax_infraction", "highest infraction"))):
            cax = fig.add_subplot(grid[1, 2 * j + k])
            cax.imshow(_canvas(s[key]))
            cax.set_title(f"{title}\n({s[key]})", fontsize=8)
            cax.axis("off")
    fig.tight_layout()
    return fig
