"""Tests for adverse_ros.patterns: geometry, gap, opacity, empty canvas, errors, round trips."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from adverse_ros.errors import ConfigError, PatternError
from adverse_ros.patterns.families import FAMILIES, Line, Pattern, family, load_pattern
from adverse_ros.patterns.canvas import canvas_alpha_composite, render

PATTERN_DIR = Path(__file__).resolve().parents[1] / "patterns"


def single(position, rotation):
    return family("single_line").to_pattern([position, rotation])


def round_half_up(x):
    return int(math.floor(x + 0.5))


# ---------------------------------------------------------------- geometry

def test_canvas_shape_and_dtype():
    im = render(single(100, 0))
    assert im.shape == (200, 200, 4) and im.dtype == np.uint8


def test_horizontal_line_spans_row_100():
    im = render(single(100, 0))
    a = im[..., 3]
    assert (a[100, :] == 255).all()           # length 200 covers the whole row
    assert (im[100, :, :3] == 0).all()         # black
    assert (a[50, :] == 0).all()
    # width 10 centred on y = 100: rows 95..104 exactly
    assert np.flatnonzero(a[:, 100]).tolist() == list(range(95, 105))


def test_vertical_line_is_stripe_at_position():
    im = render(single(100, 90))
    a = im[..., 3]
    cols = np.flatnonzero(a[100, :])
    assert cols.tolist() == list(range(95, 105))
    assert (a[:, 100] == 255).all()


def test_position_moves_the_line_across_the_road():
    a = render(single(40, 90))[..., 3]
    assert np.flatnonzero(a[100, :]).tolist() == list(range(35, 45))


def test_45_degree_line_goes_up_right_in_the_image():
    # CCW in the image with rows pointing down: direction (cos t, -sin t) in (col, row).
    a = render(single(100, 45))[..., 3]
    d = 30.0
    c, s = math.cos(math.radians(45)), math.sin(math.radians(45))
    col, row = 100 + d * c, 100 - d * s      # up and to the right of the centre
    assert a[int(row), int(col)] == 255
    col2, row2 = 100 - d * c, 100 + d * s    # down and to the left
    assert a[int(row2), int(col2)] == 255
    # perpendicular (normal (sin t, cos t)) at distance 20: not painted (half width is 5)
    for sign in (1, -1):
        pc, pr = 100 + sign * 20 * s, 100 + sign * 20 * c
        assert a[int(pr), int(pc)] == 0
    # the mirrored direction (a clockwise line) is not painted
    assert a[int(100 + d * s), int(100 + d * c)] == 0


def test_length_limits_the_line():
    p = family("n_lines", n_lines=1).to_pattern([100, 0, 60, 10, 0, 1])
    a = render(p)[..., 3]
    assert np.flatnonzero(a[100, :]).tolist() == list(range(70, 130))


def test_zero_width_or_length_paints_nothing():
    for vec in ([100, 0, 200, 0, 0, 1], [100, 0, 0, 10, 0, 1]):
        p = family("n_lines", n_lines=1).to_pattern(vec)
        assert render(p)[..., 3].max() == 0


def test_render_size_scales_geometry():
    a = render(single(100, 90), size=400)[..., 3]
    assert np.flatnonzero(a[200, :]).tolist() == list(range(190, 210))


# ---------------------------------------------------------------- double line gap

@pytest.mark.parametrize("gap", [0.0, 7.0, 20.0, 55.0])
def test_double_line_gap_horizontal(gap):
    a = render(family("double_line").to_pattern([100, 0, gap]))[..., 3]
    col = a[:, 100] > 0
    rows = np.flatnonzero(col)
    assert col.sum() == 20                       # two lines of width 10
    run = rows[-1] - rows[0] + 1 - 20            # transparent rows between the stripes
    assert abs(run - gap) <= 1
    assert (rows[0] + rows[-1] + 1) / 2 == pytest.approx(100, abs=1)  # centred on y = 100


@pytest.mark.parametrize("rotation", [30.0, 90.0, 135.0, 172.0])
def test_double_line_gap_along_normal(rotation):
    # Signed distance of every painted pixel centre from the pair's middle, along the normal
    # (sin t, cos t): the clear band between the stripes must be gap wide, each stripe 10.
    gap = 18.0
    a = render(family("double_line").to_pattern([100, rotation, gap]))[..., 3]
    rows, cols = np.nonzero(a)
    t = math.radians(rotation)
    d = (cols + 0.5 - 100) * math.sin(t) + (rows + 0.5 - 100) * math.cos(t)
    assert not ((d > -gap / 2 + 0.01) & (d < gap / 2 - 0.01)).any()   # nothing in the gap
    clear = d[d > 0].min() - d[d < 0].max()
    assert abs(clear - gap) <= 1.0
    # outer edges: pixel centres sit on a lattice up to 0.71 px apart along a 45 deg normal
    assert abs((d.max() - d.min()) - (gap + 20)) <= 1.5


# ---------------------------------------------------------------- opacity and blending

def test_opacity_sets_alpha_and_colour():
    p = family("n_lines", n_lines=1).to_pattern([100, 0, 200, 10, 80, 0.6])
    im = render(p)
    assert im[100, 50, 3] == round_half_up(255 * 0.6)
    assert tuple(im[100, 50, :3]) == (80, 80, 80)
    assert im[50, 50, 3] == 0


def test_composite_over_base_matches_formula():
    for color, op in ((0, 1.0), (0, 0.4), (200, 0.25), (255, 0.9)):
        p = family("n_lines", n_lines=1).to_pattern([100, 0, 200, 10, color, op])
        canvas = render(p)
        base = np.full((200, 200, 3), (100, 150, 30), dtype=np.uint8)
        out = canvas_alpha_composite(base, canvas)
        expect = np.array([100, 150, 30]) * (1 - op) + color * op
        assert np.abs(out[100, 10].astype(float) - expect).max() <= 1
        assert (out[50, 10] == base[50, 10]).all()


def test_overlapping_lines_composite_over():
    # two crossing lines, opacity 0.5 each: the crossing has alpha 1 - 0.5 * 0.5 = 0.75
    p = family("n_lines", n_lines=2).to_pattern([100, 0, 200, 10, 100, 0.5,
                                                 100, 90, 200, 10, 200, 0.5])
    im = render(p)
    assert im[100, 100, 3] == round_half_up(255 * 0.75)
    # over: (200 * 0.5 + 100 * 0.5 * 0.5) / 0.75 = 166.7 -> 167 (the later line weighs more)
    assert im[100, 100, 0] == 167
    assert im[100, 20, 3] == round_half_up(255 * 0.5) and im[100, 20, 0] == 100
    assert im[20, 100, 0] == 200


def test_composite_rounds_half_up_exactly():
    rng = np.random.default_rng(3)
    base = rng.integers(0, 256, (50, 60, 3), dtype=np.uint8)
    canvas = rng.integers(0, 256, (50, 60, 4), dtype=np.uint8)
    a = canvas[..., 3:4] / 255.0
    expect = np.floor(base * (1 - a) + canvas[..., :3] * a + 0.5).astype(np.uint8)
    assert np.array_equal(canvas_alpha_composite(base, canvas), expect)
    one = np.array([[[1, 1, 1]]], np.uint8)
    half = np.array([[[0, 0, 0, 128]]], np.uint8)   # 1 * 127/255 = 0.498 -> 0
    assert canvas_alpha_composite(one, half)[0, 0, 0] == 0


def test_opaque_line_replaces_base_exactly():
    canvas = render(single(100, 0))
    base = np.random.default_rng(0).integers(0, 256, (200, 200, 3), dtype=np.uint8)
    out = canvas_alpha_composite(base, canvas)
    assert (out[95:105] == 0).all()
    assert np.array_equal(out[:95], base[:95]) and np.array_equal(out[105:], base[105:])


# ---------------------------------------------------------------- empty pattern

def test_empty_pattern_is_fully_transparent():
    im = render(Pattern.empty())
    assert im.shape == (200, 200, 4)
    assert (im == 0).all()


def test_composite_of_empty_canvas_returns_base_bit_for_bit():
    base = np.random.default_rng(1).integers(0, 256, (200, 200, 3), dtype=np.uint8)
    out = canvas_alpha_composite(base, render(Pattern.empty()))
    assert out.dtype == np.uint8 and np.array_equal(out, base)


def test_composite_rejects_mismatched_shapes():
    base = np.zeros((100, 100, 3), np.uint8)
    with pytest.raises(PatternError, match="canvas_rgba"):
        canvas_alpha_composite(base, render(Pattern.empty()))


# ---------------------------------------------------------------- errors

@pytest.mark.parametrize("field,value,rng", [
    ("center_x_px", 500.0, "[-200, 400]"),
    ("center_y_px", -300.0, "[-200, 400]"),
    ("rotation_deg", 200.0, "[0, 180]"),
    ("length_px", 250.0, "[0, 200]"),
    ("width_px", -1.0, "[0, 50]"),
    ("color", 256.0, "[0, 255]"),
    ("opacity", 1.5, "[0, 1]"),
])
def test_line_field_out_of_range(field, value, rng):
    kw = {"center_x_px": 100.0, "rotation_deg": 0.0, field: value}
    with pytest.raises(PatternError, match=f"{field}=.* out of range {re_escape(rng)}"):
        Line(**kw)
    d = {"family": "custom", "lines": [{"center_x_px": 1.0, "rotation_deg": 0.0}, kw]}
    with pytest.raises(PatternError, match=f"line 1 {field}="):
        Pattern.from_dict(d)


def re_escape(s):
    import re
    return re.escape(s)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_rejected(bad):
    with pytest.raises(PatternError, match="rotation_deg"):
        Line(center_x_px=100.0, rotation_deg=bad)
    with pytest.raises(PatternError, match="single_line position"):
        family("single_line").to_pattern([bad, 10.0])


def test_non_number_rejected():
    with pytest.raises(PatternError, match="opacity"):
        Line(center_x_px=1.0, rotation_deg=0.0, opacity="1")
    with pytest.raises(PatternError, match="color"):
        Line(center_x_px=1.0, rotation_deg=0.0, color=True)


def test_pattern_error_is_config_and_value_error():
    with pytest.raises(ConfigError):
        family("nope")
    with pytest.raises(ValueError):
        family("nope")


@pytest.mark.parametrize("name,vec,param", [
    ("single_line", [250.0, 0.0], "position"),
    ("single_line", [100.0, -5.0], "rotation"),
    ("double_line", [100.0, 10.0, 150.0], "gap"),
    ("two_lines", [10.0, 20.0, 30.0, 181.0], "rotation2"),
    ("n_lines", [10.0, 20.0, 30.0, 60.0, 0.0, 1.0], "width"),
    ("n_lines", [10.0, 20.0, 30.0, 10.0, 300.0, 1.0], "color"),
    ("n_lines", [10.0, 20.0, 30.0, 10.0, 0.0, 2.0], "opacity"),
    ("n_lines", [10.0, 20.0, 230.0, 10.0, 0.0, 1.0], "length"),
])
def test_vector_out_of_bounds(name, vec, param):
    fam = family(name, n_lines=1 if name == "n_lines" else None)
    label = f"line0.{param}" if name == "n_lines" else param
    with pytest.raises(PatternError, match=f"{name} {label}=.*out of range"):
        fam.to_pattern(vec)


@pytest.mark.parametrize("name,n,wrong", [("single_line", None, 3), ("double_line", None, 2),
                                          ("two_lines", None, 5), ("n_lines", 2, 6)])
def test_wrong_vector_length(name, n, wrong):
    fam = family(name, n_lines=n)
    with pytest.raises(PatternError, match=f"expects a vector of {fam.dim} parameters"):
        fam.to_pattern(np.full(wrong, 1.0))


def test_wrong_line_count_for_family():
    line = {"center_x_px": 100.0, "rotation_deg": 0.0}
    with pytest.raises(PatternError, match="single_line expects 1 line"):
        Pattern.from_dict({"family": "single_line", "lines": [line, line]})
    with pytest.raises(PatternError, match="double_line expects 2 line"):
        family("double_line").to_vector(single(100, 0))
    with pytest.raises(PatternError, match="n_lines parameters must be 6 per line"):
        Pattern.from_dict({"family": "n_lines", "parameters": [1.0] * 7})


def test_lines_outside_family_rejected():
    # single_line has width constant 10
    d = {"family": "single_line",
         "lines": [{"center_x_px": 100.0, "rotation_deg": 0.0, "width_px": 12.0}]}
    with pytest.raises(PatternError, match="width_px"):
        Pattern.from_dict(d)
    # parameters and explicit lines that disagree
    d = {"family": "single_line", "parameters": [100.0, 0.0],
         "lines": [{"center_x_px": 101.0, "rotation_deg": 0.0}]}
    with pytest.raises(PatternError, match="do not match"):
        Pattern.from_dict(d)


def test_unknown_family_lists_valid():
    with pytest.raises(PatternError, match="single_line.*double_line.*two_lines.*n_lines"):
        family("triple_line")
    with pytest.raises(PatternError, match="triple_line"):
        Pattern.from_dict({"family": "triple_line", "parameters": [1.0]})


@pytest.mark.parametrize("n", [0, -1, None, 1.5])
def test_n_lines_needs_positive_count(n):
    with pytest.raises(PatternError, match="n_lines"):
        family("n_lines", n_lines=n)


def test_unknown_keys_rejected():
    with pytest.raises(PatternError, match="unknown key 'colour'"):
        Pattern.from_dict({"family": "custom",
                           "lines": [{"center_x_px": 1.0, "rotation_deg": 0.0, "colour": 3}]})
    with pytest.raises(PatternError, match="unknown key 'params'"):
        Pattern.from_dict({"family": "single_line", "params": [1.0, 2.0]})
    with pytest.raises(PatternError, match="missing required key 'rotation_deg'"):
        Pattern.from_dict({"family": "custom", "lines": [{"center_x_px": 1.0}]})


def test_bad_json_file(tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text('{"family": "single_line", "parameters": [1.0, }')
    with pytest.raises(PatternError, match=r"broken\.json: invalid JSON at line 1") as e:
        load_pattern(bad)
    assert "\n" not in str(e.value)
    with pytest.raises(PatternError, match=r"missing\.json: cannot read"):
        load_pattern(tmp_path / "missing.json")
    field = tmp_path / "field.json"
    field.write_text(json.dumps({"family": "double_line", "parameters": [100, 30, -4]}))
    with pytest.raises(PatternError, match=r"field\.json: double_line gap=-4.0 is out of range"):
        load_pattern(field)
    arr = tmp_path / "array.json"
    arr.write_text("[1, 2]")
    with pytest.raises(PatternError, match=r"array\.json: pattern must be an object"):
        load_pattern(arr)


# ---------------------------------------------------------------- round trips

FAMILY_CASES = [("single_line", None), ("double_line", None), ("two_lines", None),
                ("n_lines", 1), ("n_lines", 4)]


@pytest.mark.parametrize("name,n", FAMILY_CASES)
def test_vector_pattern_vector_identity(name, n):
    fam = family(name, n_lines=n)
    b = fam.bounds
    assert b.shape == (fam.dim, 2) and b.dtype == np.float64 and len(fam.names) == fam.dim
    rng = np.random.default_rng(42)
    for _ in range(50):
        v = rng.uniform(b[:, 0], b[:, 1])
        p = fam.to_pattern(v)
        assert len(p.lines) == fam.n_lines
        np.testing.assert_allclose(fam.to_vector(p), v, atol=1e-9)
        np.testing.assert_allclose(p.parameters, v, atol=0)
    for v in (b[:, 0], b[:, 1]):                 # the bounds themselves are valid
        np.testing.assert_allclose(fam.to_vector(fam.to_pattern(v)), v, atol=1e-9)


def test_family_dims_and_names():
    assert family("single_line").names == ("position", "rotation")
    assert family("double_line").dim == 3
    assert family("two_lines").dim == 4
    f = family("n_lines", n_lines=3)
    assert f.dim == 18
    assert f.names[:6] == ("line0.position", "line0.rotation", "line0.length",
                           "line0.width", "line0.color", "line0.opacity")
    assert f.names[6] == "line1.position"
    assert set(FAMILIES) == {"single_line", "double_line", "two_lines", "n_lines"}
    np.testing.assert_array_equal(family("double_line").bounds[2], [0, 100])


@pytest.mark.parametrize("name,n", FAMILY_CASES)
def test_dict_round_trip(name, n):
    fam = family(name, n_lines=n)
    b = fam.bounds
    v = np.random.default_rng(7).uniform(b[:, 0], b[:, 1])
    p = fam.to_pattern(v)
    d = json.loads(json.dumps(p.to_dict()))
    assert Pattern.from_dict(d) == p
    # lines alone give the same pattern back
    q = Pattern.from_dict({"family": d["family"], "lines": d["lines"]})
    assert np.allclose(q.parameters, p.parameters, atol=1e-9)
    assert all(a.close_to(b) for a, b in zip(q.lines, p.lines))
    # parameters alone too
    assert Pattern.from_dict({"family": d["family"], "parameters": d["parameters"]}) == p


@pytest.mark.parametrize("vector", [(0.0, 170.40025442726252, 0.0), (200.0, 33.0, 0.0),
                                    (188.21130388615467, 97.32182020015661, 100.0)])
def test_double_line_at_its_bounds_round_trips(vector):
    """Found by bench/fuzz.py: gap 0 came back as -9e-15 from the lines and was rejected."""
    fam = family("double_line")
    pattern = fam.to_pattern(list(vector))
    assert np.allclose(fam.to_vector(pattern), vector)
    assert Pattern.from_dict({"family": "double_line", "lines": pattern.to_dict()["lines"]})


def test_custom_and_empty_dict_round_trip():
    e = Pattern.empty()
    assert Pattern.from_dict(e.to_dict()) == e
    p = Pattern("custom", (Line(center_x_px=-20.0, center_y_px=30.0, rotation_deg=10.0),))
    assert Pattern.from_dict(json.loads(json.dumps(p.to_dict()))) == p


@pytest.mark.parametrize("fname,name", [("single_line.json", "single_line"),
                                        ("double_line.json", "double_line"),
                                        ("two_lines.json", "two_lines"),
                                        ("n_lines.json", "n_lines")])
def test_example_files_load_and_render(fname, name):
    p = load_pattern(PATTERN_DIR / fname)
    assert p.family == name
    a = render(p)[..., 3]
    assert (a > 0).sum() > 500
    assert (a == 0).sum() > 500                  # lines, not a filled canvas
    if name == "n_lines":
        assert len(p.lines) == 3
        assert len({ln.color for ln in p.lines}) > 1 and len({ln.opacity for ln in p.lines}) > 1


@pytest.mark.parametrize("name,n,periodic", [("single_line", None, (1,)),
                                             ("double_line", None, (1,)),
                                             ("two_lines", None, (1, 3)),
                                             ("n_lines", 2, (1, 7))])
def test_families_declare_rotation_periodic(name, n, periodic):
    """Each periodic dimension paints the same canvas at both ends of its bounds (its period
    is the bounds' width); every other dimension paints a different one at its two ends."""
    fam = family(name, n_lines=n)
    assert fam.periodic == periodic
    b = fam.bounds
    mid = b.mean(axis=1)
    # Width 10, as the fixed families: the mid width 25 puts an edge on pixel centres, where
    # the half-open edges of a line turned by 180 deg take the row on the other side.
    mid[[i for i, n in enumerate(fam.names) if n.endswith("width")]] = 10.0
    for i in range(fam.dim):
        lo, hi = mid.copy(), mid.copy()
        lo[i], hi[i] = b[i]
        same = np.array_equal(render(fam.to_pattern(lo)), render(fam.to_pattern(hi)))
        assert same == (i in periodic), fam.names[i]
