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
from ..patterns.canvas import render
from ..patterns.families import ADVERSEDRIVE, CENTER_Y_PX, LENGTH_PX, PIVOT_PX, WIDTH_PX, Family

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

    if fam.geometry == ADVERSEDRIVE:
        return _band_table(fam, x)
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


def _band_table(fam: Family, x: torch.Tensor) -> torch.Tensor:
    """AdverseDrive's bands as rectangles (families.band_line, in torch): the band's centre
    turned by rot about the pivot, the band's axis turned from the rows' to 90 + rot. The soft
    canvas gives them soft edges, as the bilinear turn does."""
    r = x.shape[0]
    if fam.name == "n_lines":
        per = x.reshape(r, fam.n_lines, 6)
        bands = [per[:, i] for i in range(fam.n_lines)]
    else:
        one = x.new_tensor([LENGTH_PX, WIDTH_PX, 0.0, 1.0]).expand(r, 4)
        rows = {"single_line": [(0, 1)], "two_lines": [(0, 1), (2, 3)]}.get(fam.name)
        if rows is None:          # double_line: the second band gap + width columns on
            starts = [x[:, 0], x[:, 0] + WIDTH_PX + x[:, 2]]
            bands = [torch.cat([torch.stack([p, x[:, 1]], 1), one], 1) for p in starts]
        else:
            bands = [torch.cat([x[:, [i, j]], one], 1) for i, j in rows]
    out = []
    for b in bands:         # pos, rot, length, width, colour, opacity
        t = torch.deg2rad(b[:, 1])
        dx, dy = b[:, 0] + b[:, 3] / 2 - PIVOT_PX, b[:, 2] / 2 - PIVOT_PX
        cx = PIVOT_PX + torch.cos(t) * dx + torch.sin(t) * dy
        cy = PIVOT_PX - torch.sin(t) * dx + torch.cos(t) * dy
        out.append(torch.stack([cx, cy, 90.0 + b[:, 1], b[:, 2], b[:, 3], b[:, 4], b[:, 5]], 1))
    return torch.stack(out, 1)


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

