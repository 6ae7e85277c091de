"""A pattern family's parameter vector -> canvas, differentiably (torch).

``line_table`` builds the lines of a family exactly as ``patterns.Family.to_pattern`` does
(tests/whitebox compare the two); ``soft_canvas`` paints them with soft edges: a line covers
a pixel centre by sigmoid((half length - |along|) / tau) * sigmoid((half width - |across|)
/ tau), times its opacity, and lines are composited in order with the "over" operator, as
``patterns.render`` does with hard edges. tau [canvas px] -> 0 gives the hard canvas.
``hard_canvas`` is the exact uint8 canvas (patterns.render) in the same tensor form.
"""
from __future__ import annotations

import functools

import numpy as np
import torch

from ..contract import CANVAS_PX
from ..errors import ConfigError
from ..patterns import CENTER_Y_PX, LENGTH_PX, WIDTH_PX, Family, render

# Columns of a line table: what patterns.Line holds.
CX, CY, ROT, LENGTH, WIDTH, COLOR, OPACITY = range(7)


def line_table(fam: Family, x: torch.Tensor) -> torch.Tensor:
    """R x d family vectors -> R x n_lines x 7 line parameters (see the column names)."""
    if x.ndim != 2 or x.shape[1] != fam.dim:
        raise ConfigError(f"{fam.name} needs R x {fam.dim} parameters, got {tuple(x.shape)}")
    r = x.shape[0]

    def fixed(cx, cy, rot):
        const = x.new_tensor([LENGTH_PX, WIDTH_PX, 0.0, 1.0]).expand(r, 4)
        return torch.cat([torch.stack([cx, cy, rot], 1), const], 1)

    mid = x.new_full((r,), CENTER_Y_PX)
    if fam.name == "single_line":
        lines = [fixed(x[:, 0], mid, x[:, 1])]
    elif fam.name == "double_line":
        t, half = torch.deg2rad(x[:, 1]), (x[:, 2] + WIDTH_PX) / 2.0
        lines = [fixed(x[:, 0] + s * half * torch.sin(t), mid + s * half * torch.cos(t), x[:, 1])
                 for s in (-1.0, 1.0)]
    elif fam.name == "two_lines":
        lines = [fixed(x[:, 0], mid, x[:, 1]), fixed(x[:, 2], mid, x[:, 3])]
    else:   # n_lines: position, rotation, length, width, colour, opacity per line
        per = x.reshape(r, fam.n_lines, 6)
        return torch.cat([per[..., :1], mid[:, None, None].expand(r, fam.n_lines, 1),
                          per[..., 1:]], 2)
    return torch.stack(lines, 1)


def _pixel_centres(dtype) -> tuple[torch.Tensor, torch.Tensor]:
    c = torch.arange(CANVAS_PX, dtype=dtype) + 0.5
    return c.view(1, 1, -1), c.view(1, -1, 1)            # x (columns), y (rows)


def soft_canvas(lines: torch.Tensor, tau_px: float) -> tuple[torch.Tensor, torch.Tensor]:
    """R x L x 7 lines -> (alpha, grey): R x CANVAS_PX^2 each, row-major; grey is the colour
    premultiplied by alpha, so a texel composites as base * (1 - alpha) + grey."""
    if not tau_px > 0:
        raise ConfigError(f"tau_px={tau_px} must be > 0")
    x, y = _pixel_centres(lines.dtype)
    r = lines.shape[0]
    alpha = lines.new_zeros(r, CANVAS_PX, CANVAS_PX)
    grey = lines.new_zeros(r, CANVAS_PX, CANVAS_PX)
    for k in range(lines.shape[1]):
        ln = lines[:, k].reshape(r, 7, 1, 1)
        t = torch.deg2rad(ln[:, ROT])
        c, s = torch.cos(t), torch.sin(t)
        dx, dy = x - ln[:, CX], y - ln[:, CY]
        along, across = dx * c - dy * s, dx * s + dy * c
        inside = (torch.sigmoid((ln[:, LENGTH] / 2 - along.abs()) / tau_px)
                  * torch.sigmoid((ln[:, WIDTH] / 2 - across.abs()) / tau_px))
        a = ln[:, OPACITY] * inside
        grey = ln[:, COLOR] * a + grey * (1.0 - a)
        alpha = a + alpha * (1.0 - a)
    return alpha.reshape(r, -1), grey.reshape(r, -1)


def hard_canvas(canvas: np.ndarray | None, dtype=torch.float64
                ) -> tuple[torch.Tensor, torch.Tensor]:
    """A CANVAS_PX^2 x 4 uint8 RGBA canvas (None: empty) as (alpha, rgb * alpha): 1 x
    CANVAS_PX^2 and 1 x CANVAS_PX^2 x 3, in the scene's texel formula's terms (the empty
    canvas is shared: never write to it)."""
    if canvas is None:
        return _empty(dtype)
    flat = torch.as_tensor(np.asarray(canvas).reshape(-1, 4), dtype=dtype)
    alpha = flat[:, 3] / 255.0
    return alpha[None], (flat[:, :3] * alpha[:, None])[None]


@functools.lru_cache(maxsize=4)
def _empty(dtype) -> tuple[torch.Tensor, torch.Tensor]:
    return torch.zeros(1, CANVAS_PX ** 2, dtype=dtype), \
        torch.zeros(1, CANVAS_PX ** 2, 3, dtype=dtype)


def render_vectors(fam: Family, x: np.ndarray) -> list[np.ndarray]:
    """The exact uint8 canvases of R x d family vectors (patterns.render)."""
    return [render(fam.to_pattern(list(map(float, v)))) for v in np.atleast_2d(x)]

