"""The pybullet scene of a town: textured road tiles, buildings, poles, the attack paint,
and rendering.

Facts this module is built on (measured here): TinyRenderer ignores alpha and renders
textured boxes flat, so everything textured is a mesh with UVs; ``loadTexture`` never frees
(about 2.25 MB of RSS per 512^2 load) and loading a file name again shows its old content, so the
scene counts what it loaded and restores a texture by its stored id, never by reloading.

Render cost: TinyRenderer draws bodies in creation order, visits every pixel of each
triangle's bounding box and shades a fragment only when it passes the depth test (a later
fragment wins a tie). So buildings and poles are created first (the road fragments they
hide are rejected before shading), then the road tiles, and the grass slab last (it lies
1 cm under the tiles, so it only shades where no road is). No two layers share a depth, so
frames are the same to the pixel as in the old order (bench/render.py counts them).

The attack canvas is painted into the road tile textures themselves (no decal body): the
tiles under the patch get a copy of their texels with the canvas composited in, on road
texels only (lane or junction: never the curb or the sidewalk). An empty canvas gives every
tile its original texture id back, so it renders the clean road exactly, and paint lies in
the road plane without parallax.

A big town (``Town.view_m``: CARLA's Town01 has 524 tiles, about 1.2 GB of textures) loads
its tiles per episode, those within view_m of the route (``show_area``), and hides the rest.
Every render hides the buildings, poles and tiles outside the camera's frustum first
(``culling``): TinyRenderer's cost grows with the bodies in the client, seen or not.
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

from ..errors import ConfigError
from .camera import Camera
from .culling import FrustumCuller
from .roads import JUNCTION, LANE, ground_colors, tile_has_ground
from .scenarios import CANVAS_PX, AttackRegion
from .towns import Town
from .weather import Weather, sky

TILE_TEXELS = 512
TEXEL_M = 0.03                     # [m] per road texel: keeps the double yellow line crisp
TILE_M = TILE_TEXELS * TEXEL_M
TEXTURE_VERSION = "2"              # bump when ground_colors changes, to refresh the cache
_PARKED = [0.0, 0.0, -50.0]        # where the ego collision box waits, under the ground
SKY_DEPTH = 0.99999                # depth read back at or beyond this is sky
TEXTURE_MB_PER_TEXEL = 2.25 / 512 ** 2  # [MB] RSS per loaded texel (measured, bench/decal.py)
TILE_MB = TILE_TEXELS ** 2 * TEXTURE_MB_PER_TEXEL  # [MB] RSS of one loaded tile texture
LAYERS = ("obstacles", "tiles", "grass")          # creation = draw order, cheapest first
LEGACY_LAYERS = ("grass", "tiles", "obstacles")   # the order before (bench/render.py)
GRASS_RGBA = (72 / 255, 104 / 255, 58 / 255, 1.0)
POLE_RGBA = [0.35, 0.35, 0.38, 1.0]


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


def tile_grid(town: Town) -> list[tuple[float, float]]:
    """The origins of the town's tiles that hold road or sidewalk, row by row."""
    net = town.network
    x0, y0, x1, y1 = net.bounds(margin_m=8.0)
    return [(float(tx), float(ty))
            for tx in np.arange(math.floor(x0 / TILE_M) * TILE_M, x1, TILE_M)
            for ty in np.arange(math.floor(y0 / TILE_M) * TILE_M, y1, TILE_M)
            if tile_has_ground(net, tx, ty, TILE_M)]


def tiles_in_view(town: Town, grid, route_xy: np.ndarray) -> set[tuple[int, int]]:
    """Grid indices of the tiles (origins ``grid``) within the town's view_m of a route."""
    pts = np.asarray(route_xy)[::10]
    reach = town.view_m + TILE_M * math.sqrt(0.5)
    return {(round(tx / TILE_M), round(ty / TILE_M)) for tx, ty in grid
            if np.hypot(pts[:, 0] - (tx + TILE_M / 2), pts[:, 1] - (ty + TILE_M / 2)).min() < reach}


def view_texture_mb(town: Town, routes) -> float:
    """[MB] of tile textures a client holds once it has shown every route of ``routes``."""
    grid = tile_grid(town)
    return TILE_MB * len(set().union(*(tiles_in_view(town, grid, xy) for xy in routes)))


def _canvas_pixel(region: AttackRegion, xy: np.ndarray) -> np.ndarray:
    """Canvas pixel index (row * CANVAS_PX + col) under each of M x 2 ground points [m], -1
    outside the patch. Pixel (r, c) covers [r, r + 1) x [c, c + 1) pixels from the far-left
    corner (row along the driving direction, far first; column across, left first)."""
    fwd = np.array([math.cos(region.yaw), math.sin(region.yaw)])
    left = np.array([-fwd[1], fwd[0]])
    d = xy - [region.x, region.y]
    r = np.floor((region.size_m / 2 - d @ fwd) / region.m_per_px).astype(np.int64)
    c = np.floor((region.size_m / 2 - d @ left) / region.m_per_px).astype(np.int64)
    inside = (r >= 0) & (r < CANVAS_PX) & (c >= 0) & (c < CANVAS_PX)
    return np.where(inside, r * CANVAS_PX + c, -1)


class Scene:
    """A pybullet DIRECT client holding one town. layers: the creation (= draw) order;
    cull=False draws every body on every frame (the reference culling is measured against)."""

    def __init__(self, town: Town, layers: tuple[str, ...] = LAYERS, cull: bool = True):
        if sorted(layers) != sorted(LAYERS):
            raise ConfigError(f"layers must order {', '.join(LAYERS)}, got {layers}")
        self.town = town
        self.client = BulletClient(connection_mode=p.DIRECT)
        self.culler = FrustumCuller(self.client, enabled=cull)
        self._tmp = Path(tempfile.mkdtemp(prefix="adverse_ros_tex_"))
        self.texture_loads = 0
        self.texture_mb = 0.0                      # [MB] of textures loaded since the build
        self.tiles: dict[tuple[int, int], dict] = {}        # grid index -> body, texture, ...
        self._patch: dict[AttackRegion, dict] = {}          # road texels under each patch
        self._painted: dict[tuple[int, int], int] = {}      # tile -> painted texture shown now
        self.decal_region: AttackRegion | None = None       # where paint is shown now
        self._grid: list[tuple[float, float]] | None = None  # origins of the tiles with ground
        self._folder: Path | None = None                    # the town's texture cache
        for layer in layers:
            getattr(self, f"_build_{layer}")()
        car = self.client.createCollisionShape(p.GEOM_BOX, halfExtents=[2.3, 0.95, 0.7])
        self.car = self.client.createMultiBody(baseMass=0, baseCollisionShapeIndex=car,
                                               basePosition=_PARKED)

    # -- building ---------------------------------------------------------------------------
    def _texture(self, rgb: np.ndarray, name: str | None = None) -> int:
        # BMP: written in about 0.5 ms at 512^2 where PNG takes 12-16 ms; a new name per load.
        path = self._tmp / (name or f"tex_{self.texture_loads}.bmp")
        cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        tex = self.client.loadTexture(str(path))
        self.texture_loads += 1
        self.texture_mb += rgb.shape[0] * rgb.shape[1] * TEXTURE_MB_PER_TEXEL
        return tex

    def _build_grass(self):
        # One quad 1 cm under the tiles: the top face of the slab it was (the same pixels,
        # bench/culling.py), 2 triangles to rasterise instead of 12.
        x0, y0, x1, y1 = self.town.network.bounds(margin_m=40.0)
        self.grass = _quad(self.client, np.array([[x0, y1], [x1, y1], [x1, y0], [x0, y0]]), -0.01)
        self.client.changeVisualShape(self.grass, -1, rgbaColor=list(GRASS_RGBA))

    def _build_tiles(self):
        if not self.town.view_m:               # a big town loads its tiles per route (show_area)
            for origin in self._tile_grid():
                self._add_tile(origin)

    def _add_tile(self, origin: tuple[float, float]) -> None:
        c, (tx, ty) = self.client, origin
        path = self._tile_file(origin)
        body = _quad(c, np.array([[tx, ty + TILE_M], [tx + TILE_M, ty + TILE_M],
                                  [tx + TILE_M, ty], [tx, ty]]), 0.0)
        tex = c.loadTexture(str(path))
        c.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1])
        self.culler.add(body, (tx + TILE_M / 2, ty + TILE_M / 2, 0.0), TILE_M * math.sqrt(0.5),
                        [1, 1, 1, 1])
        self.tiles[(round(tx / TILE_M), round(ty / TILE_M))] = {
            "body": body, "tex": tex, "path": path, "origin": (tx, ty), "rgb": None}

    def show_area(self, route_xy: np.ndarray) -> None:
        """Of a town with view_m, show the tiles within view_m of the route, loading those
        not loaded yet, and hide the others: what an episode sees depends on its route
        alone. A town without view_m shows every tile all the time."""
        if not self.town.view_m:
            return
        want = tiles_in_view(self.town, self._tile_grid(), route_xy)
        for tx, ty in self._tile_grid():
            key = (round(tx / TILE_M), round(ty / TILE_M))
            if key in want and key not in self.tiles:
                self._add_tile((tx, ty))
                self.texture_loads += 1
                self.texture_mb += TILE_MB
        for key, t in self.tiles.items():
            self.culler.allow(t["body"], key in want)

    def _build_obstacles(self):
        c = self.client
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
            self.culler.add(body, (b.x, b.y, b.size[2] / 2), 0.5 * math.hypot(*b.size), [1, 1, 1, 1])
            self.obstacles.append((body, f"building_{i}", b.x, b.y, 0.5 * math.hypot(*b.size[:2])))
        for i, pole in enumerate(self.town.poles):
            vis = c.createVisualShape(p.GEOM_CYLINDER, radius=pole.radius_m, length=pole.height_m,
                                      rgbaColor=POLE_RGBA)
            col = c.createCollisionShape(p.GEOM_CYLINDER, radius=pole.radius_m, height=pole.height_m)
            body = c.createMultiBody(baseMass=0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                     basePosition=[pole.x, pole.y, pole.height_m / 2])
            self.culler.add(body, (pole.x, pole.y, pole.height_m / 2),
                            math.hypot(pole.radius_m, pole.height_m / 2), POLE_RGBA)
            self.obstacles.append((body, f"pole_{i}", pole.x, pole.y, pole.radius_m))
        self._obstacle_xy = np.array([[o[2], o[3]] for o in self.obstacles])
        self._obstacle_r = np.array([o[4] for o in self.obstacles])

    def _tile_grid(self):
        if self._grid is None:
            self._grid = tile_grid(self.town)
        return self._grid

    def _tile_file(self, origin: tuple[float, float]) -> Path:
        """The tile's cached texture PNG, painted on first use."""
        net, (tx, ty) = self.town.network, origin
        if self._folder is None:
            # The town file's (and its map's) bytes too: an edited town with the same name
            # and bounds repaints.
            source = b"".join(Path(p).read_bytes() for p in (self.town.source, self.town.map_file) if p)
            key = hashlib.sha1(f"{self.town.name}{TEXTURE_VERSION}{net.bounds()}".encode()
                               + source).hexdigest()[:10]
            self._folder = cache_dir() / "textures" / f"{self.town.name}-{key}"
            self._folder.mkdir(parents=True, exist_ok=True)
        path = self._folder / f"tile_{tx:.2f}_{ty:.2f}.png"
        if not path.exists():
            g = (np.arange(TILE_TEXELS) + 0.5) * TEXEL_M
            xx, yy = np.meshgrid(tx + g, ty + TILE_M - g)   # image row 0 = north edge
            rgb = ground_colors(net, np.stack([xx.ravel(), yy.ravel()], 1))
            tmp = path.with_suffix(f".{os.getpid()}.png")
            cv2.imwrite(str(tmp), cv2.cvtColor(rgb.reshape(TILE_TEXELS, TILE_TEXELS, 3),
                                               cv2.COLOR_RGB2BGR))
            os.replace(tmp, path)
        return path

    # -- attack paint ---------------------------------------------------------------------
    def patch_texels(self, region: AttackRegion) -> dict:
        """The road texels under the patch, per tile: (texel rows, texel cols, canvas pixel
        index row * CANVAS_PX + col), cached per region. Texel centres are computed as the
        tile painter computes them; only road texels (lane or junction) are listed."""
        if region in self._patch:
            return self._patch[region]
        lo, hi = region.corners().min(0), region.corners().max(0)
        gx = np.arange(math.floor(lo[0] / TEXEL_M) - 1, math.ceil(hi[0] / TEXEL_M) + 1)  # east
        gy = np.arange(math.floor(lo[1] / TEXEL_M) - 1, math.ceil(hi[1] / TEXEL_M) + 1)  # north
        GX, GY = (a.ravel() for a in np.meshgrid(gx, gy))
        kx, ky = GX // TILE_TEXELS, GY // TILE_TEXELS
        col = GX - kx * TILE_TEXELS
        row = TILE_TEXELS - 1 - (GY - ky * TILE_TEXELS)          # image row 0 = north edge
        g = (np.arange(TILE_TEXELS) + 0.5) * TEXEL_M
        tiles: dict[tuple[int, int], tuple] = {}
        for key in {(int(a), int(b)) for a, b in zip(kx, ky)} & self.tiles.keys():
            m = (kx == key[0]) & (ky == key[1])
            tx, ty = self.tiles[key]["origin"]
            xy = np.stack([tx + g[col[m]], ty + TILE_M - g[row[m]]], 1)
            px = _canvas_pixel(region, xy)
            on = px >= 0
            on[on] = np.isin(self.town.network.query(xy[on]).label, (LANE, JUNCTION))
            if on.any():
                tiles[key] = (row[m][on], col[m][on], px[on])
        self._patch[region] = tiles
        return tiles

    def _tile_rgb(self, tile: tuple[int, int]) -> np.ndarray:
        """The tile's own texels, TILE_TEXELS^2 x 3 uint8 RGB (read once, read-only)."""
        t = self.tiles[tile]
        if t["rgb"] is None:
            t["rgb"] = cv2.cvtColor(cv2.imread(str(t["path"])), cv2.COLOR_BGR2RGB)
            t["rgb"].flags.writeable = False
        return t["rgb"]

    def painted_tiles(self, region: AttackRegion, canvas: np.ndarray) -> dict:
        """Tile -> its TILE_TEXELS^2 x 3 uint8 texels with the CANVAS_PX^2 x 4 RGBA canvas
        composited in (patterns.canvas_alpha_composite's formula, texel by texel), for the
        tiles where the canvas has alpha on road texels under the patch."""
        out: dict[tuple[int, int], np.ndarray] = {}
        flat = canvas.reshape(-1, 4)
        for tile, (rows, cols, px) in self.patch_texels(region).items():
            m = flat[px, 3] > 0
            if m.any():
                tex = self._tile_rgb(tile).copy()
                alpha = flat[px[m], 3:4].astype(np.float64) / 255.0
                base = tex[rows[m], cols[m]]
                tex[rows[m], cols[m]] = np.floor(base * (1.0 - alpha) + flat[px[m], :3] * alpha
                                                 + 0.5).astype(np.uint8)
                out[tile] = tex
        return out

    def set_decal(self, region: AttackRegion | None, canvas: np.ndarray | None) -> None:
        """Paint a CANVAS_PX^2 x 4 uint8 RGBA canvas on the patch, into the road tiles under
        it (painted_tiles). None, or a canvas with no alpha on the road, shows the clean
        road: the tiles get their original texture ids back."""
        want = {} if canvas is None or region is None else self.painted_tiles(region, canvas)
        for tile in [t for t in self._painted if t not in want]:
            t = self.tiles[tile]
            self.client.changeVisualShape(t["body"], -1, textureUniqueId=t["tex"],
                                          rgbaColor=self.culler.colour(t["body"]))
            del self._painted[tile]
        for tile, tex in want.items():
            tid, body = self._texture(tex), self.tiles[tile]["body"]
            self.client.changeVisualShape(body, -1, textureUniqueId=tid,
                                          rgbaColor=self.culler.colour(body))
            self._painted[tile] = tid
        self.decal_region = region if want else None

    # -- sensing ----------------------------------------------------------------------------
    def render(self, camera: Camera, pose, weather: Weather) -> np.ndarray:
        """H x W x 3 uint8 RGB camera image."""
        cfg = camera.cfg
        h, w = cfg.height_px, cfg.width_px
        self.culler.cull(camera.frustum_planes(pose))
        _, _, rgba, depth, _ = self.client.getCameraImage(
            w, h, camera.view(pose).T.ravel().tolist(),
            camera.projection.T.ravel().tolist(), renderer=p.ER_TINY_RENDERER, shadow=0,
            lightDirection=list(weather.light_direction), lightColor=list(weather.light_color),
            lightAmbientCoeff=weather.ambient, lightDiffuseCoeff=weather.diffuse,
            lightSpecularCoeff=weather.specular, flags=p.ER_NO_SEGMENTATION_MASK)
        rgb = cv2.cvtColor(np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4), cv2.COLOR_RGBA2RGB)
        background = np.asarray(depth).reshape(h, w) >= SKY_DEPTH
        cv2.copyTo(sky(weather, h, w), background.view(np.uint8), rgb)
        return rgb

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
