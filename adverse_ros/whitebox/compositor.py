"""Differentiable compositing of a canvas into recorded camera frames, matched to pybullet.

The scene paints the canvas into the road tile textures: each 3 cm road texel under the
patch (lane or junction, never curb or sidewalk) becomes round(base * (1 - a) + rgb * a)
with the canvas pixel under the texel's centre, and TinyRenderer shows every ground pixel
as the shaded texel its fragment falls in (projection.py, shading.py). So for each frame
the compositor lists the pixels that show a road texel under the patch, with that texel's
canvas pixel and base paint (roads.ground_colors, the function the tile painter uses), and
composites a canvas as

    frame = recorded + effects_delta(shade(texel(canvas)) - shade(texel(recorded canvas)))

which is exact where the recorded frame shows the texel as predicted. Pixels where it does
not (a pole or a building in front of the road) keep their recorded value: ``occluded``
counts them. Everything from the canvas to the frame is differentiable; rounding steps are
straight-through (exact forward, identity backward).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..world.roads import JUNCTION, LANE, ground_colors
from ..world.scene import TEXEL_M
from ..world.scenarios import AttackRegion
from ..world.towns import Town
from ..world.weather import Weather, get_weather
from .frames import EpisodeFrames
from .projection import ground_canvas_pixel, image_ground_points
from .shading import effects_delta, rain_streaks, shade, shading_lut
from .soft_lines import hard_canvas

# A recorded pixel more than this far from its predicted shade is taken as occluded [levels];
# rain blurs and streaks the frame, so it gets a wider band.
OCCLUSION_TOL = {False: 2.0, True: 40.0}


def _round_st(x: torch.Tensor) -> torch.Tensor:
    """round half up in the forward pass, identity in the backward pass."""
    return x + (torch.floor(x + 0.5) - x).detach()


def _floor_st(x: torch.Tensor) -> torch.Tensor:
    return x + (torch.floor(x) - x).detach()


def _texels(base: torch.Tensor, alpha: torch.Tensor, colour: torch.Tensor) -> torch.Tensor:
    """The scene's texel formula: base (M x 3) with canvas alpha (R x M) and colour
    premultiplied by alpha (R x M or R x M x 3) -> R x M x 3, rounded half up."""
    if colour.ndim == 2:
        colour = colour[..., None]
    return _round_st(base * (1.0 - alpha[..., None]) + colour)


@dataclass(frozen=True)
class PatchPixels:
    """Where the patch shows in N frames: M entries (frame, pixel row * W + column, canvas
    pixel row * CANVAS_PX + column, base texel RGB), and per frame the pixels taken as
    occluded."""

    frame: np.ndarray
    pixel: np.ndarray
    canvas_px: np.ndarray
    base: np.ndarray
    occluded: np.ndarray


def patch_pixels(town: Town, region: AttackRegion, frames: EpisodeFrames,
                 weather: Weather) -> PatchPixels:
    """Find the road texels under the patch that each frame shows (see the module doc)."""
    net, lut = town.network, shading_lut(weather)
    cols = {k: [] for k in ("frame", "pixel", "canvas_px", "base")}
    occluded = np.zeros(len(frames), np.int64)
    old_alpha, old_colour = hard_canvas(frames.canvas)
    for k, pose in enumerate(frames.poses):
        xy, ok = image_ground_points(frames.camera, pose)
        centres = (np.floor(xy / TEXEL_M) + 0.5) * TEXEL_M
        px = np.where(ok, ground_canvas_pixel(region, centres), -1)
        sel = np.flatnonzero(px >= 0)
        if len(sel):
            sel = sel[np.isin(net.query(centres[sel]).label, (LANE, JUNCTION))]
        if not len(sel):
            continue
        base = ground_colors(net, centres[sel]).astype(np.float64)
        if not weather.rain:      # rain streaks and blurs: no pixel-exact check there
            old = _texels(torch.from_numpy(base), old_alpha[:, px[sel]],
                          old_colour[:, px[sel]])[0].numpy()
            shaded = np.stack([lut[ch][old[:, ch].astype(np.int64)] for ch in range(3)], 1)
            graded = _grade(shaded, weather)
            seen = frames.images[k].reshape(-1, 3)[sel].astype(np.float64)
            good = np.abs(seen - graded).max(1) <= OCCLUSION_TOL[False]
            occluded[k] = int((~good).sum())
            sel, base = sel[good], base[good]
        cols["frame"].append(np.full(len(sel), k))
        cols["pixel"].append(sel)
        cols["canvas_px"].append(px[sel])
        cols["base"].append(base)
    cat = {k: (np.concatenate(v) if v else np.zeros((0, 3) if k == "base" else 0))
           for k, v in cols.items()}
    return PatchPixels(cat["frame"].astype(np.int64), cat["pixel"].astype(np.int64),
                       cat["canvas_px"].astype(np.int64), cat["base"], occluded)


def _grade(rendered: np.ndarray, weather: Weather) -> np.ndarray:
    """Per-pixel grading (saturation, tint) of M x 3 rendered values, as the world clips."""
    t = torch.from_numpy(rendered.T.reshape(1, 3, -1, 1).astype(np.float64))
    return np.clip(effects_delta(t, weather).reshape(3, -1).T.numpy(), 0, 255)


class Compositor:
    """Composites canvases into a set of recorded frames of one region (streaks: the
    frames' rain streak masks, N x H x W, when already known).

    ``composite(alpha, colour)``: alpha R x CANVAS_PX^2 in [0, 1], colour premultiplied by
    alpha (R x CANVAS_PX^2 grey, or R x CANVAS_PX^2 x 3) -> R x N x 3 x H x W float in
    [0, 255], whole levels in the forward pass. ``pixels_per_frame`` (N,) says how much of
    the patch each frame shows.
    """

    def __init__(self, town: Town, frames: EpisodeFrames, region: AttackRegion | None = None,
                 pixels: PatchPixels | None = None, streaks: np.ndarray | None = None):
        self.town, self.frames = town, frames
        self.weather = get_weather(frames.weather)
        self.region = region or frames.attack_region()
        self.px = pixels or patch_pixels(town, self.region, frames, self.weather)
        n, (h, w) = len(frames), frames.images.shape[1:3]
        self.shape = (n, h, w)
        self.recorded = torch.from_numpy(frames.images).float()            # N x H x W x 3
        self._flat = torch.from_numpy(self.px.frame * h * w + self.px.pixel)
        self._canvas_px = torch.from_numpy(self.px.canvas_px)
        self._base = torch.from_numpy(self.px.base)
        a, c = hard_canvas(frames.canvas)
        self._old = shade(_texels(self._base, a[:, self._canvas_px], c[:, self._canvas_px]),
                          self.weather)[0]                                # M x 3
        self.streaks = None
        if self.weather.rain:
            if streaks is None:
                s = rain_streaks(self.weather, frames.seed, int(frames.index.max()) + 1, h, w)
                streaks = s[frames.index]
            self.streaks = torch.from_numpy(np.asarray(streaks, np.float32))

    def subset(self, keep) -> "Compositor":
        """The same compositor on frames ``keep`` (indices), without finding pixels again."""
        keep = np.asarray(keep, np.int64)
        new_index = np.full(len(self.frames), -1)
        new_index[keep] = np.arange(len(keep))
        m = new_index[self.px.frame] >= 0
        px = PatchPixels(new_index[self.px.frame[m]], self.px.pixel[m], self.px.canvas_px[m],
                         self.px.base[m], self.px.occluded[keep])
        streaks = None if self.streaks is None else self.streaks.numpy()[keep]
        return Compositor(self.town, self.frames.subset(keep), self.region, px, streaks)

    @property
    def pixels_per_frame(self) -> np.ndarray:
        return np.bincount(self.px.frame, minlength=self.shape[0])

    def composite(self, alpha: torch.Tensor, colour: torch.Tensor) -> torch.Tensor:
        n, h, w = self.shape
        r = alpha.shape[0]
        a = alpha.to(torch.float64)[:, self._canvas_px]
        c = colour.to(torch.float64)[:, self._canvas_px]
        delta = (shade(_texels(self._base, a, c), self.weather) - self._old).float()  # R x M x 3
        flat = torch.zeros(r, n * h * w, 3, dtype=torch.float32).index_add(1, self._flat, delta)
        # Pixels stay interleaved (H x W x 3), so the network gets channels_last without a copy.
        change = flat.reshape(r * n, h, w, 3).permute(0, 3, 1, 2)
        streaks = None if self.streaks is None else self.streaks.repeat(r, 1, 1)
        change = effects_delta(change, self.weather, streaks)
        out = (self.recorded.repeat(r, 1, 1, 1).permute(0, 3, 1, 2) + change).clamp(0.0, 255.0)
        return _floor_st(out).reshape(r, n, 3, h, w)

    def composite_canvas(self, canvas: np.ndarray | None) -> np.ndarray:
        """N x H x W x 3 uint8 frames with a uint8 RGBA canvas painted (no gradient)."""
        with torch.no_grad():
            a, c = hard_canvas(canvas)
            out = self.composite(a, c)[0]
        return out.permute(0, 2, 3, 1).numpy().astype(np.uint8)
