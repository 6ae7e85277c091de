"""Reward curves: episode returns and outcomes against environment steps, the scored
snapshots that decide which policy ships, and runs side by side."""
from __future__ import annotations

import argparse
import json
import sys
import textwrap
from pathlib import Path

import numpy as np

from ...errors import ConfigError


def rolling(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over up to ``window`` values (same length as values)."""
    c = np.cumsum(np.concatenate([[0.0], values]))
    i = np.arange(1, len(values) + 1)
    lo = np.maximum(i - window, 0)
    return (c[i] - c[lo]) / (i - lo)


def plot_rewards(episodes: list[dict], path: Path, snapshots: list[dict] = (),
                 window: int = 30,
                 title: str = "RL driver: PPO from the cloned policy (town_a, 3 weathers)") -> Path:
    """Training returns (dots) with a trailing mean, the trailing fraction of episodes ending
    goal + safe, the trailing mean episode length (shorter = faster on the same routes), and,
    given snapshots (rows of snapshots.jsonl; PPO's first is the cloned policy), their
    deterministic evaluation: mean return with the goal + safe count written at each point."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    steps = np.array([e["timesteps"] for e in episodes], float)
    ret = np.array([e["return"] for e in episodes], float)
    clean = np.array([e["termination"] == "goal" and e["infraction_class"] == "safe"
                      for e in episodes], float)
    goal = np.array([e["termination"] == "goal" for e in episodes], float)
    limit = np.array([e["termination"] == "frame_limit" for e in episodes], float)
    length = np.array([e["length"] for e in episodes], float)
    n = 4 if snapshots else 3
    fig, axes = plt.subplots(n, 1, figsize=(7, 2.7 * n), sharex=True)
    ax1, ax2, ax3 = axes[:3]
    ax1.plot(steps, ret, ".", alpha=0.3, label="episode return (stochastic policy)")
    ax1.plot(steps, rolling(ret, window), "-", label=f"mean of last {window}")
    ax1.set(ylabel="return")
    ax1.set_title(textwrap.fill(title, 72), fontsize=10)
    ax1.legend()
    ax1.grid(alpha=0.3)
    ax2.plot(steps, rolling(goal, window), "-", color="tab:blue", label="goal")
    ax2.plot(steps, rolling(clean, window), "-", color="tab:green", label="goal + safe")
    ax2.plot(steps, rolling(limit, window), "-", color="tab:red", alpha=0.7,
             label="frame limit (the crawl)")
    ax2.set(ylabel=f"share of last {window}", ylim=(-0.02, 1.02))
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    ax3.plot(steps, rolling(length, window), "-", color="tab:purple")
    ax3.set(ylabel=f"frames / episode (last {window})")
    ax3.grid(alpha=0.3)
    if snapshots:
        ax4 = axes[3]
        s_steps = [r["timesteps"] for r in snapshots]
        s_ret = [r["score"]["mean_return"] for r in snapshots]
        if snapshots[0]["label"] == "bc":               # PPO's start, the cloned policy
            ax4.axhline(s_ret[0], color="tab:gray", ls="--", label="cloned policy (snapshot 0)")
        ax4.plot(s_steps, s_ret, "o-", color="tab:red", label="snapshot, deterministic")
        for x, y, r in zip(s_steps, s_ret, snapshots):
            ax4.annotate(f"{r['score']['clean']}/{r['score']['cells']}", (x, y), fontsize=7,
                         textcoords="offset points", xytext=(0, 5), ha="center")
        ax4.set(ylabel="eval mean return")
        ax4.legend(fontsize=8)
        ax4.grid(alpha=0.3)
    axes[-1].set(xlabel="environment steps (10 Hz frames)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_runs(runs: dict[str, list[dict]], path: Path, window: int = 500,
              title: str = "A2C runs side by side") -> Path:
    """Each run's trailing share (over ``window`` episodes) of episodes at the goal + safe
    and of those that reach the frame limit, against env steps."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5.6), sharex=True)
    for (label, episodes), color in zip(runs.items(), plt.rcParams["axes.prop_cycle"].by_key()["color"]):
        steps = np.array([e["timesteps"] for e in episodes], float)
        for ax, hit in ((top, lambda e: e["termination"] == "goal" and e["infraction_class"] == "safe"),
                        (bottom, lambda e: e["termination"] == "frame_limit")):
            ax.plot(steps, rolling(np.array([hit(e) for e in episodes], float), window), "-",
                    color=color, label=label)
    top.set(ylabel=f"goal + safe (last {window})", ylim=(-0.02, 1.02))
    top.set_title(textwrap.fill(title, 72), fontsize=10)
    bottom.set(ylabel=f"frame limit (last {window})", ylim=(-0.02, 1.02),
               xlabel="environment steps (10 Hz frames)")
    top.legend(fontsize=8)
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def read_run(folder: Path) -> tuple[list[dict], list[dict]]:
    """A run folder's episode log and scored snapshots (rows of their jsonl files)."""
    def rows(name):
        f = Path(folder) / name
        return [json.loads(ln) for ln in f.read_text().splitlines() if ln.strip()] \
            if f.exists() else []
    episodes = rows("episodes.jsonl")
    if not episodes:
        raise ConfigError(f"{folder} holds no episodes.jsonl with episodes: not a training run")
    return episodes, rows("snapshots.jsonl")


def main(argv=None) -> int:
    """Redraw a run's curve or runs side by side from their folders (the model card's figures)."""
    ap = argparse.ArgumentParser(prog="python -m adverse_ros.learning.rl.curves",
                                 description=main.__doc__)
    sub = ap.add_subparsers(dest="what", required=True)
    one = sub.add_parser("run", help="one run: returns, outcomes, lengths, snapshots")
    one.add_argument("png", type=Path)
    one.add_argument("folder", type=Path)
    one.add_argument("--window", type=int, default=30)
    many = sub.add_parser("runs", help="runs side by side: goal + safe and frame-limit shares")
    many.add_argument("png", type=Path)
    many.add_argument("runs", nargs="+", metavar="LABEL=FOLDER")
    many.add_argument("--window", type=int, default=500)
    for p in (one, many):
        p.add_argument("--title", default=None)
    a = ap.parse_args(argv)
    try:
        if a.what == "run":
            episodes, snapshots = read_run(a.folder)
            plot_rewards(episodes, a.png, snapshots, a.window, a.title or str(a.folder))
        else:
            pairs = [r.rpartition("=") for r in a.runs]
            if any(not label for label, _, _ in pairs):
                ap.error("runs are LABEL=FOLDER")
            runs = {label: read_run(Path(folder))[0] for label, _, folder in pairs}
            plot_runs(runs, a.png, a.window, a.title or "A2C runs side by side")
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(a.png)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
