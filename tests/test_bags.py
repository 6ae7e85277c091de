"""Episode bags: rosbag2-compatible MCAP written from rclpy CDR bytes, read back three ways."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import rclpy.serialization as rclpy_ser
from adverse_msgs.msg import VehicleControl
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from std_msgs.msg import String

from adverse_ros.recording import bags as bags
from adverse_ros.recording.bags import (EpisodeWriter, list_episodes, message_definition,
                                        read_episode, validate_bag)
from adverse_ros.errors import BagError

ROOT = Path(__file__).resolve().parents[1]
META = {"scenario": "straight_1", "town": "town01", "weather": "clear", "seed": "7",
        "driver": "cil", "pattern": '{"family": "single_line", "parameters": [10.0, 45.0]}',
        "objective": "steer_deviation"}


pytestmark = pytest.mark.usefixtures("time_guard")


def vehicle_control_cdr(stamp_ns: int, steer: float, via: str = "rclpy") -> bytes:
    """A real adverse_msgs/VehicleControl, serialized by rclpy from the built package
    (via="rclpy"), or by rosbags from the .msg definition alone (via="rosbags")."""
    sec, nsec = divmod(stamp_ns, 10**9)
    if via == "rclpy":
        m = VehicleControl(throttle=0.5, steer=steer, brake=0.0)
        m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = sec, nsec, "ego"
        return rclpy_ser.serialize_message(m)
    assert via == "rosbags", via
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    ts = get_typestore(Stores.EMPTY)
    ts.register(get_types_from_msg(message_definition("adverse_msgs/msg/VehicleControl"),
                                   "adverse_msgs/msg/VehicleControl"))
    T = ts.types
    hdr = T["std_msgs/msg/Header"](T["builtin_interfaces/msg/Time"](sec, nsec), "ego")
    msg = T["adverse_msgs/msg/VehicleControl"](hdr, 0.5, steer, 0.0, False, False)
    return bytes(ts.serialize_cdr(msg, "adverse_msgs/msg/VehicleControl"))


def test_custom_cdr_from_definition_matches_rclpy():
    t = 1_234_567_890
    assert vehicle_control_cdr(t, 0.25, "rosbags") == vehicle_control_cdr(t, 0.25, "rclpy")


def make_messages(n: int = 5) -> list[tuple[str, str, int, bytes]]:
    out = []
    for k in range(n):
        t = 10**9 + k * 10**8
        sec, nsec = divmod(t, 10**9)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = sec, nsec
        img = Image(height=3, width=4, encoding="rgb8", step=12, data=bytes(range(k, k + 36)))
        img.header.stamp.sec, img.header.stamp.nanosec = sec, nsec
        odom = Odometry(child_frame_id="base_link")
        odom.header.frame_id = "map"
        odom.pose.pose.position.x = float(k)
        odom.twist.twist.linear.x = 2.5
        ser = rclpy_ser.serialize_message
        out += [("/clock", "rosgraph_msgs/msg/Clock", t, ser(clock)),
                ("/ego/camera/image_raw", "sensor_msgs/msg/Image", t + 1, ser(img)),
                ("/ego/odom", "nav_msgs/msg/Odometry", t + 2, ser(odom)),
                ("/ego/control", "adverse_msgs/msg/VehicleControl", t + 3,
                 vehicle_control_cdr(t, -0.1 * k))]
    out.append(("/chatter", "std_msgs/msg/String", 2 * 10**9, ser(String(data="done"))))
    return out


def write_bag(path: Path, msgs) -> Path:
    with EpisodeWriter(path, META) as w:
        for topic, msgtype, _, _ in msgs:
            w.add_topic(topic, msgtype)
        for topic, _, t, raw in msgs:
            w.write(topic, t, raw)
    return path


@pytest.fixture(scope="module")
def msgs():
    return make_messages()


@pytest.fixture
def bag(tmp_path, msgs):
    return write_bag(tmp_path / "ep_0000.mcap", msgs)


def test_anyreader_reads_plain_mcap(bag, msgs):
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {m[0]: m[1] for m in msgs}
        assert {t: i.msgcount for t, i in reader.topics.items()} == {
            "/clock": 5, "/ego/camera/image_raw": 5, "/ego/odom": 5, "/ego/control": 5,
            "/chatter": 1}
        got = [(c.topic, t, raw) for c, t, raw in reader.messages()]
        assert got == [(m[0], m[2], m[3]) for m in msgs]  # log-time order, bytes identical
        decoded = {}
        for c, t, raw in reader.messages():
            decoded.setdefault(c.topic, []).append(reader.deserialize(raw, c.msgtype))
    img = decoded["/ego/camera/image_raw"][2]
    assert (img.width, img.height, img.encoding) == (4, 3, "rgb8")
    assert np.array_equal(img.data, np.arange(2, 38, dtype=np.uint8))
    assert decoded["/ego/odom"][3].pose.pose.position.x == 3.0
    assert decoded["/ego/odom"][3].child_frame_id == "base_link"
    assert decoded["/clock"][1].clock.nanosec == 10**8
    ctl = decoded["/ego/control"][4]
    assert ctl.steer == pytest.approx(-0.4) and ctl.throttle == 0.5
    assert ctl.header.frame_id == "ego" and ctl.header.stamp.sec == 1
    assert decoded["/chatter"][0].data == "done"


def test_mcap_library_reads_it(bag, msgs):
    from mcap.reader import make_reader

    with open(bag, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert {s.name for s in summary.schemas.values()} == {m[1] for m in msgs}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["adverse_ros.episode"] == META
        assert sum(1 for _ in reader.iter_messages()) == len(msgs)
    from mcap_ros2.decoder import DecoderFactory  # parses ros2msg schemas as Foxglove does

    with open(bag, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        got = {ch.topic: m for _, ch, _, m in reader.iter_decoded_messages()}
    assert got["/ego/control"].steer == pytest.approx(-0.4)
    assert got["/ego/odom"].pose.pose.position.x == 4.0 and got["/chatter"].data == "done"


def test_read_episode_round_trip(bag, msgs):
    ep = read_episode(bag)
    assert ep.metadata == META
    assert ep.topics == {m[0]: m[1] for m in msgs}
    assert ep.counts["/ego/control"] == 5 and ep.counts["/chatter"] == 1
    assert list(ep.messages()) == msgs
    assert [m[2] for m in ep.messages(["/ego/odom"])] == [m[2] for m in msgs
                                                          if m[0] == "/ego/odom"]
    # rclpy decodes the raw bytes back too
    raw = next(m[3] for m in ep.messages(["/ego/odom"]))
    assert rclpy_ser.deserialize_message(raw, Odometry).child_frame_id == "base_link"
    steer = [msg.steer for _, _, _, msg in ep.decoded(["/ego/control"])]
    assert steer == pytest.approx([0.0, -0.1, -0.2, -0.3, -0.4])
    assert validate_bag(bag, ["/clock", "/ego/control"], decode=True).counts == ep.counts


def test_decoded_reads_what_anyreader_reads_message_for_message(bag, msgs):
    from rosbags.highlevel import AnyReader

    ours = list(read_episode(bag).decoded())
    with AnyReader([bag]) as reader:
        theirs = [(c.topic, c.msgtype, t, reader.deserialize(raw, c.msgtype))
                  for c, t, raw in reader.messages()]
        assert [m[:3] for m in ours] == [m[:3] for m in theirs]
        # Field for field, through one serializer (rclpy's CDR padding bytes are not zeroed).
        enc = reader.typestore.serialize_cdr
        for (_, msgtype, _, obj), (_, _, _, their) in zip(ours, theirs):
            assert bytes(enc(obj, msgtype)) == bytes(enc(their, msgtype)), msgtype


def test_decoded_takes_each_bags_own_definition_of_a_type_name(tmp_path):
    """Two bags define test_pkg/msg/Thing apart (a type changed between versions): the
    decoder cached per process must not read the second by the first's fields."""
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    got = []
    for i, definition in enumerate(("int32 a\n", "float64 a\nint32 b\n")):
        ts = get_typestore(Stores.EMPTY)
        ts.register(get_types_from_msg(definition, "test_pkg/msg/Thing"))
        fields = (7,) if i == 0 else (2.5, 9)
        raw = bytes(ts.serialize_cdr(ts.types["test_pkg/msg/Thing"](*fields),
                                     "test_pkg/msg/Thing"))
        with EpisodeWriter(tmp_path / f"v{i}.mcap") as w:
            w.add_topic("/thing", "test_pkg/msg/Thing", definition)
            w.write("/thing", 1, raw)
        got += [m for _, _, _, m in read_episode(tmp_path / f"v{i}.mcap").decoded()]
    assert got[0].a == 7 and (got[1].a, got[1].b) == (2.5, 9)


def test_metadata_values_are_strings_and_extendable(tmp_path, msgs):
    with EpisodeWriter(tmp_path / "a.mcap", {"seed": 3}) as w:
        w.metadata["termination"] = "goal"
        w.add_topic("/chatter", "std_msgs/msg/String")
        w.write("/chatter", 5, msgs[-1][3])
    assert read_episode(tmp_path / "a.mcap").metadata == {"seed": "3", "termination": "goal"}


def test_atomic_on_exception(tmp_path, msgs):
    path = tmp_path / "ep.mcap"
    with pytest.raises(RuntimeError):
        with EpisodeWriter(path, META) as w:
            w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
            w.write("/clock", 1, msgs[0][3])
            assert w.partial.exists() and not path.exists()
            raise RuntimeError("sim died")
    assert not path.exists() and not (tmp_path / "ep.mcap.partial").exists()
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(BagError, match="aborted"):
        w.close()  # an aborted recording never turns into a good bag later


def test_close_without_with_and_no_overwrite(tmp_path, msgs):
    w = EpisodeWriter(tmp_path / "ep.mcap", META)
    w.add_topic("/chatter", "std_msgs/String")
    w.write("/chatter", 1, msgs[-1][3])
    assert w.close() == tmp_path / "ep.mcap" and w.close() == tmp_path / "ep.mcap"
    w.abort()  # no-op once finished: the good bag stays
    assert read_episode(tmp_path / "ep.mcap").counts == {"/chatter": 1}
    with pytest.raises(BagError, match="already exists"):
        EpisodeWriter(tmp_path / "ep.mcap", META)
    with pytest.raises(BagError, match="closed"):
        w.write("/chatter", 2, b"")
    with pytest.raises(BagError, match="end in .mcap"):
        EpisodeWriter(tmp_path / "ep.db3", META)


def test_writer_rejects_unknown_topic_and_type_clash(tmp_path):
    with EpisodeWriter(tmp_path / "ep.mcap") as w:
        w.add_topic("/a", "std_msgs/msg/String")
        with pytest.raises(BagError, match="not registered"):
            w.write("/b", 1, b"")
        with pytest.raises(BagError, match="already registered"):
            w.add_topic("/a", "std_msgs/msg/Bool")


def test_validate_missing_and_not_mcap(tmp_path):
    with pytest.raises(BagError, match="not found"):
        validate_bag(tmp_path / "nope.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"SQLite format 3\x00" + bytes(1000))
    with pytest.raises(BagError, match="not an MCAP"):
        validate_bag(junk)
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(BagError, match="not an MCAP"):
        read_episode(empty)


@pytest.mark.parametrize("cut", [0.5, 0.1, 0.99, -1])
def test_validate_truncated(bag, cut):
    data = bag.read_bytes()
    bag.write_bytes(data[:int(len(data) * cut)] if cut > 0 else data[:-1])
    with pytest.raises(BagError) as info:
        validate_bag(bag)
    assert "\n" not in str(info.value)
    assert not bags.is_complete(bag)


def test_validate_corrupt_chunk(bag):
    from mcap.reader import make_reader

    with open(bag, "rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[0]
    data = bytearray(bag.read_bytes())
    mid = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[mid:mid + 64] = bytes(64)  # inside the zstd chunk: CRC or decompression fails
    bag.write_bytes(bytes(data))
    with pytest.raises(BagError) as info:
        validate_bag(bag)
    assert "\n" not in str(info.value)


def test_validate_missing_topic(bag, tmp_path):
    with pytest.raises(BagError, match="lacks required topic /ego/infractions"):
        validate_bag(bag, ["/clock", "/ego/infractions"])
    with EpisodeWriter(tmp_path / "quiet.mcap") as w:
        w.add_topic("/ego/control", "adverse_msgs/msg/VehicleControl")
    with pytest.raises(BagError, match="no messages on required topic /ego/control"):
        validate_bag(tmp_path / "quiet.mcap", ["/ego/control"])


def test_rosbag2_folder(tmp_path, msgs):
    folder = tmp_path / "ep_0001"
    folder.mkdir()
    write_bag(folder / "ep_0001_0.mcap", msgs)
    (folder / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    assert read_episode(folder).counts["/clock"] == 5


def test_list_episodes_skips_partial_and_broken(tmp_path, msgs):
    write_bag(tmp_path / "bags" / "ep_0000.mcap", msgs[:3])
    write_bag(tmp_path / "bags" / "ep_0001.mcap", msgs[:3])
    (tmp_path / "bags" / "ep_0002.mcap.partial").write_bytes(b"\x89MCAP0\r\n")
    (tmp_path / "bags" / "ep_0003.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(10))
    assert [p.name for p in list_episodes(tmp_path)] == ["ep_0000.mcap", "ep_0001.mcap"]
    assert list(list_episodes(tmp_path / "absent")) == []


def test_definition_parsing(tmp_path):
    pkg = tmp_path / "demo_msgs" / "msg"
    pkg.mkdir(parents=True)
    (pkg / "Thing.msg").write_text(textwrap.dedent("""\
        # a comment line
        uint8 MODE_A=1   # constant
        string NOTE="a # not a comment"
        std_msgs/Header header
        string<=10 name
        int32[3] fixed
        float64[] free
        Part[<=4] parts      # same-package nested, bounded
        demo_msgs/msg/Part single
        """))
    (pkg / "Part.msg").write_text("float32 x 0.5\nbuiltin_interfaces/Time t\n")
    roots = [tmp_path, ROOT / ".venv" / "share", Path(sys.prefix) / "share"]
    text = message_definition("demo_msgs/msg/Thing", roots)
    heads = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert heads == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time",
                     "MSG: demo_msgs/Part"]
    assert text.count("=" * 80 + "\n") == 3
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    ts = get_typestore(Stores.EMPTY)
    ts.register(get_types_from_msg(text, "demo_msgs/msg/Thing"))
    assert "demo_msgs/msg/Part" in ts.types
    assert message_definition("demo_msgs/Thing", roots) is text  # cached
    (pkg / "Bad.msg").write_text("Missing part\n")
    with pytest.raises(BagError, match="no definition for demo_msgs/msg/Missing"):
        message_definition("demo_msgs/msg/Bad", roots)
    with pytest.raises(BagError, match="bad message type"):
        message_definition("Thing", roots)


def test_definitions_for_installed_and_repo_types():
    for t in ("sensor_msgs/msg/Image", "nav_msgs/msg/Odometry", "rosgraph_msgs/msg/Clock",
              "adverse_msgs/msg/AttackPattern", "adverse_msgs/msg/EpisodeSummary"):
        assert message_definition(t).strip()
    assert "MSG: adverse_msgs/LineSegment" in message_definition("adverse_msgs/AttackPattern")


def test_core_imports_without_ros():
    code = textwrap.dedent("""
        import sys, importlib.abc
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                top = name.split('.')[0]
                if top == 'rclpy' or top.endswith('_msgs') or top == 'ament_index_python':
                    raise ImportError('blocked ' + name)
        sys.meta_path.insert(0, Block())
        import adverse_ros.recording.bags, adverse_ros.attack.store
        print('ok')
        """)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=60, env={"PYTHONPATH": str(ROOT)})
    assert out.stdout.strip() == "ok", out.stderr


# ----------------------------------------------------------------------------- sim time, QoS
def test_channels_carry_offered_qos_profiles_as_rosbag2_writes_them(tmp_path, msgs):
    import yaml
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    from rosio import qos

    path = tmp_path / "qos.mcap"
    with EpisodeWriter(path) as w:
        w.add_topic("/ego/route", "nav_msgs/msg/Path",
                    offered_qos=[qos.rosbag2_profile(qos.LATCHED)])
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock",
                    offered_qos=[qos.rosbag2_profile(qos.STATE)])
        w.add_topic("/chatter", "std_msgs/msg/String")
        w.write("/clock", 1, msgs[0][3])
        with pytest.raises(BagError, match="bad QoS value"):
            w.add_topic("/x", "std_msgs/msg/String", offered_qos=[{"durability": "Latched!"}])
    with open(path, "rb") as f:
        meta = {c.topic: c.metadata[bags.OFFERED_QOS]
                for c in make_reader(f).get_summary().channels.values()}
    # rosbag2's keys in its order, policies by name, durations as sec / nsec
    assert meta["/ego/route"].startswith("- history: keep_last\n  depth: 1\n  reliability: "
                                         "reliable\n  durability: transient_local\n  deadline:\n"
                                         "    sec: 9223372036\n    nsec: 854775807\n")
    (route,) = yaml.safe_load(meta["/ego/route"])
    assert route == qos.rosbag2_profile(qos.LATCHED)
    assert (route["liveliness"], route["avoid_ros_namespace_conventions"]) == ("automatic", False)
    assert yaml.safe_load(meta["/clock"])[0]["durability"] == "volatile"
    assert meta["/chatter"] == ""                         # no offer known, as rosbag2 writes
    with AnyReader([path]) as reader:
        got = {c.topic: [(p.durability.name, p.depth) for p in c.ext.offered_qos_profiles]
               for c in reader.connections}
    assert got == {"/ego/route": [("TRANSIENT_LOCAL", 1)], "/clock": [("VOLATILE", 200)],
                   "/chatter": []}


def test_stamps_are_read_from_the_cdr_of_types_that_lead_with_one(msgs):
    clock, image = msgs[4][3], msgs[5][3]                 # frame 1: t = 1.1 s
    assert bags.message_stamp_ns("rosgraph_msgs/msg/Clock", clock) == 1_100_000_000
    assert bags.message_stamp_ns("sensor_msgs/msg/Image", image) == 1_100_000_000
    assert bags.message_stamp_ns("std_msgs/msg/String", msgs[-1][3]) is None
    assert bags.leads_with_stamp("adverse_msgs/msg/EpisodeSummary")
    for ty in ("adverse_msgs/msg/AttackPattern", "std_msgs/msg/String", "no_pkg/msg/None", "t"):
        assert not bags.leads_with_stamp(ty), ty


def _clock_cdr(t_ns: int) -> bytes:
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = divmod(t_ns, 10**9)
    return rclpy_ser.serialize_message(clock)


@pytest.mark.parametrize("wall_log_times", [True, False])
def test_replay_paces_by_the_stamps_even_where_log_times_are_wall_clock(wall_log_times):
    """Bags recorded before log times were sim time: 5 frames (0.4 s of sim time) logged
    within 4 ms of wall clock, after a stampless message and a wall-stamped one logged at
    wall time. Either way replay takes the frames' sim time / rate."""
    from adverse_ros.recording.replay import Pace, paced

    wall = 1_797_217_942 * 10**9
    frames = [("/clock", "rosgraph_msgs/msg/Clock", wall + k * 10**6 if wall_log_times
               else k * 10**8, _clock_cdr(k * 10**8)) for k in range(5)]
    first = [("/attack/pattern", "std_msgs/msg/String", wall if wall_log_times else 0,
              rclpy_ser.serialize_message(String(data="p")))]
    if wall_log_times:
        first.append(("/attack/decal_canvas", "rosgraph_msgs/msg/Clock", wall - 10**6,
                      _clock_cdr(wall - 10**6)))
    now = [0.0]

    def sleep(dt):
        now[0] += dt
    for rate in (1.0, 2.0):
        now[0] = 0.0
        out = list(paced(first + frames, Pace(rate), clock=lambda: now[0], sleep=sleep))
        assert out == first + frames
        assert now[0] == pytest.approx(0.4 / rate)


def test_a_tf_message_is_logged_at_its_first_transforms_stamp():
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import serialize_message
    from tf2_msgs.msg import TFMessage

    from adverse_ros.recording.bags import message_stamp_ns

    t = TransformStamped()
    t.header.stamp.sec, t.header.stamp.nanosec = 254, 300_000_000
    tf = "tf2_msgs/msg/TFMessage"
    assert message_stamp_ns(tf, serialize_message(TFMessage(transforms=[t]))) == 254_300_000_000
    assert message_stamp_ns(tf, serialize_message(TFMessage())) is None     # nothing to tell
