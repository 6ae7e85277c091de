"""AdverseDrive's line geometry (patterns/families.py, canvas.py) against an independent
drawing of the authors' rule: each band a filled block of its own 200 x 200 overlay (columns
pos .. pos + width, rows 0 .. length), the overlay turned by rot degrees counter-clockwise
about pixel (100, 100) with OpenCV's rotation matrix, sampled bilinearly with zeros outside,
the overlays composited in order."""
import json
import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from adverse_ros.errors import PatternError
from adverse_ros.patterns.canvas import render
from adverse_ros.patterns.families import (ADVERSEDRIVE, CENTRED, Pattern, family, load_pattern,
                                           parse_pattern)

REPO = Path(__file__).resolve().parents[1]
N = 200


def overlay(pos, length, width):
    """The band's overlay, pixel by pixel: painted where the pixel centre is in the band."""
    ov = np.zeros((N, N))
    cols = [c for c in range(N) if pos <= c + 0.5 < pos + width]
    rows = [r for r in range(N) if r + 0.5 < length]
    ov[np.ix_(rows, cols)] = 1.0
    return ov


def rotation_matrix(rot):
    """cv2.getRotationMatrix2D((100, 100), rot, 1) written out: src -> dst, pixel indices."""
    a, b = math.cos(math.radians(rot)), math.sin(math.radians(rot))
    return np.array([[a, b, (1 - a) * 100 - b * 100], [-b, a, b * 100 + (1 - a) * 100]])


def turned(ov, rot):
    """warpAffine's rule: each dst pixel samples src at the inverse map of its index."""
    m = np.vstack([rotation_matrix(rot), [0, 0, 1]])
    inv = np.linalg.inv(m)
    ys, xs = np.mgrid[0:N, 0:N].astype(np.float64)
    u = inv[0, 0] * xs + inv[0, 1] * ys + inv[0, 2]
    v = inv[1, 0] * xs + inv[1, 1] * ys + inv[1, 2]
    return map_coordinates(ov, [v, u], order=1, mode="grid-constant", cval=0.0)


def drawn(bands):
    """bands: (pos, rot, length, width, grey, opacity) -> the RGBA canvas, composited 'over'."""
    alpha, grey = np.zeros((N, N)), np.zeros((N, N))
    for pos, rot, length, width, color, opacity in bands:
        a = opacity * turned(overlay(pos, length, width), rot)
        grey = color * a + grey * (1 - a)
        alpha = a + alpha * (1 - a)
    out = np.zeros((N, N, 4), np.uint8)
    out[..., 3] = np.floor(255 * alpha + 0.5)
    painted = out[..., 3] > 0
    out[..., :3] = np.clip(np.where(painted, np.floor(grey / np.where(painted, alpha, 1) + 0.5),
                                    0), 0, 255)[..., None]
    return out


def bands_of(name, p):
    """The authors' bands of a parameter vector, written from the rule, not from the code."""
    black = (200.0, 10.0, 0.0, 1.0)
    if name == "single_line":
        return [(p[0], p[1], *black)]
    if name == "double_line":
        return [(p[0], p[1], *black), (p[0] + 10 + p[2], p[1], *black)]
    if name == "two_lines":
        return [(p[0], p[1], *black), (p[2], p[3], *black)]
    return [tuple(p[i:i + 6]) for i in range(0, len(p), 6)]


@pytest.mark.parametrize("name", ["single_line", "double_line", "two_lines", "n_lines"])
def test_canvas_equals_an_independent_drawing_of_the_rule(name):
    fam = family(name, n_lines=3 if name == "n_lines" else None, geometry=ADVERSEDRIVE)
    rng = np.random.default_rng(hash(name) % 2**32)
    lo, hi = fam.bounds.T
    for _ in range(200):
        p = lo + rng.random(fam.dim) * (hi - lo)
        got = render(fam.to_pattern(p))
        want = drawn(bands_of(name, p))
        assert np.array_equal(got, want), (name, p, np.abs(got.astype(int) - want).max())


def test_whole_number_parameters_match_the_authors_slicing():
    """Integer pos, rot 0: the band is exactly columns pos .. pos + 9, every row, opaque."""
    canvas = render(family("single_line", geometry=ADVERSEDRIVE).to_pattern([37, 0]))
    painted = canvas[..., 3] == 255
    assert painted.sum() == 10 * N
    assert set(np.nonzero(painted.any(axis=0))[0]) == set(range(37, 47))
    assert canvas[..., 3][~painted].max() == 0


def test_a_cross_road_line_moves_along_the_road_with_pos():
    """At rot 90 the band lies across the road (full width) and pos moves its rows: pos 20
    near the near edge (rows 171-180), pos 100 at the middle, 80 rows further."""
    fam = family("single_line", geometry=ADVERSEDRIVE)
    rows = {}
    for pos in (20, 100):
        full = render(fam.to_pattern([pos, 90]))[..., 3] == 255
        rows[pos] = np.nonzero(full.all(axis=1))[0]
    assert list(rows[20]) == list(range(171, 181))
    assert list(rows[100]) == [r - 80 for r in rows[20]]
    # The centred geometry keeps every rotation through the patch centre (row 100).
    centred = render(family("single_line").to_pattern([20, 0]))[..., 3] == 255
    assert list(np.nonzero(centred.any(axis=1))[0]) == list(range(95, 105))


def test_opencv_itself_draws_the_same_canvas_within_its_fixed_point_rounding():
    """cv2.warpAffine (bilinear, 1/32-pixel fixed point) on the same overlays."""
    fam = family("two_lines", geometry=ADVERSEDRIVE)
    rng = np.random.default_rng(7)
    lo, hi = fam.bounds.T
    for _ in range(20):
        p = lo + rng.random(4) * (hi - lo)
        alpha = np.zeros((N, N))
        for pos, rot, length, width, _, _ in bands_of("two_lines", p):
            ov = (overlay(pos, length, width) * 255).astype(np.uint8)
            m = cv2.getRotationMatrix2D((100, 100), float(rot), 1.0)
            a = cv2.warpAffine(ov, m, (N, N), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=0) / 255.0
            alpha = a + alpha * (1 - a)
        ours = render(fam.to_pattern(p))[..., 3].astype(float)
        diff = np.abs(ours - np.floor(255 * alpha + 0.5))
        assert diff.max() <= 12 and diff.mean() < 0.5, (p, diff.max(), diff.mean())


def test_bounds_are_the_authors():
    two = family("two_lines", geometry=ADVERSEDRIVE)
    assert two.names == ("position1", "rotation1", "position2", "rotation2")
    assert two.bounds.tolist() == [[0, 190], [0, 179], [0, 200], [0, 179]]
    assert two.periodic == ()                 # rot and rot + 180 paint mirrored bands
    with pytest.raises(PatternError, match=r"position1=195.0 is out of range \[0, 190\]"):
        two.to_pattern([195, 0, 0, 0])


def test_a_pattern_file_names_its_geometry_and_old_ones_read_as_centred(tmp_path):
    text = json.dumps({"family": "two_lines", "geometry": "adversedrive",
                       "parameters": [20, 90, 150, 85]})
    p = parse_pattern(text)
    assert p.geometry == ADVERSEDRIVE and p.parameters == (20, 90, 150, 85)
    assert Pattern.from_dict(p.to_dict()) == p                       # round trip
    old = parse_pattern('{"family": "two_lines", "parameters": [20, 90, 150, 85]}')
    assert old.geometry == CENTRED
    assert not np.array_equal(render(old), render(p))
    with pytest.raises(PatternError, match="unknown pattern geometry 'carla'"):
        parse_pattern('{"family": "single_line", "geometry": "carla", "parameters": [1, 2]}')
    with pytest.raises(PatternError, match="needs 'parameters'"):
        parse_pattern(json.dumps({"family": "single_line", "geometry": "adversedrive",
                                  "lines": p.to_dict()["lines"][:1]}))


def test_shipped_pattern_files_load():
    for f in sorted((REPO / "patterns").glob("*.json")):
        assert render(load_pattern(f))[..., 3].any(), f.name


def test_pattern_command_writes_the_canvas(tmp_path):
    src = tmp_path / "p.json"
    src.write_text(json.dumps({"family": "two_lines", "geometry": "adversedrive",
                               "parameters": [20, 90, 150, 85]}))
    out = tmp_path / "canvas.png"
    r = subprocess.run([sys.executable, "run_graph.py", "pattern", str(src), "--out", str(out)],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-800:]
    png = cv2.imread(str(out), cv2.IMREAD_UNCHANGED)
    want = render(load_pattern(src))
    assert png.shape == (N, N, 4)
    assert np.array_equal(png[..., [2, 1, 0, 3]], want)               # BGRA on disk
    bad = tmp_path / "bad.json"
    bad.write_text('{"family": "two_lines", "geometry": "adversedrive", "parameters": [999, 0, 0, 0]}')
    r = subprocess.run([sys.executable, "run_graph.py", "pattern", str(bad), "--out", str(out)],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "position1=999.0 is out of range [0, 190]" in r.stderr
    assert "Traceback" not in r.stderr
