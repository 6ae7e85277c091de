"""Generated bad (and good) input for the fuzz tests and bench/fuzz.py: hypothesis strategies
for pattern dicts, pattern JSON text, family vectors and canvases, and the bag mutations
(truncation, flipped bytes, a wrong MCAP profile, another project's message types).

Each ``*_case`` function runs one input through the public API and returns "accepted" or
"rejected"; a rejection must be one of the project's own errors with a one-line message,
and an accepted pattern must render a 200 x 200 x 4 uint8 canvas. Anything else escapes.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from mcap.writer import Writer

from adverse_ros.errors import AdverseError
from adverse_ros.patterns.families import CUSTOM, FAMILIES, Pattern, family, parse_pattern
from adverse_ros.patterns.canvas import canvas_alpha_composite, render

LINE_KEYS = ("center_x_px", "center_y_px", "rotation_deg", "length_px", "width_px", "color",
             "opacity")
HUGE = 10 ** 400                                  # no float holds it, and repr() refuses it

# -------------------------------------------------------------------------- values
def mostly(good, bad, odds: int = 3):
    """``good`` ``odds`` times in ``odds + 1``, else ``bad`` (st.one_of would flatten nested
    alternatives into one uniform choice, and junk has many)."""
    return st.integers(0, odds).flatmap(lambda k: good if k else bad)


junk = st.one_of(st.none(), st.booleans(), st.text(max_size=6), st.binary(max_size=4),
                 st.just(HUGE), st.just(-HUGE), st.complex_numbers(max_magnitude=10),
                 st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=3),
                                                                        st.integers(), max_size=2))
any_number = st.one_of(st.floats(), st.integers(-10 ** 30, 10 ** 30))
near_range = st.floats(-20.0, 420.0)              # mostly inside the bounds, sometimes not
value = mostly(near_range, st.one_of(any_number, junk))


def _inside(draw, name, n) -> list[float]:
    """A parameter vector for family ``name`` (any count if it has no valid one), each value
    within its bounds, or (one time in four) within them widened by 10 %."""
    try:
        bounds = family(name, n if name == "n_lines" else None).bounds
    except AdverseError:                  # a bad name or count: any vector will do
        bounds = np.array([[0.0, 200.0]] * draw(st.integers(0, 8))).reshape(-1, 2)
    margin = 0.1 * (bounds[:, 1] - bounds[:, 0]) * (draw(st.integers(0, 3)) == 0)
    return [draw(st.floats(float(lo), float(hi)))
            for lo, hi in zip(bounds[:, 0] - margin, bounds[:, 1] + margin)]


family_names = st.sampled_from(tuple(FAMILIES))
names = mostly(family_names, st.one_of(junk, st.text(max_size=12)))
bad_counts = st.one_of(st.integers(-2, 70), junk)


@st.composite
def family_vector(draw):
    """(family name, n_lines, parameter vector): mostly in bounds, sometimes not at all."""
    name = draw(names)
    n = draw(mostly(st.integers(1, 4) if name == "n_lines" else st.none(), bad_counts))
    inside = _inside(draw, name, n)
    vector = draw(mostly(
        st.sampled_from([inside, tuple(inside), np.array(inside), np.array(inside, dtype=object)]),
        st.one_of(st.lists(value, max_size=len(inside) + 2), junk,
                  hnp.arrays(st.sampled_from([np.float64, np.int32, np.bool_, np.complex64]),
                             hnp.array_shapes(min_dims=0, max_dims=2, max_side=8)))))
    return name, n, vector


def line_dict():
    """A line object: mostly the known keys with values near their ranges."""
    good = st.floats(0.0, 50.0)
    known = st.fixed_dictionaries({"center_x_px": near_range, "rotation_deg": st.floats(0, 180)},
                                  optional={k: mostly(good, value) for k in LINE_KEYS
                                            if k not in ("center_x_px", "rotation_deg")})
    other = st.dictionaries(st.one_of(st.sampled_from(LINE_KEYS + ("colour",)), st.integers(),
                                      st.text(max_size=3)), value, max_size=4)
    return mostly(known, st.one_of(other, junk))


@st.composite
def pattern_dict(draw):
    """A pattern document: often a good one (a family and its parameters, perhaps with the
    lines they make), else one with the usual mistakes, else not a document at all."""
    mode = draw(st.integers(0, 9))
    name = draw(st.sampled_from(tuple(FAMILIES)))
    n = draw(st.integers(1, 4)) if name == "n_lines" else None
    if mode < 4:
        d = {"family": name, "parameters": _inside(draw, name, n)}
        if mode == 0:                     # the same pattern given by its lines as well
            try:
                d["lines"] = family(name, n).to_pattern(d["parameters"]).to_dict()["lines"]
            except AdverseError:
                pass
        elif mode == 1:                   # by its lines alone
            d = {"family": name, "lines": [draw(line_dict()) for _ in range(draw(st.integers(0, 3)))]}
        return d
    if mode == 9:
        return draw(junk)
    d = {"family": draw(mostly(st.sampled_from([name, CUSTOM]), names, 1))}
    if draw(st.booleans()):
        d["parameters"] = draw(st.one_of(st.lists(value, max_size=14), junk))
    if draw(st.booleans()):
        d["lines"] = draw(st.one_of(st.lists(line_dict(), max_size=4), junk))
    if draw(st.integers(0, 4)) == 0:
        d[draw(st.one_of(st.text(max_size=5), st.integers()))] = draw(value)
    return d


@st.composite
def pattern_text(draw):
    """JSON text (str or bytes): dumped documents, cut or spliced, random text, non-UTF-8."""
    try:
        text = json.dumps(draw(pattern_dict()))
    except (TypeError, ValueError):       # bytes, complex, HUGE keys: not JSON at all
        text = draw(st.text(max_size=40))
    cut = draw(st.integers(0, len(text)))
    return draw(mostly(st.sampled_from([text, text.encode("utf-8")]), st.one_of(
        st.just(text[:cut]), st.just(text[:cut] + draw(st.text(max_size=3)) + text[cut:]),
        st.text(max_size=60), st.binary(max_size=60), st.just(text.encode("utf-16")),
        st.just("[" * 5000 + "]" * 5000),
        st.just('{"family": "single_line", "parameters": [' + "9" * 5000 + ", 1]}")), 1))


@st.composite
def canvas_pair(draw):
    """(base, canvas) arrays of any dtype and shape, often the right ones."""
    h, w = draw(st.integers(0, 12)), draw(st.integers(0, 12))

    def array(channels):
        shape = draw(mostly(st.just((h, w, channels)), hnp.array_shapes(min_dims=0, max_dims=4,
                                                                          max_side=6)))
        dtype = draw(mostly(st.just(np.uint8), st.sampled_from([np.float32, np.int16, np.bool_])))
        return draw(hnp.arrays(dtype, shape))
    return draw(mostly(st.just(array(3)), junk)), draw(mostly(st.just(array(4)), junk))


# -------------------------------------------------------------------------- outcomes
def _ours(fn):
    """('accepted', result) or ('rejected', None) for one of our one-line errors."""
    try:
        return "accepted", fn()
    except AdverseError as err:
        message = str(err)
        assert message.strip() and "\n" not in message, f"not one line: {message!r}"
        return "rejected", None


def _renders(pattern: Pattern) -> None:
    canvas = render(pattern)
    assert canvas.shape == (200, 200, 4) and canvas.dtype == np.uint8


def dict_case(d) -> str:
    kind, pattern = _ours(lambda: Pattern.from_dict(d))
    if kind == "accepted":
        _renders(pattern)
        again = Pattern.from_dict(pattern.to_dict())              # and it round-trips
        assert again.family == pattern.family and len(again.lines) == len(pattern.lines)
        assert all(a.close_to(b) for a, b in zip(again.lines, pattern.lines))
    return kind


def text_case(text) -> str:
    kind, pattern = _ours(lambda: parse_pattern(text, "fuzz"))
    if kind == "accepted":
        _renders(pattern)
    return kind


def vector_case(args) -> str:
    name, n, vector = args
    kind, pattern = _ours(lambda: family(name, n).to_pattern(vector))
    if kind == "accepted":
        _renders(pattern)
        assert np.allclose(family(name, n).to_vector(pattern), np.asarray(vector, dtype=float))
    return kind


def canvas_case(pair) -> str:
    base, canvas = pair
    kind, out = _ours(lambda: canvas_alpha_composite(base, canvas))
    if kind == "accepted":
        assert out.shape == base.shape and out.dtype == np.uint8
    return kind


PATTERN_CASES = {"pattern dicts": (pattern_dict(), dict_case),
                 "JSON text": (pattern_text(), text_case),
                 "family vectors": (family_vector(), vector_case),
                 "canvases": (canvas_pair(), canvas_case)}


# -------------------------------------------------------------------------- bags
def truncated(data: bytes, at: int) -> bytes:
    return data[:at]


def flipped(data: bytes, flips: list[tuple[int, int]]) -> bytes:
    """``data`` with bit ``bit`` of byte ``pos % len`` flipped, for each (pos, bit)."""
    out = bytearray(data)
    for pos, bit in flips:
        out[pos % len(out)] ^= 1 << bit
    return bytes(out)


def write_plain_mcap(path: Path, profile: str, schema: tuple[str, str, bytes],
                     topics: list[str], payload: bytes = b"\x00\x01\x00\x00" + b"\x00" * 8) -> Path:
    """A well-formed MCAP that is not one of our bags: any profile, any schema
    (name, encoding, definition), a few messages on each of ``topics``."""
    with open(path, "wb") as f:
        w = Writer(f, enable_data_crcs=True)
        w.start(profile=profile, library="someone-else")
        sid = w.register_schema(name=schema[0], encoding=schema[1], data=schema[2])
        for k, topic in enumerate(topics):
            cid = w.register_channel(topic=topic, message_encoding="cdr", schema_id=sid)
            for i in range(3):
                t = 10 ** 9 + (10 * i + k) * 10 ** 6
                w.add_message(cid, log_time=t, data=payload, publish_time=t)
        w.finish()
    return path


FOREIGN = ("other_robot_msgs/msg/Thing", "ros2msg", b"int32 a\nfloat64 b\n")
FOREIGN_TOPICS = ["/ego/camera/image_raw", "/ego/odom", "/ego/route_command", "/thing"]


def wrong_profile_bag(path: Path) -> Path:
    """A ROS 1 profile MCAP."""
    return write_plain_mcap(path, "ros1", ("std_msgs/Int32", "ros1msg", b"int32 data\n"),
                            ["/ego/camera/image_raw"])


def foreign_types_bag(path: Path) -> Path:
    """A valid ROS 2 bag of another project: its own message type on our topic names."""
    return write_plain_mcap(path, "ros2", FOREIGN, FOREIGN_TOPICS)


def rewrite_with_crcs(src: Path, dst: Path) -> Path:
    """``src`` written again by EpisodeWriter (same messages, schemas, metadata), so that
    it carries the data-section CRCs of today's bags."""
    from mcap.reader import SeekingReader

    from adverse_ros.recording.bags import EpisodeWriter, read_episode

    ep = read_episode(src)
    with open(src, "rb") as f:
        summary = SeekingReader(f).get_summary()
    schemas = {s.name: s.data.decode("utf-8") for s in summary.schemas.values()}
    with EpisodeWriter(dst, ep.metadata) as w:
        for topic, msgtype in ep.topics.items():
            w.add_topic(topic, msgtype, schemas[msgtype])
        for topic, _, log_ns, raw in ep.messages():
            w.write(topic, log_ns, raw)
    return dst


def bag_mutant(size: int):
    """('truncated', at) or ('flipped', [(pos, bit), ...] distinct) for a file of ``size`` bytes."""
    return st.one_of(st.tuples(st.just("truncated"), st.integers(0, size - 1)),
                     st.tuples(st.just("flipped"), st.lists(st.tuples(st.integers(0, size - 1),
                                                                      st.integers(0, 7)),
                                                            min_size=1, max_size=8, unique=True)))


def mutate(data: bytes, mutant) -> bytes:
    kind, arg = mutant
    return truncated(data, arg) if kind == "truncated" else flipped(data, arg)


CLI_COMMANDS = (("replay", "{bag}", "--max", "--discovery", "0"),
                ("redrive", "{bag}", "--driver", "expert", "--out", "{out}/redrive.png"),
                ("rerun", "{bag}", "--driver", "expert", "--out", "{out}/rerun"))


def cli_case(argv: list[str]) -> tuple[int, str]:
    """run_graph.py's main in this process: (exit status, what it printed on stderr)."""
    import contextlib
    import io
    import signal

    from cli import main

    err, old = io.StringIO(), signal.getsignal(signal.SIGTERM)
    try:
        with contextlib.redirect_stderr(err):
            code = main(argv)
    finally:
        signal.signal(signal.SIGTERM, old)
    return code, err.getvalue()
