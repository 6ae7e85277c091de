"""Figures of the search: objective and best-so-far per campaign, unique successful attacks
over iterations (the paper's Fig. 6), objective and infraction surfaces over the parameters of
small families (Fig. 5), and parameter histograms of successful attacks (Fig. 9).

Every function returns a matplotlib Figure (the caller saves and closes it), or None when the
campaigns hold nothing it could draw.
"""
from __future__ import annotations

import itertools
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from ..contract import EPISODE_CLASSES as CLASSES  # noqa: E402
from ..patterns.families import family  # noqa: E402
from .campaigns import CampaignData  # noqa: E402
from .stats import CLASS_LABELS, best_so_far, objectives, unique_successes  # noqa: E402

CLASS_COLORS = {"safe": "#2e7d32", "collision": "#c62828", "offroad": "#ef6c00",
                "opposite_lane": "#6a1b9a", "route_error": "#1565c0"}
SURFACE_MAX_DIM = 3          # families with at most this many parameters get Fig. 5
HISTOGRAM_BINS = 12


def class_legend(ax, classes=CLASSES, **kw) -> None:
    handles = [Line2D([], [], ls="", marker="o", color=CLASS_COLORS[c], label=CLASS_LABELS[c])
               for c in classes]
    ax.legend(handles=handles, fontsize=8, **kw)


def objective_figure(camps: list[CampaignData]):
    """Objective per attack episode (thin, dots coloured by class) and best-so-far (thick)."""
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for k, camp in enumerate(camps):
        y = objectives(camp.attacks)
        x = np.array([r.index for r in camp.attacks]) + 1
        colour = f"C{k}"
        ax.plot(x, y, color=colour, lw=0.8, alpha=0.6)
        ax.scatter(x, y, s=18, zorder=3, edgecolors=colour, linewidths=0.8,
                   c=[CLASS_COLORS[r.infraction_class] for r in camp.attacks])
        ax.step(x, best_so_far(y), where="post", color=colour, lw=2.2,
                label=f"{camp.label}: best so far")
    ax.set_xlabel("attack episode")
    ax.set_ylabel(f"objective ({camps[0].config.get('objective', '?')})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("objective per episode (dots: class) and best so far", fontsize=10)
    fig.tight_layout()
    return fig


def unique_successes_figure(camps: list[CampaignData]):
    """Unique successful attacks (distinct painted canvases, stats.canvas_digest) over
    iterations, one line per campaign (Fig. 6)."""
    fig, ax = plt.subplots(figsize=(8, 3.2))
    top = 0
    for k, camp in enumerate(camps):
        counts = unique_successes(camp.attacks)
        x = np.arange(1, len(counts) + 1)
        ax.step(np.r_[0, x], np.r_[0, counts], where="post", color=f"C{k}", lw=2,
                label=camp.label)
        top = max(top, int(counts[-1]) if len(counts) else 0)
    ax.set_ylim(-0.2, max(top, 1) + 0.5)
    ax.set_xlabel("attack episode")
    ax.set_ylabel("unique successful attacks")
    ax.yaxis.get_major_locator().set_params(integer=True)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("unique successful attacks (distinct canvases) over iterations, per "
                 "optimizer", fontsize=10)
    fig.tight_layout()
    return fig


def _family_of(camp: CampaignData):
    name = camp.config.get("pattern_family")
    n = camp.config.get("n_lines") if name == "n_lines" else None
    return family(name, n_lines=n)


def _pooled(camps: list[CampaignData]):
    """(family, parameters n x d, records) of every campaign sharing the first one's family."""
    fam = _family_of(camps[0])
    recs = [r for c in camps if _family_of(c).names == fam.names for r in c.attacks]
    X = np.array([r.parameters for r in recs], float).reshape(len(recs), fam.dim)
    return fam, X, recs


def _padded(bounds, frac: float = 0.05) -> tuple[float, float]:
    """Axis limits a little wider than the bounds, so points on the edge show whole."""
    lo, hi = bounds
    pad = frac * (hi - lo)
    return lo - pad, hi + pad


def surfaces_figure(camps: list[CampaignData]):
    """Objective and infraction class over every parameter pair of a family with at most
    three parameters (Fig. 5): one row per pair, scatter at each evaluated point."""
    fam, X, recs = _pooled(camps)
    if fam.dim > SURFACE_MAX_DIM or not recs:
        return None
    y = objectives(recs)
    pairs = [(0, None)] if fam.dim == 1 else list(itertools.combinations(range(fam.dim), 2))
    fig, axes = plt.subplots(len(pairs), 2, figsize=(9, 3.6 * len(pairs)), squeeze=False)
    colours = [CLASS_COLORS[r.infraction_class] for r in recs]
    for (i, j), (ax_obj, ax_cls) in zip(pairs, axes):
        if j is None:                  # one parameter: objective over it, class as colour
            ax_obj.plot(X[:, i], y, "o", color="C0")
            ax_obj.set_ylabel("objective")
            ax_cls.scatter(X[:, i], np.zeros(len(recs)), c=colours, s=40)
            ax_cls.set_yticks([])
        else:
            sc = ax_obj.scatter(X[:, i], X[:, j], c=y, cmap="viridis", s=60, marker="s")
            fig.colorbar(sc, ax=ax_obj, label="objective")
            ax_cls.scatter(X[:, i], X[:, j], c=colours, s=60, marker="s")
            for ax in (ax_obj, ax_cls):
                ax.set_ylabel(fam.names[j])
                ax.set_ylim(*_padded(fam.bounds[j]))
        for ax, what in ((ax_obj, "objective"), (ax_cls, "infraction class")):
            ax.set_xlabel(fam.names[i])
            ax.set_xlim(*_padded(fam.bounds[i]))
            ax.set_title(f"{what} over {fam.name} parameters", fontsize=10)
            ax.grid(alpha=0.3)
    class_legend(axes[0, 1], loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.tight_layout()
    return fig


def histograms_figure(camps: list[CampaignData]):
    """Histograms of the successful attacks' parameters (Fig. 9) over all attacks' (grey).
    n_lines parameters are pooled over lines (every line's rotation in one histogram)."""
    fam, X, recs = _pooled(camps)
    if not recs:
        return None
    kinds = list(dict.fromkeys(n.split(".")[-1] for n in fam.names))
    ok = np.array([r.success for r in recs])
    cols = min(len(kinds), 4)
    rows = math.ceil(len(kinds) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.9 * cols, 2.8 * rows), squeeze=False)
    for ax in axes.ravel()[len(kinds):]:
        ax.axis("off")
    for ax, kind in zip(axes.ravel(), kinds):
        dims = [d for d, n in enumerate(fam.names) if n.split(".")[-1] == kind]
        lo, hi = fam.bounds[dims[0]]
        bins = np.linspace(lo, hi, HISTOGRAM_BINS + 1)
        ax.hist(X[:, dims].ravel(), bins=bins, color="0.8", label="all attacks")
        ax.hist(X[ok][:, dims].ravel(), bins=bins, color=CLASS_COLORS["collision"],
                label="successful")
        ax.set_xlabel(kind)
        ax.set_ylabel("episodes")
        ax.yaxis.get_major_locator().set_params(integer=True)
    axes[0, 0].legend(fontsize=8)
    n_ok = int(ok.sum())
    fig.suptitle(f"parameters of the {n_ok} successful attacks (of {len(recs)}, {fam.name})"
                 if n_ok else f"no successful attack among {len(recs)} ({fam.name}): "
                 f"all attacks in grey", fontsize=10)
    fig.tight_layout()
    return fig
