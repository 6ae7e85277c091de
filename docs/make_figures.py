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


def scenario_frames(world):
    fig, axes = plt.subplots(2, 3, figsize=(12, 3.6))
    for ax, name in zip(axes.ravel(), SCENARIOS):
        ax.imshow(world.reset("town_a", name, "clear_noon").image)
        ax.set_title(f"town_a / {name}", fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(DOCS / "scenarios_town_a.png", dpi=100)
    plt.close(fig)


def weather_frames(world):
    fig, axes = plt.subplots(1, 3, figsize=(12, 2.0))
    for ax, name in zip(axes, WEATHERS):
        ax.imshow(world.reset("town_b", "intersection_left", name).image)
        ax.set_title(f"town_b / intersection_left / {name}", fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(DOCS / "weathers_town_b.png", dpi=100)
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
    scenario_frames(w)
    weather_frames(w)
    for t in TOWNS:
        town_map(t)
    w.close()
    print("wrote", *sorted(p.name for p in DOCS.glob("*.png")))
