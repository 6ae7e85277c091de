"""Open-loop redrive, ROS-free: a bag's camera frames, speed and route command (and, for
ground-truth drivers, pose and route) fed to another driver in-process, its steering compared
frame by frame with the applied one recorded. The observation is built as nodes/driver_node.py
builds it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..contract import IMAGE, ODOM, ROUTE, ROUTE_COMMAND, decode_image, yaw_from_quaternion
from ..drivers.base import Driver
from ..drivers.feed import DriverFeed
from ..errors import BagError, ConfigError
from .bags import read_episode
from .replay import check_topic_types
from .traces import applied_topic, first_per_stamp, stamp_ns


@dataclass(frozen=True)
class RecordedFrame:
    """One recorded lockstep frame: what the driver saw and the steer the world applied (None
    for the terminal frame, never stepped)."""

    stamp_ns: int
    image: np.ndarray = field(repr=False)
    speed_mps: float
    command: int
    pose: tuple[float, float, float]          # (x [m], y [m], yaw [rad]) from /ego/odom
    route: np.ndarray | None = field(default=None, repr=False)   # N x 2 [m], /ego/route
    steer: float | None = None


@dataclass(frozen=True)
class RedriveResult:
    """Open-loop steering over the frames that have a recorded control, [-1, 1] each."""

    recorded_steer: np.ndarray
    new_steer: np.ndarray
    l1: float                  # sum over frames of |new - recorded|
    frames: int

    @property
    def mean_abs_diff(self) -> float:
        return self.l1 / self.frames if self.frames else 0.0


def _image(msg, bag: Path) -> np.ndarray:
    try:
        return decode_image(msg.encoding, msg.height, msg.width, msg.data)
    except ConfigError as exc:
        raise BagError(f"{bag.name}: camera {exc}") from None


def recorded_frames(bag: str | Path) -> list[RecordedFrame]:
    """The frames of a bag in stamp order: those with image, odometry and route command (a
    frame is complete when the driver node would have acted on it), with the latest route;
    a frame that completed before any route gets the route stamped with the episode's first
    frame, as the driver node waits for it."""
    ep = read_episode(bag)
    for t in (IMAGE, ODOM, ROUTE_COMMAND):
        if ep.counts.get(t, 0) == 0:
            raise BagError(f"bag {ep.path.name} has no messages on {t}")
    control_topic = applied_topic(ep)
    check_topic_types(ep, (IMAGE, ODOM, ROUTE_COMMAND, ROUTE, control_topic))
    parts: dict[int, dict] = {}
    controls = []
    done: list[int] = []
    route, routes = None, {}
    for topic, _, _, msg in ep.decoded([IMAGE, ODOM, ROUTE_COMMAND, ROUTE, control_topic]):
        if topic == ROUTE:
            route = np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses]
                             ).reshape(-1, 2)
            routes[stamp_ns(msg)] = route
            continue
        t = stamp_ns(msg)
        if topic == control_topic:
            controls.append((t, msg))
            continue
        f = parts.setdefault(t, {})
        f[topic] = msg
        if len(f) == 3 and "route" not in f:
            f["route"] = route
            done.append(t)
    applied = first_per_stamp(controls)
    frames = []
    first_route = routes.get(min(done)) if done else None
    for t in sorted(done):
        f = parts[t]
        if f["route"] is None:
            f["route"] = first_route
        odom = f[ODOM]
        pos, q = odom.pose.pose.position, odom.pose.pose.orientation
        frames.append(RecordedFrame(t, _image(f[IMAGE], ep.path), odom.twist.twist.linear.x,
                            int(f[ROUTE_COMMAND].command), (pos.x, pos.y, yaw_from_quaternion(
                                q.x, q.y, q.z, q.w)),
                            f["route"], applied[t].steer if t in applied else None))
    if not frames:
        raise BagError(f"bag {ep.path.name} holds no complete frame (image, odometry, command)")
    return frames


def redrive(bag_path: str | Path, driver: Driver) -> RedriveResult:
    """Feed a bag's frames to ``driver`` in order; compare the steering the world would apply
    (sanitized) with the applied one recorded. New steers are rounded to float32, as the
    VehicleControl message carries them."""
    frames = recorded_frames(bag_path)
    feed = DriverFeed(driver)
    if feed.ground_truth and any(f.route is None for f in frames):
        raise BagError(f"bag {Path(bag_path).name} has no {ROUTE} before its frames; "
                       f"driver {driver.name} needs it")
    rec, new = [], []
    for f in frames:
        feed.start_frame(f.stamp_ns)
        c = feed.act(f.image, f.speed_mps, f.command, f.stamp_ns, f.pose, f.route)
        if f.steer is not None:
            rec.append(f.steer)
            new.append(float(np.float32(c.sanitized().steer)))
    rec_a, new_a = np.array(rec, dtype=np.float64), np.array(new, dtype=np.float64)
    return RedriveResult(rec_a, new_a, float(np.abs(new_a - rec_a).sum()), len(rec))


def plot_redrive(result: RedriveResult, out: str | Path, labels=("recorded", "new"),
                 title: str = "") -> Path:
    """PNG of both steering traces (x = frame) and their difference."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    x = np.arange(result.frames)
    fig, ax = plt.subplots(figsize=(8, 3.2))
    ax.plot(x, result.recorded_steer, label=labels[0], lw=1.6)
    ax.plot(x, result.new_steer, label=labels[1], lw=1.2, ls="--")
    ax.set_xlabel("frame")
    ax.set_ylabel("steer [-1, 1] (+ = right)")
    ax.set_title(title or f"L1 {result.l1:.4f}, mean |Δ| {result.mean_abs_diff:.4f}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


