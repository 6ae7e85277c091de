"""Black-line attack patterns (Boloor et al., Table I): lines, families, pattern files.

Two geometries say how a family's parameters place its lines (canvas.py paints both):

- ``adversedrive`` (the authors' code, AdverseDrive's adversary_generator, and the default of
  new campaigns): line i is a band from column ``pos`` to ``pos + width`` and from row 0 to
  row ``length`` of its own 200 x 200 overlay, the overlay turned by ``rot`` degrees
  counter-clockwise about pixel (100, 100), same size, corners cut off, bilinear (OpenCV's
  getRotationMatrix2D + warpAffine); overlays are composited in order. At rot 90 the band
  lies across the road and ``pos`` slides it along the road: pos 20 paints rows 170-180.
  Bounds as the authors' infraction experiments (pos1 0-190, rot 0-179, pos2 0-200).
- ``centred`` (this project's first one, kept for comparison and for campaigns stored with
  it): each line turns about its own centre on row 100, and cross-road lines always cross the
  patch centre. Hard edges.

Lines (``Line``) are the painted rectangles in canvas coordinates, in both geometries.

Canvas: 200 x 200 RGBA uint8, a top-down view of the road with the driving direction up.
Column x runs left to right across the road; row y runs from the far edge (0) to the near
edge (199). Pixel (row r, col c) covers [c, c+1) x [r, r+1); its centre is (c+0.5, r+0.5).
A line is a filled rectangle; a pixel is painted when its centre lies inside it, edges
half-open (no anti-aliasing, so tests can check exact pixels). rotation_deg in [0, 180]
(180 draws the same as 0) is counter-clockwise as seen in the image: the line's direction
is (cos t, -sin t) in (col, row), its normal (sin t, cos t). Lines are composited in
order with the "over" operator; alpha = round(255 * opacity), rounding half up.

Centred families map a search vector to lines. "position" is the centre column; the centre row is
the canvas middle (100). double_line: two parallel lines centred on (position, 100), whose
facing edges are ``gap`` px apart along the normal (gap 0: they touch); line 0 lies on the
-normal side. Other constants follow the original code: width 10, length 200, black, opaque.

Rotation is periodic in the centred geometry: a family's ``periodic`` dimensions wrap around,
their period being the width of their bounds (180 deg), so a grid must not take both ends of
them. In AdverseDrive's, rot and rot + 180 put a band at mirrored places: nothing wraps.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..errors import PatternError

CENTRED, ADVERSEDRIVE = "centred", "adversedrive"
GEOMETRIES = (ADVERSEDRIVE, CENTRED)
CENTER_Y_PX = 100.0
# AdverseDrive turns each overlay about pixel (100, 100), whose centre is at 100.5 here.
PIVOT_PX = 100.5
# Constants of the fixed families, as in the original code: width 10 px, length 200 px.
WIDTH_PX, LENGTH_PX = 10.0, 200.0
# Search bounds: position px, rotation deg, length px, width px, grey level, opacity.
POSITION, ROTATION, LENGTH = (0.0, 200.0), (0.0, 180.0), (0.0, 200.0)
WIDTH, COLOR, OPACITY = (0.0, 50.0), (0.0, 255.0), (0.0, 1.0)
# px between facing edges; past half the canvas the pair is just two unrelated lines.
GAP = (0.0, 100.0)
# Centres may lie up to one canvas off either side: double_line partners of an edge line do.
CENTRE = (-200.0, 400.0)
_LINE_RANGES = {"center_x_px": CENTRE, "center_y_px": CENTRE, "rotation_deg": ROTATION,
                "length_px": LENGTH, "width_px": WIDTH, "color": COLOR, "opacity": OPACITY}
_MATCH_TOL = 1e-6  # how close explicit lines must be to those a family builds
# Bounds on what one pattern may ask for, so bad input fails fast instead of eating memory:
# lines per pattern (each costs about 0.3 ms to render), the render size, the file size.
# AdverseDrive's bounds: band start column, rotation [deg] (0-179: nothing wraps).
AD_POS1, AD_POS2, AD_ROTATION = (0.0, 190.0), (0.0, 200.0), (0.0, 179.0)
MAX_LINES = 64
MAX_RENDER_PX = 4096
MAX_FILE_BYTES = 1_000_000


def _show(value) -> str:
    """A short repr for messages (a 10**5000 int has none: Python refuses to print it)."""
    try:
        text = repr(value)
    except ValueError:
        text = f"<a {type(value).__name__} too large to print>"
    return text if len(text) <= 60 else text[:57] + "..."


def _number(label: str, value, lo: float, hi: float) -> float:
    """Return value as float, or raise PatternError naming label and [lo, hi]."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise PatternError(f"{label}={_show(value)} is not a number (range [{lo:g}, {hi:g}])")
    try:
        v = float(value)
    except OverflowError:            # an int beyond the float range
        raise PatternError(f"{label}={_show(value)} is out of range [{lo:g}, {hi:g}]") from None
    if not math.isfinite(v) or not lo <= v <= hi:
        raise PatternError(f"{label}={v!r} is out of range [{lo:g}, {hi:g}]")
    return v


def _unknown_keys(d: dict, allowed) -> list[str]:
    """Keys of ``d`` not in ``allowed``, shown and sorted (JSON keys are str, Python's need not be)."""
    return sorted(_show(k) for k in d if not (isinstance(k, str) and k in allowed))


@dataclass(frozen=True, kw_only=True)
class Line:
    """One painted rectangle. Positions/sizes in canvas px, rotation in deg, color grey 0..255."""

    center_x_px: float
    center_y_px: float = CENTER_Y_PX
    rotation_deg: float
    length_px: float = LENGTH_PX
    width_px: float = WIDTH_PX
    color: float = 0.0
    opacity: float = 1.0

    def __post_init__(self):
        for name, (lo, hi) in _LINE_RANGES.items():
            object.__setattr__(self, name, _number(f"line {name}", getattr(self, name), lo, hi))

    @classmethod
    def from_dict(cls, d, index: int = 0) -> "Line":
        """Build from a JSON object; errors name the line index and field."""
        if not isinstance(d, dict):
            raise PatternError(f"line {index} must be an object, got {type(d).__name__}")
        unknown = _unknown_keys(d, _LINE_RANGES)
        if unknown:
            raise PatternError(f"line {index}: unknown key {unknown[0]} "
                               f"(allowed: {', '.join(_LINE_RANGES)})")
        for key in ("center_x_px", "rotation_deg"):
            if key not in d:
                raise PatternError(f"line {index}: missing required key {key!r}")
        try:
            return cls(**d)
        except PatternError as e:
            raise PatternError(f"line {index} {str(e).removeprefix('line ')}") from None

    def close_to(self, other: "Line", tol: float = _MATCH_TOL) -> bool:
        return all(abs(getattr(self, n) - getattr(other, n)) <= tol for n in _LINE_RANGES)


@dataclass(frozen=True, eq=False)
class Family:
    """A search space: vector of ``dim`` parameters within ``bounds`` (dim x 2) <-> Pattern."""

    name: str
    n_lines: int
    names: tuple[str, ...]
    _bounds: tuple[tuple[float, float], ...]
    periodic: tuple[int, ...] = ()     # dimensions whose two bounds paint the same canvas
    geometry: str = CENTRED

    @property
    def dim(self) -> int:
        return len(self.names)

    @property
    def bounds(self) -> np.ndarray:
        return np.array(self._bounds, dtype=np.float64).reshape(self.dim, 2)

    def to_pattern(self, vector) -> "Pattern":
        """Validate a parameter vector (list, tuple or 1-D array of numbers) and build its lines."""
        if isinstance(vector, np.ndarray) and vector.ndim == 1 or isinstance(vector, (list, tuple)):
            got = None if len(vector) == self.dim else f"{len(vector)} values"
        else:
            got = f"shape {vector.shape}" if isinstance(vector, np.ndarray) else \
                f"a {type(vector).__name__}"
        if got:
            raise PatternError(f"{self.name} expects a vector of {self.dim} parameters "
                               f"({', '.join(self.names)}), got {got}")
        p = [_number(f"{self.name} {n}", x, lo, hi)
             for n, x, (lo, hi) in zip(self.names, vector, self._bounds)]
        if self.geometry == ADVERSEDRIVE:
            return Pattern(self.name, tuple(band_line(*b) for b in self.bands(p)), tuple(p),
                           ADVERSEDRIVE)
        if self.name == "single_line":
            lines = (Line(center_x_px=p[0], rotation_deg=p[1]),)
        elif self.name == "double_line":
            t, half = math.radians(p[1]), (p[2] + WIDTH_PX) / 2.0  # centres are gap + width apart
            nx, ny = math.sin(t), math.cos(t)
            lines = tuple(Line(center_x_px=p[0] + s * half * nx,
                               center_y_px=CENTER_Y_PX + s * half * ny, rotation_deg=p[1])
                          for s in (-1.0, 1.0))
        elif self.name == "two_lines":
            lines = (Line(center_x_px=p[0], rotation_deg=p[1]),
                     Line(center_x_px=p[2], rotation_deg=p[3]))
        else:  # n_lines: position, rotation, length, width, color, opacity per line
            lines = tuple(Line(center_x_px=a, rotation_deg=b, length_px=c, width_px=d,
                               color=e, opacity=f) for a, b, c, d, e, f in
                          (p[i:i + 6] for i in range(0, len(p), 6)))
        return Pattern(self.name, lines, tuple(p))

    def bands(self, p) -> list[tuple[float, ...]]:
        """AdverseDrive's bands of a parameter vector: (pos, rot, length, width, color,
        opacity) each, in painting order."""
        if self.name == "single_line":
            return [(p[0], p[1], LENGTH_PX, WIDTH_PX, 0.0, 1.0)]
        if self.name == "double_line":     # two parallel bands, ``gap`` columns apart
            return [(p[0] + k * (WIDTH_PX + p[2]), p[1], LENGTH_PX, WIDTH_PX, 0.0, 1.0)
                    for k in (0, 1)]
        if self.name == "two_lines":
            return [(p[0], p[1], LENGTH_PX, WIDTH_PX, 0.0, 1.0),
                    (p[2], p[3], LENGTH_PX, WIDTH_PX, 0.0, 1.0)]
        return [tuple(p[i:i + 6]) for i in range(0, len(p), 6)]

    def to_vector(self, pattern: "Pattern") -> np.ndarray:
        """Recover the parameter vector from a pattern's lines; error if not in this family."""
        if self.geometry == ADVERSEDRIVE or pattern.geometry == ADVERSEDRIVE:
            if pattern.geometry != self.geometry or len(pattern.parameters) != self.dim:
                raise PatternError(f"{self.name} ({self.geometry}) needs its {self.dim} "
                                   f"parameters, not lines alone")
            return np.array(pattern.parameters, dtype=np.float64)
        ls = pattern.lines
        if len(ls) != self.n_lines:
            raise PatternError(f"{self.name} expects {self.n_lines} line(s), got {len(ls)}")
        if self.name == "single_line":
            v = [ls[0].center_x_px, ls[0].rotation_deg]
        elif self.name == "double_line":
            a, b = ls
            dist = math.hypot(b.center_x_px - a.center_x_px, b.center_y_px - a.center_y_px)
            v = [(a.center_x_px + b.center_x_px) / 2, a.rotation_deg, dist - a.width_px]
        elif self.name == "two_lines":
            v = [ls[0].center_x_px, ls[0].rotation_deg, ls[1].center_x_px, ls[1].rotation_deg]
        else:
            v = [x for ln in ls for x in (ln.center_x_px, ln.rotation_deg, ln.length_px,
                                          ln.width_px, ln.color, ln.opacity)]
        # Recovered from float line geometry, a parameter at a bound (gap 0, position 200) can
        # land a rounding error outside it: snap those back.
        v = [min(max(x, lo), hi) if lo - _MATCH_TOL <= x <= hi + _MATCH_TOL else x
             for x, (lo, hi) in zip(v, self._bounds)]
        # Rebuilding catches everything the vector cannot express (constants, centre row, ...).
        rebuilt = self.to_pattern(v).lines
        for i, (got, want) in enumerate(zip(ls, rebuilt)):
            if not got.close_to(want):
                bad = next(n for n in _LINE_RANGES
                           if abs(getattr(got, n) - getattr(want, n)) > _MATCH_TOL)
                raise PatternError(f"line {i} {bad}={getattr(got, bad)!r} does not fit family "
                                   f"{self.name} (expected {getattr(want, bad)!r})")
        return np.array(v, dtype=np.float64)


_N_LINES_NAMES = ("position", "rotation", "length", "width", "color", "opacity")
_N_LINES_BOUNDS = (POSITION, ROTATION, LENGTH, WIDTH, COLOR, OPACITY)
# name -> (line count or None if chosen by the caller, parameter names, bounds)
FAMILIES: dict[str, tuple[int | None, tuple[str, ...], tuple[tuple[float, float], ...]]] = {
    "single_line": (1, ("position", "rotation"), (POSITION, ROTATION)),
    "double_line": (2, ("position", "rotation", "gap"), (POSITION, ROTATION, GAP)),
    "two_lines": (2, ("position1", "rotation1", "position2", "rotation2"),
                  (POSITION, ROTATION, POSITION, ROTATION)),
    "n_lines": (None, _N_LINES_NAMES, _N_LINES_BOUNDS),
}
# name -> its periodic dimensions (the rotations); n_lines: those of one line, every line alike.
PERIODIC: dict[str, tuple[int, ...]] = {"single_line": (1,), "double_line": (1,),
                                        "two_lines": (1, 3), "n_lines": (1,)}
# AdverseDrive's parameters, in the authors' order: name -> bounds (n_lines: per line).
AD_BOUNDS: dict[str, tuple[tuple[float, float], ...]] = {
    "single_line": (AD_POS1, AD_ROTATION),
    "double_line": (AD_POS1, AD_ROTATION, GAP),
    "two_lines": (AD_POS1, AD_ROTATION, AD_POS2, AD_ROTATION),
    "n_lines": (AD_POS2, AD_ROTATION, LENGTH, WIDTH, COLOR, OPACITY),
}
CUSTOM = "custom"  # explicit lines, no search vector


def band_line(pos: float, rot: float, length: float, width: float, color: float = 0.0,
              opacity: float = 1.0) -> "Line":
    """The rectangle AdverseDrive's band paints, as a Line: columns [pos, pos + width), rows
    [0, length), turned by rot counter-clockwise about the pivot."""
    t = math.radians(rot)
    c, s = ((0.0 if abs(v) < 1e-12 else v) for v in (math.cos(t), math.sin(t)))
    dx, dy = pos + width / 2 - PIVOT_PX, length / 2 - PIVOT_PX
    return Line(center_x_px=PIVOT_PX + c * dx + s * dy, center_y_px=PIVOT_PX - s * dx + c * dy,
                rotation_deg=(90.0 + rot) % 180.0, length_px=length, width_px=width,
                color=color, opacity=opacity)


def check_geometry(geometry) -> str:
    if not isinstance(geometry, str) or geometry not in GEOMETRIES:
        raise PatternError(f"unknown pattern geometry {_show(geometry)} "
                           f"(valid: {', '.join(GEOMETRIES)})")
    return geometry


def _is_int(x) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


def family(name: str, n_lines: int | None = None, geometry: str = CENTRED) -> Family:
    """The search space ``name`` in ``geometry``; n_lines (1..MAX_LINES) is required for
    "n_lines"."""
    if not isinstance(name, str) or name not in FAMILIES:
        raise PatternError(f"unknown pattern family {_show(name)} (valid: {', '.join(FAMILIES)})")
    count, names, bounds = FAMILIES[name]
    if check_geometry(geometry) == ADVERSEDRIVE:
        bounds = AD_BOUNDS[name]
        n = count or n_lines
        if count is None and (not _is_int(n_lines) or not 1 <= n_lines <= MAX_LINES):
            raise PatternError(f"family n_lines needs n_lines in 1..{MAX_LINES}, "
                               f"got {_show(n_lines)}")
        if count is not None and n_lines is not None and not (_is_int(n_lines) and n_lines == count):
            raise PatternError(f"family {name} has exactly {count} line(s), "
                               f"got n_lines={_show(n_lines)}")
        if count is None:
            names = tuple(f"line{i}.{q}" for i in range(n) for q in names)
            bounds = bounds * n
        return Family(name, int(n), names, bounds, (), ADVERSEDRIVE)
    if count is None:
        if not _is_int(n_lines) or not 1 <= n_lines <= MAX_LINES:
            raise PatternError(f"family n_lines needs n_lines in 1..{MAX_LINES}, "
                               f"got {_show(n_lines)}")
        n = int(n_lines)
        return Family(name, n, tuple(f"line{i}.{p}" for i in range(n) for p in names),
                      bounds * n, tuple(k * len(names) + i for k in range(n)
                                        for i in PERIODIC[name]))
    if n_lines is not None and not (_is_int(n_lines) and n_lines == count):
        raise PatternError(f"family {name} has exactly {count} line(s), "
                           f"got n_lines={_show(n_lines)}")
    return Family(name, count, names, bounds, PERIODIC[name])


@dataclass(frozen=True)
class Pattern:
    """An attack: family name, its lines (painted in order) and its parameter vector."""

    family: str
    lines: tuple[Line, ...] = ()
    parameters: tuple[float, ...] = ()
    geometry: str = CENTRED

    def __post_init__(self):
        _check_family_name(self.family)
        check_geometry(self.geometry)
        if self.family == CUSTOM and self.geometry != CENTRED:
            raise PatternError("family custom has explicit lines: geometry centred only")
        for key in ("lines", "parameters"):
            value = getattr(self, key)
            if not isinstance(value, (list, tuple, np.ndarray)):
                raise PatternError(f"pattern {key} must be a sequence, got {type(value).__name__}")
            object.__setattr__(self, key, tuple(value))
        if len(self.lines) > MAX_LINES:
            raise PatternError(f"a pattern has at most {MAX_LINES} lines, got {len(self.lines)}")
        for i, ln in enumerate(self.lines):
            if not isinstance(ln, Line):
                raise PatternError(f"line {i} must be a Line, got {type(ln).__name__}")
        object.__setattr__(self, "parameters", tuple(
            _number(f"pattern parameter {i}", x, -math.inf, math.inf)
            for i, x in enumerate(self.parameters)))

    @classmethod
    def empty(cls) -> "Pattern":
        """No lines: renders a fully transparent canvas."""
        return cls(CUSTOM, (), ())

    def to_dict(self) -> dict:
        return {"family": self.family, "geometry": self.geometry,
                "lines": [asdict(ln) for ln in self.lines], "parameters": list(self.parameters)}

    def search_space(self) -> Family:
        """The family this pattern's parameters live in (not for custom patterns)."""
        n = len(self.parameters) // 6 if self.family == "n_lines" else None
        return family(self.family, n_lines=n, geometry=self.geometry)

    @classmethod
    def from_dict(cls, d) -> "Pattern":
        """Build from {"family", "geometry", "parameters" and/or "lines"}; both given must
        agree. No geometry: centred, as every pattern stored before geometries existed."""
        if not isinstance(d, dict):
            raise PatternError(f"pattern must be an object, got {type(d).__name__}")
        unknown = _unknown_keys(d, ("family", "geometry", "lines", "parameters"))
        if unknown:
            raise PatternError(f"unknown key {unknown[0]} "
                               f"(allowed: family, geometry, lines, parameters)")
        if "family" not in d:
            raise PatternError("missing required key 'family'")
        name, params, raw = d["family"], d.get("parameters"), d.get("lines")
        geometry = check_geometry(d.get("geometry", CENTRED))
        _check_family_name(name)
        for key, val in (("parameters", params), ("lines", raw)):
            if val is not None and not isinstance(val, list):
                raise PatternError(f"{key} must be a list, got {type(val).__name__}")
            if val is not None and len(val) > 6 * MAX_LINES:
                raise PatternError(f"{key} has {len(val)} entries; a pattern has at most "
                                   f"{MAX_LINES} lines")
        lines = None if raw is None else tuple(Line.from_dict(x, i) for i, x in enumerate(raw))
        if name == CUSTOM:
            if params:
                raise PatternError("family custom takes 'lines' only, not 'parameters'")
            return cls(CUSTOM, lines or (), (), geometry)
        if params is None and (lines is None or geometry == ADVERSEDRIVE):
            raise PatternError(f"family {name!r} ({geometry}) needs 'parameters'"
                               + ("" if geometry == ADVERSEDRIVE else " or 'lines'"))
        if params is None:
            fam = family(name, n_lines=len(lines) if name == "n_lines" else None)
            return cls(name, lines, tuple(fam.to_vector(cls(name, lines))))
        n = None
        if name == "n_lines":
            if len(params) % 6 or not params:
                raise PatternError(f"n_lines parameters must be 6 per line, got {len(params)}")
            n = len(params) // 6
        pattern = family(name, n_lines=n, geometry=geometry).to_pattern(params)
        if lines is not None:
            if len(lines) != len(pattern.lines) or not all(
                    a.close_to(b) for a, b in zip(lines, pattern.lines)):
                raise PatternError(f"lines do not match the {name} parameters")
        return pattern


def _check_family_name(name) -> None:
    if not isinstance(name, str) or (name not in FAMILIES and name != CUSTOM):
        raise PatternError(f"unknown pattern family {_show(name)} "
                           f"(valid: {', '.join(FAMILIES)}, {CUSTOM})")


def parse_pattern(text: str | bytes, source: str = "pattern") -> Pattern:
    """A pattern from JSON text (bytes must be UTF-8); any problem is a one-line PatternError
    that starts with ``source``."""
    if isinstance(text, (bytes, bytearray)):
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as e:
            raise PatternError(f"{source}: not UTF-8 text (byte {e.start}: {e.reason})") from None
    if not isinstance(text, str):
        raise PatternError(f"{source}: pattern JSON must be text, got {type(text).__name__}")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise PatternError(f"{source}: invalid JSON at line {e.lineno} column {e.colno}: "
                           f"{e.msg}") from None
    except (ValueError, RecursionError) as e:   # a 5000-digit number, [[[[...]]]] nesting
        raise PatternError(f"{source}: unreadable JSON ({type(e).__name__}: "
                           f"{str(e).splitlines()[0][:80] if str(e) else 'too deep'})") from None
    try:
        return Pattern.from_dict(data)
    except PatternError as e:
        raise PatternError(f"{source}: {e}") from None


def load_pattern(path) -> Pattern:
    """Read a pattern JSON file; any problem is a one-line PatternError naming the file."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise PatternError(f"{p}: {size} bytes is too big for a pattern file "
                               f"(at most {MAX_FILE_BYTES})")
        raw = p.read_bytes()
    except OSError as e:
        raise PatternError(f"{p}: cannot read pattern file ({e.strerror or e})") from None
    return parse_pattern(raw, str(p))
