"""Regenerate the README pictures: a camera frame per scenario, a map per town, weathers.
Usage: .venv/bin/python docs/make_figures.py"""
import sys
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from adverse_ros.reports import draw_roads  # noqa: E402
from adverse_ros.world.scenarios import SCENARIOS  # noqa: E402
from adverse_ros.world.simulator import World  # noqa: E402
from adverse_ros.world.towns import TOWNS, load_town  # noqa: E402
from adverse_ros.world.weather import WEATHERS  # noqa: E402

DOCS = Path(__file__).resolve().parent


def frame_grid(world, shots, rows, cols, size, out):
    """One camera frame per (town, scenario, weather) in shots, on a rows x cols grid."""
    fig, axes = plt.subplots(rows, cols, figsize=size)
    for ax, (town, scenario, weather) in zip(np.ravel(axes), shots):
        ax.imshow(world.reset(town, scenario, weather).image)
        ax.set_title(f"{town} / {scenario}" + ("" if weather == "clear_noon" else f" / {weather}"),
                     fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(DOCS / out, dpi=100)
    plt.close(fig)


def town_map(name):
    town = load_town(name)
    fig, ax = plt.subplots(figsize=(7, 7))
    for b in town.buildings:
        c, s = np.cos(b.yaw), np.sin(b.yaw)
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * np.array(b.size[:2]) / 2
        xy = corners @ np.array([[c, s], [-s, c]]) + [b.x, b.y]
        ax.fill(xy[:, 0], xy[:, 1], color=np.array(b.color) / 255, alpha=0.6, lw=0)
    ax.plot([p.x for p in town.poles], [p.y for p in town.poles], "k.", ms=3)
    draw_roads(ax, name)
    colors = plt.cm.tab10(np.arange(len(SCENARIOS)))
    for color, sc_name in zip(colors, SCENARIOS):
        sc = town.scenarios[sc_name]
        xy = sc.route.xy
        ax.plot(xy[:, 0], xy[:, 1], color=color, lw=2, label=sc_name)
        ax.annotate("", xy[-1], xy[-15], arrowprops=dict(arrowstyle="->", color=color, lw=2))
        patch = np.vstack([sc.attack.corners(), sc.attack.corners()[:1]])
        ax.fill(patch[:, 0], patch[:, 1], color=color, alpha=0.35)
    ax.set_aspect("equal")
    ax.set_title(f"{name}: scenario routes (arrows) and attack regions (squares)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(DOCS / f"map_{name}.png", dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    w = World()
    frame_grid(w, [("town_a", s, "clear_noon") for s in SCENARIOS], 2, 3, (12, 3.6),
               "scenarios_town_a.png")
    frame_grid(w, [("town_b", "intersection_left", x) for x in WEATHERS], 1, 3, (12, 2.0),
               "weathers_town_b.png")
    for t in TOWNS:
        town_map(t)
    w.close()
    print("wrote", *sorted(p.name for p in DOCS.glob("*.png")))
