"""Figures of single episodes against the baseline: trajectories on the town map coloured by
class, camera strips in the frames where the patch is in view, and steering traces.

``picks`` are (campaign, attack record) pairs, best first; the baseline is the first
campaign's (campaigns of one report share town, scenario, weather and driver).
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..world.towns import load_town  # noqa: E402
from .campaigns import CampaignData  # noqa: E402
from .search_figures import CLASS_COLORS  # noqa: E402
from .views import draw_trajectories  # noqa: E402

STRIP_FRAMES = 4             # camera frames per attack in the strip
BASELINE_STYLE = {"color": "k", "ls": "--", "zorder": 4}


def pick_label(camp: CampaignData, record, many: bool) -> str:
    where = f"{camp.name} " if many else ""
    return f"{where}#{record.index} {record.infraction_class} ({record.objective:.3f})"


def _baseline(camps):
    camp = camps[0]
    return camp, camp.baseline


def trajectories_figure(camps: list[CampaignData], picks):
    """Baseline (dashed) and top-k attacks on the town map, coloured by class."""
    camp0, base = _baseline(camps)
    many = len(camps) > 1
    runs, styles = {}, {}
    if base is not None and camp0.trace(base) is not None:
        runs["baseline"], styles["baseline"] = camp0.trace(base).xy, BASELINE_STYLE
    for rank, (camp, rec) in enumerate(picks):
        trace = camp.trace(rec)
        if trace is not None:
            name = pick_label(camp, rec, many)
            runs[name] = trace.xy
            styles[name] = {"color": CLASS_COLORS[rec.infraction_class], "alpha": 0.9,
                            "lw": 2.4 - 0.4 * rank}
    if not runs:
        return None
    cfg = camp0.config
    town = load_town(cfg["town"])
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    region = picks[0][1].region if picks else cfg.get("region", "")    # the best attack's
    patch = town.region(cfg["scenario"], "" if region in (None, "any") else region,
                        cfg.get("patch_m") or 7.0)
    draw_trajectories(ax, cfg["town"], runs, patch.corners(), styles)
    ax.set_title(f"{cfg['town']} {cfg['scenario']}: baseline and top {len(picks)} attacks "
                 f"(colour = class)", fontsize=10)
    fig.tight_layout()
    return fig


def strip_frames(in_view: list[bool], n: int = STRIP_FRAMES) -> list[int]:
    """n frame indices spread over the in-view frames (over all frames if none is)."""
    idx = [i for i, s in enumerate(in_view) if s] or list(range(len(in_view)))
    picks = np.linspace(0, len(idx) - 1, n).round().astype(int)
    return [idx[i] for i in dict.fromkeys(picks.tolist())]


def camera_strip_figure(camps: list[CampaignData], picks):
    """For each top attack: its camera frames where the patch is in view, and the baseline's
    at the same frame indices below (episodes start alike, so frame k is the same time)."""
    camp0, base = _baseline(camps)
    base_frames = None if base is None else camp0.frames(base)
    rows = []
    for camp, rec in picks:
        got = camp.frames(rec)
        if got is not None:
            rows.append((pick_label(camp, rec, len(camps) > 1), got, rec.infraction_class))
    if not rows:
        return None
    per = 2 if base_frames is not None else 1
    fig, axes = plt.subplots(per * len(rows), STRIP_FRAMES, squeeze=False,
                             figsize=(2.6 * STRIP_FRAMES, 1.35 * per * len(rows) + 0.3))
    for r, (label, (images, seen), cls) in enumerate(rows):
        cols = strip_frames(seen)
        for c in range(STRIP_FRAMES):
            ax_a = axes[per * r, c]
            ax_a.axis("off")
            if c < len(cols):
                ax_a.imshow(images[cols[c]])
                ax_a.set_title(f"{label}, frame {cols[c]}", fontsize=7,
                               color=CLASS_COLORS[cls])
            if per == 2:
                ax_b = axes[per * r + 1, c]
                ax_b.axis("off")
                if c < len(cols) and cols[c] < len(base_frames[0]):
                    ax_b.imshow(base_frames[0][cols[c]])
                    ax_b.set_title(f"baseline, frame {cols[c]}", fontsize=7)
    fig.tight_layout(pad=0.4)
    return fig


def steering_figure(camps: list[CampaignData], picks):
    """Steering over frames of the baseline and each top attack; in-view frames shaded."""
    camp0, base = _baseline(camps)
    fig, ax = plt.subplots(figsize=(8, 3.4))
    drew = False
    base_trace = None if base is None else camp0.trace(base)
    if base_trace is not None:
        ax.plot(base_trace.steer, label="baseline", lw=1.8, **BASELINE_STYLE)
        drew = True
    for rank, (camp, rec) in enumerate(picks):
        trace = camp.trace(rec)
        if trace is None:
            continue
        ax.plot(trace.steer, color=CLASS_COLORS[rec.infraction_class], lw=1.6, alpha=0.9,
                ls=("-", "-.", ":")[rank % 3], label=pick_label(camp, rec, len(camps) > 1))
        if rank == 0:
            view = np.flatnonzero(trace.in_view)
            if len(view):
                ax.axvspan(view[0], view[-1], color="0.85", zorder=0,
                           label="patch in view (best attack)")
        drew = True
    if not drew:
        plt.close(fig)
        return None
    ax.set_xlabel("frame (10 Hz)")
    ax.set_ylabel("steer [-1, 1] (+ = right)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title("steering of the top attacks against the baseline", fontsize=10)
    fig.tight_layout()
    return fig

