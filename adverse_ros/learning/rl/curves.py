"""The PPO reward curve: episode returns and outcomes against environment steps."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def rolling(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over up to ``window`` values (same length as values)."""
    c = np.cumsum(np.concatenate([[0.0], values]))
    i = np.arange(1, len(values) + 1)
    lo = np.maximum(i - window, 0)
    return (c[i] - c[lo]) / (i - lo)


def plot_rewards(episodes: list[dict], path: Path, window: int = 30) -> Path:
    """Three panels: returns (dots) with a trailing mean, the trailing fraction of episodes
    ending goal + safe, and the trailing mean episode length (shorter = faster on the same
    routes). episodes: rows of the PPO episode log."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    steps = np.array([e["timesteps"] for e in episodes], float)
    ret = np.array([e["return"] for e in episodes], float)
    clean = np.array([e["termination"] == "goal" and e["infraction_class"] == "safe"
                      for e in episodes], float)
    length = np.array([e["length"] for e in episodes], float)
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    ax1.plot(steps, ret, ".", alpha=0.3, label="episode return")
    ax1.plot(steps, rolling(ret, window), "-", label=f"mean of last {window}")
    ax1.set(ylabel="return", title="RL driver: PPO from the cloned policy (town_a, 3 weathers)")
    ax1.legend()
    ax1.grid(alpha=0.3)
    ax2.plot(steps, rolling(clean, window), "-", color="tab:green")
    ax2.set(ylabel=f"goal + safe (last {window})", ylim=(-0.02, 1.02))
    ax2.grid(alpha=0.3)
    ax3.plot(steps, rolling(length, window), "-", color="tab:purple")
    ax3.set(xlabel="environment steps (10 Hz frames)", ylabel=f"frames / episode (last {window})")
    ax3.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
