"""What the renderer and the weather do to a road texel's colour, measured and differentiable.

TinyRenderer shades a textured fragment by scaling the texel with one intensity (ambient +
diffuse + specular of the flat ground's normal, the same on every road pixel) and the light
colour, truncating to uint8 on the way, so a ground pixel is a per-channel lookup of its
texel: ``LUT[channel, texel value]``. ``shading_lut`` measures that table with pybullet
itself: a flat quad at z = 0 textured with all 256 grey levels, lit like the weather.

After rendering the world grades the frame (weather.apply_effects): a saturation blend and
a tint (linear, per pixel) and for rain a 3 x 3 Gaussian blur, then streaks that scale a
pixel by 0.7 and add 60. All of that is linear in the rendered frame before clipping, so a
change of the paint changes the frame by ``effects_delta`` of the change of the render:
a frame is composited as recorded + effects_delta(render_new - render_old).
"""
from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pybullet as p
import torch
import torch.nn.functional as F
from pybullet_utils.bullet_client import BulletClient

from ..world.weather import Weather, apply_effects

_LEVEL_GRID = 16                      # 16 x 16 texels: grey levels 0..255
_CAL_PX = 256                         # calibration image size
RAIN_BLUR = (3, 0.6)                  # kernel size, sigma: weather.apply_effects' wet blur
STREAK_GAIN, STREAK_ADD = 0.7, 60.0   # a streak pixel: value * 0.7 + 60


@functools.lru_cache(maxsize=8)
def shading_lut(weather: Weather) -> np.ndarray:
    """3 x 256 uint8: the rendered value of each channel for each texel value, measured
    with pybullet under the weather's light (read-only, cached per weather)."""
    c = BulletClient(connection_mode=p.DIRECT)
    try:
        levels = np.arange(256, dtype=np.uint8).reshape(_LEVEL_GRID, _LEVEL_GRID)
        with tempfile.TemporaryDirectory(prefix="adverse_ros_lut_") as tmp:
            path = Path(tmp) / "levels.bmp"
            cv2.imwrite(str(path), np.repeat(levels[..., None], 3, axis=2))
            tex = c.loadTexture(str(path))
        half = _LEVEL_GRID / 2                       # one texel = 1 m
        verts = [[-half, half, 0], [half, half, 0], [half, -half, 0], [-half, -half, 0]]
        vs = c.createVisualShape(p.GEOM_MESH, vertices=verts, indices=[0, 2, 1, 0, 3, 2],
                                 uvs=[[0, 1], [1, 1], [1, 0], [0, 0]], normals=[[0, 0, 1]] * 4)
        body = c.createMultiBody(baseMass=0, baseVisualShapeIndex=vs)
        c.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1])
        view = c.computeViewMatrix([0, 0, 20], [0, 0, 0], [0, 1, 0])
        proj = c.computeProjectionMatrixFOV(50, 1.0, 1.0, 100.0)
        _, _, rgba, _, _ = c.getCameraImage(
            _CAL_PX, _CAL_PX, view, proj, renderer=p.ER_TINY_RENDERER, shadow=0,
            lightDirection=list(weather.light_direction), lightColor=list(weather.light_color),
            lightAmbientCoeff=weather.ambient, lightDiffuseCoeff=weather.diffuse,
            lightSpecularCoeff=weather.specular, flags=p.ER_NO_SEGMENTATION_MASK)
    finally:
        c.disconnect()
    img = np.asarray(rgba, np.uint8).reshape(_CAL_PX, _CAL_PX, 4)[..., :3]
    # Texel centres in the image: the quad is centred and seen straight down, texel row 0
    # (the file's top row) at +y, which is the image's top.
    clip = (np.array(proj).reshape(4, 4).T @ np.array(view).reshape(4, 4).T)
    g = (np.arange(_LEVEL_GRID) + 0.5) - half
    xx, yy = np.meshgrid(g, -g)                      # texel (i, j) centre at (x_j, -y_i)
    pts = np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size), np.ones(xx.size)], 1) @ clip.T
    ndc = pts[:, :2] / pts[:, 3:]
    cols = np.round((ndc[:, 0] + 1) * _CAL_PX / 2).astype(int)
    rows = np.round(_CAL_PX - 1 - (ndc[:, 1] + 1) * _CAL_PX / 2).astype(int)
    lut = img[rows, cols].T.copy()                   # 3 x 256, level = 16 i + j
    lut.flags.writeable = False
    return lut


def shading_gain(weather: Weather) -> np.ndarray:
    """(3,) slope of the lookup below saturation (least squares through 0): the derivative
    the gradient uses."""
    lut = shading_lut(weather).astype(np.float64)
    v = np.arange(256, dtype=np.float64)
    gain = np.empty(3)
    for ch in range(3):
        m = lut[ch] < 255
        gain[ch] = lut[ch][m] @ v[m] / (v[m] @ v[m])
    return gain


def shade(texels: torch.Tensor, weather: Weather) -> torch.Tensor:
    """Rendered value of texel colours (... x 3, float in [0, 255]): the measured lookup
    of the rounded texel in the forward pass, the lookup's slope in the backward pass."""
    lut = torch.tensor(shading_lut(weather), dtype=texels.dtype)
    gain = torch.as_tensor(shading_gain(weather), dtype=texels.dtype)
    idx = texels.detach().round().clamp(0, 255).long()
    exact = torch.stack([lut[ch][idx[..., ch]] for ch in range(3)], -1)
    smooth = texels * gain
    return smooth + (exact - smooth).detach()


def rain_streaks(weather: Weather, seed: int, frames: int, height: int, width: int
                 ) -> np.ndarray:
    """frames x H x W float32 streak masks (0 or 1) of an episode's first ``frames`` frames:
    the world draws its streaks from default_rng(seed), one draw per frame from frame 0,
    so they are the effects of a black frame, divided by the streak's 60."""
    if not weather.rain:
        return np.zeros((frames, height, width), np.float32)
    rng = np.random.default_rng(seed)
    black = np.zeros((height, width, 3), np.uint8)
    return np.stack([apply_effects(black, weather, rng)[..., 0] / np.float32(STREAK_ADD)
                     for _ in range(frames)]).astype(np.float32)


def effects_delta(delta: torch.Tensor, weather: Weather, streaks: torch.Tensor | None = None
                  ) -> torch.Tensor:
    """The change of a graded frame for a change ``delta`` (B x 3 x H x W float) of the
    rendered frame: saturation, tint, and for rain the blur and the streaks' 0.7 (streaks:
    B x H x W, 0 or 1)."""
    out = delta
    if weather.saturation != 1.0:
        grey = out.mean(dim=1, keepdim=True)
        out = grey + weather.saturation * (out - grey)
    if weather.tint != (1.0, 1.0, 1.0):
        out = out * torch.as_tensor(weather.tint, dtype=out.dtype).view(1, 3, 1, 1)
    if weather.rain:
        k, sigma = RAIN_BLUR
        g = torch.as_tensor(cv2.getGaussianKernel(k, sigma)[:, 0], dtype=out.dtype)
        kernel = (g[:, None] * g[None, :]).expand(3, 1, k, k)
        out = F.conv2d(F.pad(out, (k // 2,) * 4, mode="reflect"), kernel, groups=3)
        if streaks is not None:
            out = out * (1.0 - (1.0 - STREAK_GAIN) * streaks[:, None])
    return out
