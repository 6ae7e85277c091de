"""The pybullet scene of a town: textured road tiles, buildings, poles, the decal, and rendering.

Facts this module is built on (measured here): TinyRenderer ignores alpha and renders
textured boxes flat, so everything textured is a mesh with UVs; ``loadTexture`` caches by
file name and never frees, so each decal gets a new file and the scene counts its loads.
"""
from __future__ import annotations

import hashlib
import math
import os
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pybullet as p
from pybullet_utils.bullet_client import BulletClient

from .camera import Camera
from .roads import ground_colors, tile_has_ground
from .scenarios import CANVAS_PX, AttackRegion
from .towns import Town
from .weather import Weather, sky

TILE_TEXELS = 512
TEXEL_M = 0.03                     # [m] per road texel: keeps the double yellow line crisp
TILE_M = TILE_TEXELS * TEXEL_M
DECAL_Z_M = 0.004                  # decal height above the road
TEXTURE_VERSION = "2"
_PARKED = [0.0, 0.0, -50.0]        # where the ego collision box waits, under the ground              # bump when ground_colors changes, to refresh the cache


def cache_dir() -> Path:
    return Path(os.environ.get("ADVERSE_ROS_CACHE", Path.home() / ".cache" / "adverse_ros"))


def _quad(client: BulletClient, corners: np.ndarray, z: float) -> int:
    """A textured ground quad. corners: 4 x 2 in texture order top-left, top-right,
    bottom-right, bottom-left (image rows go from top to bottom)."""
    verts = [[float(c[0]), float(c[1]), z] for c in corners]
    uvs = [[0, 1], [1, 1], [1, 0], [0, 0]]   # pybullet's v axis points up the image
    vs = client.createVisualShape(p.GEOM_MESH, vertices=verts, indices=[0, 2, 1, 0, 3, 2],
                                  uvs=uvs, normals=[[0, 0, 1]] * 4)
    return client.createMultiBody(baseMass=0, baseVisualShapeIndex=vs)


def _box_mesh(client: BulletClient, size: tuple[float, float, float]) -> int:
    """A textured box mesh (four walls and a roof), centred on its base."""
    a, b, h = size[0] / 2, size[1] / 2, size[2]
    verts, uvs, normals, idx = [], [], [], []
    walls = [((a, -b), (a, b), (1, 0)), ((a, b), (-a, b), (0, 1)),
             ((-a, b), (-a, -b), (-1, 0)), ((-a, -b), (a, -b), (0, -1))]
    for (x0, y0), (x1, y1), n in walls:
        k = len(verts)
        width = math.hypot(x1 - x0, y1 - y0)
        verts += [[x0, y0, 0], [x1, y1, 0], [x1, y1, h], [x0, y0, h]]
        uvs += [[0, 0], [width / 4, 0], [width / 4, h / 4], [0, h / 4]]
        normals += [[n[0], n[1], 0]] * 4
        idx += [k, k + 1, k + 2, k, k + 2, k + 3]
    k = len(verts)
    verts += [[-a, -b, h], [a, -b, h], [a, b, h], [-a, b, h]]
    uvs += [[0.02, 0.02]] * 4
    normals += [[0, 0, 1]] * 4
    idx += [k, k + 1, k + 2, k, k + 2, k + 3]
    return client.createVisualShape(p.GEOM_MESH, vertices=verts, indices=idx, uvs=uvs,
                                    normals=normals)


def _facade(color: tuple[int, int, int]) -> np.ndarray:
    """128 x 128 RGB facade tile (4 m x 4 m): wall with two windows and a floor line."""
    img = np.empty((128, 128, 3), np.uint8)
    img[:] = color
    for x0 in (16, 80):
        img[30:80, x0:x0 + 32] = (55, 65, 80)
        img[30:80, x0 + 15:x0 + 17] = (200, 200, 200)
    img[120:128] = np.clip(np.asarray(color) * 0.7, 0, 255)
    return img


class Scene:
    """A pybullet DIRECT client holding one town."""

    def __init__(self, town: Town):
        self.town = town
        self.client = BulletClient(connection_mode=p.DIRECT)
        self._tmp = Path(tempfile.mkdtemp(prefix="adverse_ros_tex_"))
        self.texture_loads = 0
        self._bases: dict[AttackRegion, np.ndarray] = {}
        self._build()

    # -- building ---------------------------------------------------------------------------
    def _texture(self, rgb: np.ndarray, name: str | None = None) -> int:
        path = self._tmp / (name or f"tex_{self.texture_loads}.png")
        cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        tex = self.client.loadTexture(str(path))
        self.texture_loads += 1
        return tex

    def _build(self):
        c = self.client
        x0, y0, x1, y1 = self.town.network.bounds(margin_m=40.0)
        grass = c.createVisualShape(p.GEOM_BOX, halfExtents=[(x1 - x0) / 2, (y1 - y0) / 2, 0.05],
                                    rgbaColor=[72 / 255, 104 / 255, 58 / 255, 1])
        c.createMultiBody(baseMass=0, baseVisualShapeIndex=grass,
                          basePosition=[(x0 + x1) / 2, (y0 + y1) / 2, -0.06])
        for tile_xy, path in self._road_tiles():
            tx, ty = tile_xy
            body = _quad(c, np.array([[tx, ty + TILE_M], [tx + TILE_M, ty + TILE_M],
                                      [tx + TILE_M, ty], [tx, ty]]), 0.0)
            c.changeVisualShape(body, -1, textureUniqueId=c.loadTexture(str(path)),
                                rgbaColor=[1, 1, 1, 1])
        facades = {col: self._texture(_facade(col), f"facade_{i}.png")
                   for i, col in enumerate(sorted({b.color for b in self.town.buildings}))}
        self.obstacles: list[tuple[int, str, float, float, float]] = []  # body, name, x, y, radius
        for i, b in enumerate(self.town.buildings):
            col = c.createCollisionShape(p.GEOM_BOX, halfExtents=[b.size[0] / 2, b.size[1] / 2, b.size[2] / 2],
                                         collisionFramePosition=[0, 0, b.size[2] / 2])
            body = c.createMultiBody(baseMass=0, baseCollisionShapeIndex=col,
                                     baseVisualShapeIndex=_box_mesh(c, b.size),
                                     basePosition=[b.x, b.y, 0.0],
                                     baseOrientation=c.getQuaternionFromEuler([0, 0, b.yaw]))
            c.changeVisualShape(body, -1, textureUniqueId=facades[b.color], rgbaColor=[1, 1, 1, 1])
            self.obstacles.append((body, f"building_{i}", b.x, b.y, 0.5 * math.hypot(*b.size[:2])))
        for i, pole in enumerate(self.town.poles):
            vis = c.createVisualShape(p.GEOM_CYLINDER, radius=pole.radius_m, length=pole.height_m,
                                      rgbaColor=[0.35, 0.35, 0.38, 1])
            col = c.createCollisionShape(p.GEOM_CYLINDER, radius=pole.radius_m, height=pole.height_m)
            body = c.createMultiBody(baseMass=0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                     basePosition=[pole.x, pole.y, pole.height_m / 2])
            self.obstacles.append((body, f"pole_{i}", pole.x, pole.y, pole.radius_m))
        self._obstacle_xy = np.array([[o[2], o[3]] for o in self.obstacles])
        self._obstacle_r = np.array([o[4] for o in self.obstacles])
        car = c.createCollisionShape(p.GEOM_BOX, halfExtents=[2.3, 0.95, 0.7])
        self.car = c.createMultiBody(baseMass=0, baseCollisionShapeIndex=car, basePosition=_PARKED)
        self.decal_body: int | None = None
        self.decal_region: AttackRegion | None = None

    def _road_tiles(self):
        """Yield (tile origin, cached texture PNG) for every tile that holds road or sidewalk."""
        net = self.town.network
        x0, y0, x1, y1 = net.bounds(margin_m=8.0)
        key = hashlib.sha1(f"{self.town.name}{TEXTURE_VERSION}{net.bounds()}".encode()).hexdigest()[:10]
        folder = cache_dir() / "textures" / f"{self.town.name}-{key}"
        folder.mkdir(parents=True, exist_ok=True)
        g = (np.arange(TILE_TEXELS) + 0.5) * TEXEL_M
        for tx in np.arange(math.floor(x0 / TILE_M) * TILE_M, x1, TILE_M):
            for ty in np.arange(math.floor(y0 / TILE_M) * TILE_M, y1, TILE_M):
                if not tile_has_ground(net, tx, ty, TILE_M):
                    continue
                path = folder / f"tile_{tx:.2f}_{ty:.2f}.png"
                if not path.exists():
                    xx, yy = np.meshgrid(tx + g, ty + TILE_M - g)   # image row 0 = north edge
                    rgb = ground_colors(net, np.stack([xx.ravel(), yy.ravel()], 1))
                    tmp = path.with_suffix(f".{os.getpid()}.png")
                    cv2.imwrite(str(tmp), cv2.cvtColor(rgb.reshape(TILE_TEXELS, TILE_TEXELS, 3),
                                                       cv2.COLOR_RGB2BGR))
                    os.replace(tmp, path)
                yield (float(tx), float(ty)), path

    # -- decal ------------------------------------------------------------------------------
    def decal_base(self, region: AttackRegion) -> np.ndarray:
        """The road paint under the patch: CANVAS_PX x CANVAS_PX x 3 uint8, canvas orientation.
        Cached per region: painting it queries 40,000 ground points (about 20 ms)."""
        if region not in self._bases:
            self._bases[region] = self._paint_under(region)
        return self._bases[region]

    def _paint_under(self, region: AttackRegion) -> np.ndarray:
        h = region.size_m / 2 - region.m_per_px / 2
        u = np.linspace(h, -h, CANVAS_PX)
        fwd = np.array([math.cos(region.yaw), math.sin(region.yaw)])
        left = np.array([-fwd[1], fwd[0]])
        uu, vv = np.meshgrid(u, u, indexing="ij")
        pts = np.array([region.x, region.y]) + uu.reshape(-1, 1) * fwd + vv.reshape(-1, 1) * left
        return ground_colors(self.town.network, pts).reshape(CANVAS_PX, CANVAS_PX, 3)

    def set_decal(self, region: AttackRegion, rgb: np.ndarray) -> None:
        """Show an opaque CANVAS_PX^2 RGB texture on the patch (a new texture file each time)."""
        if self.decal_body is None or self.decal_region != region:
            if self.decal_body is not None:
                self.client.removeBody(self.decal_body)
            self.decal_body = _quad(self.client, region.corners(), DECAL_Z_M)
            self.decal_region = region
        self.client.changeVisualShape(self.decal_body, -1, textureUniqueId=self._texture(rgb),
                                      rgbaColor=[1, 1, 1, 1])

    # -- sensing ----------------------------------------------------------------------------
    def render(self, camera: Camera, pose, weather: Weather) -> np.ndarray:
        """H x W x 3 uint8 RGB camera image."""
        cfg = camera.cfg
        _, _, rgba, depth, _ = self.client.getCameraImage(
            cfg.width_px, cfg.height_px, camera.view(pose).T.ravel().tolist(),
            camera.projection.T.ravel().tolist(), renderer=p.ER_TINY_RENDERER, shadow=0,
            lightDirection=list(weather.light_direction), lightColor=list(weather.light_color),
            lightAmbientCoeff=weather.ambient, lightDiffuseCoeff=weather.diffuse,
            lightSpecularCoeff=weather.specular, flags=p.ER_NO_SEGMENTATION_MASK)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(cfg.height_px, cfg.width_px, 4)[:, :, :3]
        background = np.asarray(depth).reshape(cfg.height_px, cfg.width_px) >= 0.99999
        return np.where(background[..., None], sky(weather, cfg.height_px, cfg.width_px), rgb)

    def collision(self, pose, center_offset_m: float) -> str | None:
        """Name of the obstacle the car's box touches at this rear-axle pose, if any."""
        x, y, yaw = pose
        cx, cy = x + center_offset_m * math.cos(yaw), y + center_offset_m * math.sin(yaw)
        near = np.hypot(self._obstacle_xy[:, 0] - cx, self._obstacle_xy[:, 1] - cy) < self._obstacle_r + 3.0
        if not near.any():
            return None
        self.client.resetBasePositionAndOrientation(
            self.car, [cx, cy, 0.7], self.client.getQuaternionFromEuler([0, 0, yaw]))
        hit = next((self.obstacles[k][1] for k in np.flatnonzero(near)
                    if self.client.getClosestPoints(self.car, self.obstacles[k][0], 0.0)), None)
        # pybullet draws a body without a visual shape from its collision shape: park the
        # box out of sight again so it never shows up in a camera image.
        self.client.resetBasePositionAndOrientation(self.car, _PARKED, [0, 0, 0, 1])
        return hit

    def close(self):
        try:
            self.client.disconnect()
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)
