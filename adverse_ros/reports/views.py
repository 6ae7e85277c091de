"""Pictures of single episodes: camera frames, the best attack's view, top-down trajectories,
and the driver's view of a painted pattern."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..contract import IMAGE, INFRACTIONS, decode_image  # noqa: E402
from ..recording.bags import read_episode  # noqa: E402
from ..world.towns import load_town  # noqa: E402


def camera_frames(bag: Path) -> tuple[list[np.ndarray], list[bool]]:
    """Camera images (H x W x 3 uint8) of a bag, and whether the attack region was in view."""
    images, in_view = {}, {}
    for topic, _, _, msg in read_episode(bag).decoded([IMAGE, INFRACTIONS]):
        t = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        if topic == INFRACTIONS:
            in_view[t] = bool(msg.attack_region_in_view)
        else:
            images[t] = decode_image(msg.encoding, msg.height, msg.width, msg.data)
    stamps = sorted(images)
    return [images[t] for t in stamps], [in_view.get(t, False) for t in stamps]


def attack_view(bag: Path, baseline: Path, out: Path) -> Path:
    """PNG: camera frames of the attack and of the baseline at the attack's in-view frames."""
    att, seen = camera_frames(bag)
    base, _ = camera_frames(baseline)
    idx = [i for i, s in enumerate(seen) if s] or [0]
    picks = [idx[len(idx) // 4], idx[len(idx) // 2], idx[(3 * len(idx)) // 4]]
    fig, axes = plt.subplots(2, 3, figsize=(12, 4.2))
    for col, i in enumerate(picks):
        for row, (frames, name) in enumerate(((att, "attack"), (base, "baseline"))):
            ax = axes[row, col]
            if i < len(frames):
                ax.imshow(frames[i])
            ax.set_title(f"{name}, frame {i}", fontsize=9)
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def draw_roads(ax, town: str, color="0.75") -> None:
    net = load_town(town).network
    for road in net.roads:
        for side in (-net.half_road_m, net.half_road_m):
            xy = road.offset(side).xy
            ax.plot(xy[:, 0], xy[:, 1], color=color, lw=0.8)
        ax.plot(road.xy[:, 0], road.xy[:, 1], color="#d6b428", lw=0.6, ls="--")


def draw_trajectories(ax, town: str, runs: dict[str, np.ndarray], attack_xy=None,
                      styles: dict[str, dict] | None = None) -> None:
    """Top-down roads of ``town`` with each run's N x 2 trajectory [m] (an x at its end);
    ``styles`` maps a run's name to plot keywords (colour, line style)."""
    draw_roads(ax, town)
    lo = np.min([r.min(axis=0) for r in runs.values()], axis=0) - 12
    hi = np.max([r.max(axis=0) for r in runs.values()], axis=0) + 12
    for name, xy in runs.items():
        ax.plot(xy[:, 0], xy[:, 1], label=name, **{"lw": 2, **(styles or {}).get(name, {})})
        ax.plot(xy[-1, 0], xy[-1, 1], "x", color=ax.lines[-1].get_color())
    if attack_xy is not None:
        poly = np.vstack([attack_xy, attack_xy[:1]])
        ax.fill(poly[:, 0], poly[:, 1], color="k", alpha=0.25, label="attack region")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best", fontsize=8)


def trajectories(town: str, runs: dict[str, np.ndarray], out: Path, attack_xy=None,
                 title: str = "") -> Path:
    """PNG: top-down view of the town's roads with each run's N x 2 trajectory [m]."""
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    draw_trajectories(ax, town, runs, attack_xy)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def painted_views(town: str, scenario: str, pattern, weather: str = "clear_noon",
                  ahead_m: float = 3.0, world=None, region: str = "",
                  patch_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Driver-camera views (attacked, clean) from the route pose at which the near edge of
    the attack region (``region``, '' = the scenario's default; ``patch_m`` its size, 0 =
    7 m) lies ``ahead_m`` ahead of the camera. H x W x 3 uint8 each."""
    from ..patterns.canvas import render
    from ..world.simulator import World

    w = world or World()
    w.reset(town, scenario, weather, region=region, patch_m=patch_m)
    sc, patch = w.scenario, w.attack
    near = int(np.hypot(*(sc.route.xy - [patch.x, patch.y]).T).argmin())
    s_cam = sc.route.s[near] - patch.size_m / 2 - ahead_m - w.cfg.camera.x_m
    i = int(np.searchsorted(sc.route.s, max(s_cam, 0.0)))
    pose = (float(sc.route.xy[i, 0]), float(sc.route.xy[i, 1]), float(sc.route.yaw[i]))
    w.set_decal(render(pattern))
    attacked = w.scene.render(w.camera, pose, w.weather)
    w.set_decal(None)
    clean = w.scene.render(w.camera, pose, w.weather)
    if world is None:
        w.close()
    return attacked, clean


def side_by_side(attacked: np.ndarray, clean: np.ndarray, out: Path, scale: int = 3) -> Path:
    """PNG of the two views next to each other, enlarged (nearest) for people."""
    import cv2

    gap = np.full((attacked.shape[0], 4, 3), 255, np.uint8)
    img = np.concatenate([attacked, gap, clean], axis=1)
    img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    cv2.imwrite(str(out), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return Path(out)
