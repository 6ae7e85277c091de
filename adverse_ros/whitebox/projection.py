"""Where the patch lands in a camera frame: homographies between the canvas, the ground
plane and the image, in TinyRenderer's pixel convention.

The paint lies in the road plane (z = 0), so for a known camera pose each frame has a
homography from canvas pixels to image pixels: canvas -> ground is affine (the region's
centre, yaw and m/px), ground -> image is the camera's projection restricted to z = 0.

Pixel convention, as TinyRenderer rasterises (bullet3 ``our_gl.cpp``, checked against
pybullet's frames in tests/whitebox): the fragment of pixel column x is shaded at
NDC x = 2 x / W - 1 (integer x, not x + 0.5), and image row r (row 0 on top, pybullet
flips its frame buffer) at NDC y = 2 (H - 1 - r) / H - 1. Textures are sampled nearest,
so a ground pixel shows the 3 cm texel whose square holds the ground point it sees.
Canvas coordinates follow patterns.py: (column, row), pixel (r, c) covers [c, c + 1) x
[r, r + 1); row 0 is the patch's far edge, column 0 its left edge as the driver sees it.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from ..contract import CANVAS_PX
from ..errors import ConfigError
from ..world.camera import Camera, CameraConfig
from ..world.scenarios import AttackRegion


def pixel_from_clip(width: int, height: int) -> np.ndarray:
    """3 x 3: homogeneous (x_clip, y_clip, w_clip) -> homogeneous (column, row, 1)."""
    return np.array([[width / 2, 0.0, width / 2],
                     [0.0, -height / 2, height - 1 - height / 2],
                     [0.0, 0.0, 1.0]])


def ground_to_image(camera: Camera, pose) -> np.ndarray:
    """3 x 3 homography: ground (x [m], y [m], 1) -> image (column, row, 1) at a rear-axle
    pose (x, y, yaw). A point maps in front of the camera when the third coordinate > 0."""
    clip = camera.projection @ camera.view(pose)          # 4 x 4, world -> clip
    plane = clip[[0, 1, 3]][:, [0, 1, 3]]                 # z = 0: drop the z column
    return pixel_from_clip(camera.cfg.width_px, camera.cfg.height_px) @ plane


def canvas_to_ground(region: AttackRegion) -> np.ndarray:
    """3 x 3 affine map: canvas (column, row, 1) [px] -> ground (x, y, 1) [m]."""
    fwd = np.array([math.cos(region.yaw), math.sin(region.yaw)])
    left = np.array([-fwd[1], fwd[0]])
    h, s = region.size_m / 2, region.m_per_px
    origin = np.array([region.x, region.y]) + h * fwd + h * left      # the far-left corner
    out = np.eye(3)
    out[:2, 0], out[:2, 1], out[:2, 2] = -s * left, -s * fwd, origin
    return out


def canvas_to_image(camera: Camera, pose, region: AttackRegion) -> np.ndarray:
    """3 x 3 homography: canvas (column, row, 1) -> image (column, row, 1)."""
    return ground_to_image(camera, pose) @ canvas_to_ground(region)


def apply(h: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Map N x 2 points by a homography: (N x 2 mapped points, N third coordinates)."""
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    out = np.concatenate([pts, np.ones((len(pts), 1))], 1) @ h.T
    with np.errstate(divide="ignore", invalid="ignore"):
        return out[:, :2] / out[:, 2:], out[:, 2]


def ground_canvas_pixel(region: AttackRegion, xy: np.ndarray) -> np.ndarray:
    """Canvas pixel index (row * CANVAS_PX + column) holding each of M x 2 ground points
    [m]; -1 outside the patch."""
    cr, _ = apply(np.linalg.inv(canvas_to_ground(region)), xy)
    c, r = np.floor(cr[:, 0]).astype(np.int64), np.floor(cr[:, 1]).astype(np.int64)
    inside = (r >= 0) & (r < CANVAS_PX) & (c >= 0) & (c < CANVAS_PX)
    return np.where(inside, r * CANVAS_PX + c, -1)


@functools.lru_cache(maxsize=8)
def _car_ground_points(cfg: CameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """image_ground_points at the pose (0, 0, 0), read-only: the ground seen by each pixel
    in the car's frame depends on the mounting only."""
    camera = Camera(cfg)
    cols, rows = np.meshgrid(np.arange(cfg.width_px, dtype=np.float64),
                             np.arange(cfg.height_px, dtype=np.float64))
    h = ground_to_image(camera, (0.0, 0.0, 0.0))
    g = np.stack([cols.ravel(), rows.ravel(), np.ones(cols.size)], 1) @ np.linalg.inv(h).T
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = g[:, :2] / g[:, 2:]
    # In front of the camera: the point maps back with a positive clip w.
    w = np.concatenate([xy, np.ones((len(xy), 1))], 1) @ h[2]
    ok = np.isfinite(xy).all(1) & (w > 0)
    xy = np.where(ok[:, None], xy, 0.0)
    for a in (xy, ok):
        a.flags.writeable = False
    return xy, ok


def image_ground_points(camera: Camera, pose) -> tuple[np.ndarray, np.ndarray]:
    """The ground point each pixel's fragment is shaded at: (H*W x 2 [m], H*W bool: the
    pixel sees the ground in front of the camera, not the sky), row-major pixels. The car's
    view of the ground is computed once per camera and moved to the pose."""
    xy0, ok = _car_ground_points(camera.cfg)
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    xy = xy0 @ np.array([[c, s], [-s, c]]) + np.array([x, y])
    return np.where(ok[:, None], xy, 0.0), ok


def camera_from_info(width: int, height: int, k, base: CameraConfig | None = None) -> Camera:
    """The camera of a recorded episode: size and focal length from its CameraInfo, the
    mounting (height, pitch, offset) from the project's CameraConfig (CameraInfo carries no
    extrinsics). ConfigError if the principal point is not the image centre."""
    base = base or CameraConfig()
    fx, cx, cy = float(k[0]), float(k[2]), float(k[5])
    if abs(cx - width / 2) > 1e-6 or abs(cy - height / 2) > 1e-6 or not fx > 0:
        raise ConfigError(f"camera_info K={list(k)} is not a centred pinhole camera of "
                          f"{width}x{height} px")
    fov = math.degrees(2 * math.atan(width / 2 / fx))
    cfg = CameraConfig(width_px=int(width), height_px=int(height), fov_h_deg=fov,
                       x_m=base.x_m, z_m=base.z_m, pitch_deg=base.pitch_deg,
                       near_m=base.near_m, far_m=base.far_m,
                       attack_range_m=base.attack_range_m)
    return Camera(cfg)
