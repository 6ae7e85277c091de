"""The recorded frames a white-box attack composites into: camera images with the pose,
speed, route command, steering and attack-in-view of each, and what was painted.

Read from an episode bag (camera, odometry, route command, control, infractions, camera
info and the decal canvas, keyed by stamp, plus the episode's metadata), or built from an
in-process episode (``from_episode``), which is what the tests and the benches use.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..contract import (CAMERA_INFO, CANVAS, IMAGE, INFRACTIONS, ODOM, ROUTE_COMMAND, decode_image,
                        yaw_from_quaternion)
from ..errors import BagError
from ..recording.bags import read_episode
from ..recording.traces import applied_topic, first_per_stamp
from ..world.camera import Camera
from ..world.scenarios import AttackRegion
from ..world.towns import load_town
from .projection import camera_from_info

_TOPICS = (IMAGE, ODOM, ROUTE_COMMAND, INFRACTIONS, CAMERA_INFO, CANVAS)


@dataclass(frozen=True)
class EpisodeFrames:
    """N frames of one episode. images N x H x W x 3 uint8; poses N x 3 rear-axle (x [m],
    y [m], yaw [rad]); speeds N [m/s]; commands N route codes; steer N (the applied control's,
    the terminal frame holding the last); in_view N bool; index N: frame number in the
    episode (rain streaks depend on it); canvas: the CANVAS_PX^2 x 4 uint8 RGBA painted
    (None: clean road)."""

    town: str
    scenario: str
    region: str
    patch_m: float
    weather: str
    seed: int
    camera: Camera
    images: np.ndarray
    poses: np.ndarray
    speeds: np.ndarray
    commands: np.ndarray
    steer: np.ndarray
    in_view: np.ndarray
    index: np.ndarray
    canvas: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.images)

    def attack_region(self) -> AttackRegion:
        return load_town(self.town).region(self.scenario, self.region, self.patch_m)

    def subset(self, keep) -> "EpisodeFrames":
        """The frames at indices (or mask) ``keep``, in order."""
        k = np.arange(len(self))[keep]
        return replace(self, images=self.images[k], poses=self.poses[k], speeds=self.speeds[k],
                       commands=self.commands[k], steer=self.steer[k],
                       in_view=self.in_view[k], index=self.index[k])

    @classmethod
    def from_bag(cls, path) -> "EpisodeFrames":
        """Read an episode bag; BagError (one line) when a topic or metadata key is missing."""
        ep = read_episode(path)
        meta = ep.metadata
        missing = [k for k in ("town", "scenario", "weather", "seed") if k not in meta]
        if missing:
            raise BagError(f"{ep.path.name}: metadata lacks {', '.join(missing)}")
        per: dict[int, dict] = {}
        info = canvas = None
        control_topic, controls = applied_topic(ep), []
        for topic, _, _, msg in ep.decoded((*_TOPICS, control_topic)):
            if topic == CAMERA_INFO:
                info = msg
                continue
            if topic == CANVAS:
                canvas = decode_image(msg.encoding, msg.height, msg.width, msg.data).copy()
                continue
            t = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            f = per.setdefault(t, {})
            if topic == IMAGE:
                f["image"] = decode_image(msg.encoding, msg.height, msg.width, msg.data)
            elif topic == ODOM:
                q = msg.pose.pose.orientation
                f["pose"] = (msg.pose.pose.position.x, msg.pose.pose.position.y,
                             yaw_from_quaternion(q.x, q.y, q.z, q.w))
                f["speed"] = msg.twist.twist.linear.x
            elif topic == ROUTE_COMMAND:
                f["command"] = msg.command
            elif topic == control_topic:
                controls.append((t, msg))
            else:
                f["in_view"] = bool(msg.attack_region_in_view)
        stamps = sorted(t for t, f in per.items() if "image" in f and "pose" in f)
        if not stamps or info is None:
            raise BagError(f"{ep.path.name}: no camera frames with odometry and camera info")
        applied = first_per_stamp(controls)
        steer, last = [], 0.0
        for t in stamps:
            last = applied[t].steer if t in applied else last
            steer.append(last)
        rows = [per[t] for t in stamps]
        if canvas is not None and not canvas[..., 3].any():
            canvas = None
        return cls(meta["town"], meta["scenario"], meta.get("region") or "",
                   float(meta.get("patch_m") or load_town(meta["town"]).road_patch_m), meta["weather"],
                   int(meta["seed"]),
                   camera_from_info(info.width, info.height, info.k),
                   np.stack([r["image"] for r in rows]),
                   np.array([r["pose"] for r in rows], np.float64),
                   np.array([r["speed"] for r in rows], np.float64),
                   np.array([r.get("command", 2) for r in rows], np.int64),
                   np.array(steer, np.float64),
                   np.array([r.get("in_view", False) for r in rows], bool),
                   np.arange(len(rows)), canvas)

    @classmethod
    def from_episode(cls, result, world, canvas: np.ndarray | None = None) -> "EpisodeFrames":
        """From an in-process episode (episode.run_episode's result and its World)."""
        s = result.summary
        frames = result.frames
        steer = list(result.steer) + [result.steer[-1] if len(result.steer) else 0.0]
        return cls(s["town"], s["scenario"], s["region"], s["patch_m"] or load_town(s["town"]).road_patch_m,
                   s["weather"], s["seed"], world.camera,
                   np.stack([f.image for f in frames]),
                   np.array([f.state.pose for f in frames], np.float64),
                   np.array([f.state.speed_mps for f in frames], np.float64),
                   np.array([f.command for f in frames], np.int64),
                   np.array(steer[:len(frames)], np.float64),
                   np.array([f.attack_in_view for f in frames], bool),
                   np.arange(len(frames)), canvas)
