"""The differentiable lines agree with patterns.py: same lines from a family vector, and a
soft canvas that converges to the hard one as tau shrinks."""
import numpy as np
import pytest
import torch

from adverse_ros.patterns.families import LENGTH_PX, family
from adverse_ros.patterns.canvas import render
from adverse_ros.whitebox.soft_lines import (CX, CY, LENGTH, OPACITY, ROT, WIDTH, COLOR,
                                             hard_canvas, line_table, soft_canvas)

FIELDS = {CX: "center_x_px", CY: "center_y_px", ROT: "rotation_deg", LENGTH: "length_px",
          WIDTH: "width_px", COLOR: "color", OPACITY: "opacity"}


def _vectors(fam, n, seed=0):
    b = fam.bounds
    return b[:, 0] + np.random.default_rng(seed).random((n, fam.dim)) * (b[:, 1] - b[:, 0])


@pytest.mark.parametrize("geometry", ["centred", "adversedrive"])
@pytest.mark.parametrize("name,n", [("single_line", None), ("double_line", None),
                                    ("two_lines", None), ("n_lines", 3)])
def test_line_table_builds_the_family_lines(name, n, geometry):
    fam = family(name, n, geometry=geometry)
    x = _vectors(fam, 5)
    table = line_table(fam, torch.from_numpy(x)).numpy()
    for row, v in zip(table, x):
        lines = fam.to_pattern(list(v)).lines
        assert row.shape == (len(lines), 7)
        for got, want in zip(row, lines):
            for col, field in FIELDS.items():
                value = got[col] % 180 if col == ROT else got[col]     # the same axis
                assert value == pytest.approx(getattr(want, field), abs=1e-9), field


def test_soft_canvas_converges_to_the_hard_canvas():
    fam = family("two_lines")
    x = _vectors(fam, 3, seed=4)
    for tau, want in ((2.0, 0.80), (0.25, 0.97)):
        alpha, grey = soft_canvas(line_table(fam, torch.from_numpy(x)), tau)
        for a, g, v in zip(alpha, grey, x):
            hard = render(fam.to_pattern(list(v)))[..., 3].ravel() > 0
            soft = a.numpy() > 0.5
            iou = (hard & soft).sum() / (hard | soft).sum()
            assert iou > want, (tau, iou)
            assert float(g.abs().max()) == 0.0          # black lines: no colour at all


def test_hard_canvas_is_alpha_and_premultiplied_colour():
    canvas = np.zeros((200, 200, 4), np.uint8)
    canvas[10, 20] = (100, 50, 0, 51)
    a, c = hard_canvas(canvas)
    k = 10 * 200 + 20
    assert a.shape == (1, 40000) and c.shape == (1, 40000, 3)
    assert float(a[0, k]) == pytest.approx(0.2)
    assert c[0, k].tolist() == pytest.approx([20.0, 10.0, 0.0])
    assert float(a.sum()) == pytest.approx(0.2)
    empty_a, empty_c = hard_canvas(None)
    assert float(empty_a.abs().sum() + empty_c.abs().sum()) == 0.0


def test_a_wrong_vector_shape_is_a_config_error():
    from adverse_ros.errors import ConfigError
    with pytest.raises(ConfigError, match="two_lines needs R x 4"):
        line_table(family("two_lines"), torch.zeros(2, 3))
    with pytest.raises(ConfigError, match="tau_px"):
        soft_canvas(torch.zeros(1, 1, 7), 0.0)
    assert LENGTH_PX == 200.0
