"""The forward camera, placed like the CIL camera on the CARLA 0.8 car, and frustum tests."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

# tf frames (REP-105 names, REP-103 axes). base_link is the rear-axle centre on the ground:
# the point the vehicle pose (x, y, yaw) and /ego/odom give; x forward, y left, z up.
MAP_FRAME = "map"
BASE_FRAME = "base_link"
CAMERA_FRAME = "camera_link"            # at the mount (x_m, 0, z_m), pitched down pitch_deg
OPTICAL_FRAME = "camera_link_optical"   # REP-103 "_optical": z forward, x right, y down


@dataclass(frozen=True)
class CameraConfig:
    width_px: int = 200
    height_px: int = 88
    fov_h_deg: float = 100.0
    x_m: float = 2.0          # ahead of the rear axle
    z_m: float = 1.4          # above the ground
    pitch_deg: float = 15.0   # downwards
    near_m: float = 0.1
    far_m: float = 150.0
    attack_range_m: float = 30.0  # the attack region counts as in view up to this distance

    def __post_init__(self):
        if not (16 <= self.width_px <= 1920 and 16 <= self.height_px <= 1080):
            raise ConfigError(f"camera size {self.width_px}x{self.height_px} px is out of range "
                              "[16..1920] x [16..1080]")
        if not 20.0 <= self.fov_h_deg <= 150.0:
            raise ConfigError(f"camera fov_h_deg={self.fov_h_deg} is out of range [20, 150]")
        if not 0.0 <= self.pitch_deg <= 60.0:
            raise ConfigError(f"camera pitch_deg={self.pitch_deg} is out of range [0, 60]")

    @property
    def fov_v_deg(self) -> float:
        aspect = self.width_px / self.height_px
        return math.degrees(2 * math.atan(math.tan(math.radians(self.fov_h_deg) / 2) / aspect))


def _look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def _perspective(fov_v_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    f = 1.0 / math.tan(math.radians(fov_v_deg) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


class Camera:
    """Matrices for a rear-axle pose (x, y, yaw). OpenGL conventions, as pybullet uses."""

    def __init__(self, cfg: CameraConfig):
        self.cfg = cfg
        self.projection = _perspective(cfg.fov_v_deg, cfg.width_px / cfg.height_px,
                                       cfg.near_m, cfg.far_m)
        self._view_pose: tuple[float, float, float] | None = None
        self._view = np.eye(4)

    def eye(self, pose: tuple[float, float, float]) -> np.ndarray:
        x, y, yaw = pose
        return np.array([x + self.cfg.x_m * math.cos(yaw), y + self.cfg.x_m * math.sin(yaw),
                         self.cfg.z_m])

    def view(self, pose: tuple[float, float, float]) -> np.ndarray:
        """The 4 x 4 view matrix (read-only). A frame asks for it three times (render, its
        culling, the attack's in-view test): the last pose's is kept."""
        key = (float(pose[0]), float(pose[1]), float(pose[2]))
        if key != self._view_pose:
            self._view, self._view_pose = self._look(key), key
        return self._view

    def _look(self, pose: tuple[float, float, float]) -> np.ndarray:
        yaw, pitch = pose[2], math.radians(self.cfg.pitch_deg)
        fwd = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        d = math.cos(pitch) * fwd + np.array([0, 0, -math.sin(pitch)])
        up = math.sin(pitch) * fwd + np.array([0, 0, math.cos(pitch)])
        eye = self.eye(pose)
        m = _look_at(eye, eye + d, up)
        m.flags.writeable = False
        return m

    def frustum_planes(self, pose: tuple[float, float, float]) -> np.ndarray:
        """6 x 4: the frustum's planes (left, right, bottom, top, near, far) as inward unit
        normals n and offsets d, a world point p inside all of them where n . p + d >= 0
        (Gribb and Hartmann's rows of projection @ view)."""
        m = self.projection @ self.view(pose)
        planes = np.stack([m[3] + m[0], m[3] - m[0], m[3] + m[1], m[3] - m[1],
                           m[3] + m[2], m[3] - m[2]])
        return planes / np.linalg.norm(planes[:, :3], axis=1, keepdims=True)

    def in_view(self, pose: tuple[float, float, float], points_xy: np.ndarray) -> bool:
        """Whether any ground point (z = 0) is inside the frustum and within attack range."""
        eye = self.eye(pose)
        near = np.hypot(points_xy[:, 0] - eye[0], points_xy[:, 1] - eye[1]) <= self.cfg.attack_range_m
        pts = np.concatenate([points_xy, np.zeros((len(points_xy), 1)), np.ones((len(points_xy), 1))], 1)
        clip = pts @ (self.projection @ self.view(pose)).T
        w = clip[:, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc = clip[:, :3] / w[:, None]
        inside = (w > 0) & np.all(np.abs(ndc[:, :2]) <= 1.0, axis=1)
        return bool(np.any(inside & near))
