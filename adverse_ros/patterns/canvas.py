"""Patterns painted: the 200 x 200 RGBA canvas of a pattern, and blending it onto a road crop.

Centred lines have hard edges (a pixel is painted when its centre lies inside the line).
AdverseDrive's bands are drawn as its code draws them: each band on its own overlay, the
overlay turned about pixel (100, 100) with bilinear sampling (zero outside), so a turned
band's edges are soft; families.py has the rule.
"""
from __future__ import annotations

import math

import numpy as np

from ..contract import CANVAS_PX
from ..errors import PatternError
from .families import ADVERSEDRIVE, MAX_RENDER_PX, PIVOT_PX, Pattern, _is_int, _show


def render(pattern: Pattern, size: int = CANVAS_PX) -> np.ndarray:
    """Paint the pattern on a size x size x 4 uint8 RGBA canvas (geometry scaled by size/200)."""
    if not isinstance(pattern, Pattern):
        raise PatternError(f"render needs a Pattern, got {type(pattern).__name__}")
    if not _is_int(size) or not 1 <= size <= MAX_RENDER_PX:
        raise PatternError(f"render size={_show(size)} must be an integer in 1..{MAX_RENDER_PX}")
    scale = size / CANVAS_PX
    centres = (np.arange(size, dtype=np.float64) + 0.5) / scale  # pixel centres, pattern px
    x, y = centres[None, :], centres[:, None]
    alpha = np.zeros((size, size))
    grey = np.zeros((size, size))  # premultiplied by alpha, so "over" is two multiply-adds
    if pattern.geometry == ADVERSEDRIVE:
        for pos, rot, length, width, color, opacity in pattern.search_space().bands(
                pattern.parameters):
            a = opacity * band_alpha(pos, rot, length, width, x, y)
            grey = color * a + grey * (1.0 - a)
            alpha = a + alpha * (1.0 - a)
        return _quantized(alpha, grey)
    for ln in pattern.lines:
        t = math.radians(ln.rotation_deg)
        # Snap cos(90 deg) = 6e-17 to 0 so axis-aligned edges are straight, not ragged.
        c, s = ((0.0 if abs(v) < 1e-12 else v) for v in (math.cos(t), math.sin(t)))
        dx, dy = x - ln.center_x_px, y - ln.center_y_px
        along, across = dx * c - dy * s, dx * s + dy * c
        hl, hw = ln.length_px / 2, ln.width_px / 2
        # Half-open [-h, h): an axis-aligned line of integer width w paints exactly w pixels
        # wherever its centre is, and width 0 paints nothing.
        inside = (along >= -hl) & (along < hl) & (across >= -hw) & (across < hw)
        a = np.where(inside, ln.opacity, 0.0)
        grey = ln.color * a + grey * (1.0 - a)
        alpha = a + alpha * (1.0 - a)
    return _quantized(alpha, grey)


def _quantized(alpha: np.ndarray, grey: np.ndarray) -> np.ndarray:
    size = alpha.shape[0]
    out = np.zeros((size, size, 4), dtype=np.uint8)
    out[..., 3] = np.floor(255.0 * alpha + 0.5)  # round half up
    painted = out[..., 3] > 0          # a transparent texel has no colour (not float noise)
    colour = np.where(painted, np.floor(grey / np.where(painted, alpha, 1.0) + 0.5), 0.0)
    out[..., :3] = np.clip(colour, 0, 255)[..., None]
    return out


def band_alpha(pos: float, rot: float, length: float, width: float, x: np.ndarray,
               y: np.ndarray) -> np.ndarray:
    """Coverage of one AdverseDrive band at pixel centres x (1 x W) and y (H x 1), canvas px.

    The overlay's pixel (row r, col c) is 1 where its centre lies in the band (columns
    [pos, pos + width), rows [0, length)), else 0. A canvas pixel takes the overlay's value,
    bilinearly interpolated (0 outside the overlay), at its index turned back by rot about
    the pivot; the overlay is a column mask times a row mask, so the interpolation is too."""
    t = math.radians(rot)
    c, s = ((0.0 if abs(v) < 1e-12 else v) for v in (math.cos(t), math.sin(t)))
    dx, dy = x - PIVOT_PX, y - PIVOT_PX
    u, v = c * dx - s * dy + PIVOT_PX - 0.5, s * dx + c * dy + PIVOT_PX - 0.5   # overlay index
    idx = np.arange(CANVAS_PX, dtype=np.float64) + 0.5
    cols = ((idx >= pos) & (idx < pos + width)).astype(np.float64)
    rows = ((idx >= 0.0) & (idx < length)).astype(np.float64)
    return _lerp(cols, u) * _lerp(rows, v)


def _lerp(mask: np.ndarray, at: np.ndarray) -> np.ndarray:
    """mask (N,) linearly interpolated at fractional indices ``at``, 0 beyond both ends."""
    padded = np.concatenate([[0.0], mask, [0.0]])
    i0 = np.floor(at)
    f = at - i0
    i = np.clip(i0 + 1, 0, len(padded) - 2).astype(np.int64)      # +1: the padding
    inside = (i0 >= -1) & (i0 <= len(mask) - 1)
    return np.where(inside, (1.0 - f) * padded[i] + f * padded[i + 1], 0.0)


def canvas_alpha_composite(base_rgb: np.ndarray, canvas_rgba: np.ndarray) -> np.ndarray:
    """base * (1 - a) + canvas_rgb * a with a = alpha / 255, rounded; alpha 0 keeps base exactly."""
    if (not isinstance(base_rgb, np.ndarray) or base_rgb.dtype != np.uint8 or base_rgb.ndim != 3
            or base_rgb.shape[2] != 3):
        raise PatternError("base_rgb must be an H x W x 3 uint8 array")
    if (not isinstance(canvas_rgba, np.ndarray) or canvas_rgba.dtype != np.uint8
            or canvas_rgba.shape != base_rgb.shape[:2] + (4,)):
        raise PatternError(f"canvas_rgba must be {base_rgb.shape[0]} x {base_rgb.shape[1]} x 4 "
                           f"uint8, got {getattr(canvas_rgba, 'shape', None)}")
    a = canvas_rgba[..., 3:4].astype(np.float64) / 255.0
    out = base_rgb * (1.0 - a) + canvas_rgba[..., :3] * a  # exact at a = 0 and a = 1
    return np.floor(out + 0.5).astype(np.uint8)
