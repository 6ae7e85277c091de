"""Episode bags: single rosbag2-compatible MCAP files (profile ros2, ros2msg schemas, CDR).

A plain ``.mcap`` file opens in Foxglove, ``ros2 bag play`` and ``rosbags.highlevel.AnyReader``
(rosbags 0.11 reads a bare ``.mcap`` path). Files are written as ``<name>.mcap.partial`` and
renamed only on a clean close, so a file at a final name is always complete. ROS-free.
"""
from __future__ import annotations

import contextlib
import functools
import json
import logging
import os
import re
import struct
import sys
import threading
import zlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

from mcap.reader import SeekingReader
from mcap.writer import CompressionType, Writer

from ..errors import BagError
from .completeness import STAMP_OFFSET, header_stamp_ns

log = logging.getLogger(__name__)

METADATA_NAME = "adverse_ros.episode"
PARTIAL = ".partial"
MAGIC = b"\x89MCAP0\r\n"
# What a ROS 2 bag is: the MCAP profile, and how schemas and messages are encoded.
PROFILE, SCHEMA_ENCODING, MESSAGE_ENCODING = "ros2", "ros2msg", "cdr"
OFFERED_QOS = "offered_qos_profiles"     # channel metadata the ros2 profile requires
# MCAP records at the end of a file: DataEnd (opcode 0x0F, u64 length 4, u32 crc) and the
# Footer (opcode 0x02, u64 length 20, u64 summary_start, u64 summary_offset_start, u32 crc).
_DATA_END = struct.Struct("<BQI")
_FOOTER = struct.Struct("<BQQQI")


# ----------------------------------------------------------------------------- definitions
def default_search_paths() -> tuple[Path, ...]:
    """Roots holding ``<pkg>/msg/<Name>.msg`` for types rosbags does not know: the repo's
    msgs_py, ``sys.prefix/share`` (where the ros-jazzy wheels install), then
    ``$AMENT_PREFIX_PATH/*/share`` (a sourced ROS)."""
    roots = [Path(__file__).resolve().parents[1] / "msgs_py", Path(sys.prefix) / "share"]
    roots += [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(":") if p]
    return tuple(dict.fromkeys(p for p in roots if p.is_dir()))


def split_msgtype(msgtype: str) -> tuple[str, str]:
    """'pkg/msg/Name' or 'pkg/Name' -> ('pkg', 'Name')."""
    parts = msgtype.strip().split("/")
    if len(parts) == 3 and parts[1] == "msg":
        parts = [parts[0], parts[2]]
    if len(parts) != 2 or not all(parts):
        raise BagError(f"bad message type {msgtype!r}: expected 'pkg/msg/Name'")
    return parts[0], parts[1]


def _register_package(store, pkg: str, name: str, roots: tuple[str, ...]) -> None:
    """Register every .msg of ``pkg`` found under ``roots`` (rosbags parses them)."""
    from rosbags.typesys import get_types_from_msg

    for root in roots:
        folder = Path(root) / pkg / "msg"
        if (folder / f"{name}.msg").is_file():
            for f in sorted(folder.glob("*.msg")):
                store.register(get_types_from_msg(f.read_text(encoding="utf-8"),
                                                  f"{pkg}/msg/{f.stem}"))
            return
    raise BagError(f"no definition for {pkg}/msg/{name} in {len(roots)} search paths")


@functools.lru_cache(maxsize=None)
def _store(roots: tuple[str, ...]):
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


@functools.lru_cache(maxsize=None)
def _definition(msgtype: str, roots: tuple[str, ...]) -> str:
    from rosbags.typesys.base import TypesysError

    store = _store(roots)
    while True:                      # each miss registers the package of the missing type
        try:
            return store.generate_msgdef(msgtype, ros_version=2)[0]
        except TypesysError as err:
            missing = re.search(r"Type '([^']+)' is unknown", str(err))
            if missing is None:
                raise BagError(f"bad definition of {msgtype}: {_one_line(err)}") from None
            _register_package(store, *split_msgtype(missing.group(1)), roots)


def _roots(search_paths: Iterable[str | Path] | None) -> tuple[str, ...]:
    return tuple(str(p) for p in (default_search_paths() if search_paths is None
                                  else search_paths))


def message_definition(msgtype: str, search_paths: Iterable[str | Path] | None = None) -> str:
    """Full ros2msg schema text of ``msgtype`` with its dependencies, MCAP-style, made by
    rosbags' typestore (ROS 2 Jazzy types built in; others parsed from .msg files). Cached."""
    pkg, name = split_msgtype(msgtype)
    return _definition(f"{pkg}/msg/{name}", _roots(search_paths))


# A message whose first field is one of these starts with its stamp in CDR.
_STAMP_TYPES = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")


@functools.lru_cache(maxsize=None)
def leads_with_stamp(msgtype: str) -> bool:
    """Whether ``msgtype`` begins with a stamp (a std_msgs/Header, or a Time like
    rosgraph_msgs/Clock's); False for a type without one or not known here."""
    try:
        message_definition(msgtype)                 # registers the type's package
        pkg, name = split_msgtype(msgtype)
        fields = _store(_roots(None)).fielddefs[f"{pkg}/msg/{name}"][1]
    except (BagError, KeyError):
        return False
    return bool(fields) and fields[0][1][1] in _STAMP_TYPES


def message_stamp_ns(msgtype: str, cdr: bytes) -> int | None:
    """The stamp [ns] a message of ``msgtype`` carries (its header's, or a Clock's time), read
    from its CDR bytes; None for a type without one."""
    if msgtype in STAMP_OFFSET:         # a TFMessage: transforms[0].header.stamp
        return header_stamp_ns(cdr, STAMP_OFFSET[msgtype]) if len(cdr) >= 16 else None
    return header_stamp_ns(cdr) if leads_with_stamp(msgtype) else None


def qos_yaml(profiles: Iterable[dict]) -> str:
    """rosbag2's ``offered_qos_profiles`` text: a YAML list of QoS dicts whose values are
    ints, bools, lower-case policy names or {sec, nsec} dicts; '' for none, as rosbag2 writes."""
    def scalar(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, int) or (isinstance(v, str) and re.fullmatch(r"[a-z_]+", v)):
            return str(v)
        raise BagError(f"bad QoS value {v!r}: expected an int, a bool or a policy name")
    lines = []
    for profile in profiles:
        for i, (key, value) in enumerate(profile.items()):
            lead = "- " if i == 0 else "  "
            if isinstance(value, dict):
                lines.append(f"{lead}{key}:")
                lines += [f"    {k}: {scalar(v)}" for k, v in value.items()]
            else:
                lines.append(f"{lead}{key}: {scalar(value)}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- writing
def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


class EpisodeWriter:
    """Writes one episode to ``path`` (a ``.mcap``) atomically via ``<path>.partial``.

    ``metadata`` (str -> str; other values are JSON-encoded) may be extended until close and
    is stored as the MCAP metadata record ``adverse_ros.episode``.
    """

    def __init__(self, path: str | Path, metadata: dict | None = None, *,
                 overwrite: bool = False, compress: bool = True):
        self.path = Path(path)
        if self.path.suffix != ".mcap":
            raise BagError(f"bag path must end in .mcap: {self.path}")
        if self.path.exists() and not overwrite:
            raise BagError(f"bag already exists: {self.path}")
        self.partial = self.path.with_name(self.path.name + PARTIAL)
        self.metadata: dict = dict(metadata or {})
        self.counts: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._state = "open"  # -> "closed" (renamed to path) | "aborted" (partial removed)
        self._lock = threading.Lock()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.partial, "wb")
        try:
            comp = CompressionType.ZSTD if compress else CompressionType.NONE
            # Data-section CRCs too, so that check_crcs can tell any flipped byte.
            try:
                self._writer = Writer(self._file, compression=comp, enable_data_crcs=True)
            except ImportError as exc:     # zstandard (a pinned dependency) is not installed
                log.warning("writing %s uncompressed: %s", self.path.name, exc)
                self._writer = Writer(self._file, compression=CompressionType.NONE,
                                      enable_data_crcs=True)
            self._writer.start(profile=PROFILE, library="adverse_ros")
        except BaseException:
            self.abort()
            raise

    def add_topic(self, topic: str, msgtype: str, definition_text: str | None = None,
                  offered_qos: Iterable[dict] = ()) -> int:
        """Register ``topic`` of ``msgtype`` ('pkg/msg/Name'); definition looked up if None.
        ``offered_qos``: the QoS its writers offer, as rosbag2 dicts (rosio.qos.rosbag2_profile),
        stored as the channel's ``offered_qos_profiles`` for ``ros2 bag play`` (latched
        topics play back transient local)."""
        pkg, name = split_msgtype(msgtype)
        msgtype = f"{pkg}/msg/{name}"
        with self._lock:
            self._check_open()
            if topic in self._channels:
                if self._channels[topic][1] != msgtype:
                    raise BagError(f"topic {topic} already registered as "
                                   f"{self._channels[topic][1]}")
                return self._channels[topic][0]
            if msgtype not in self._schemas:
                text = definition_text if definition_text is not None else \
                    message_definition(msgtype)
                self._schemas[msgtype] = self._writer.register_schema(
                    name=msgtype, encoding=SCHEMA_ENCODING, data=text.encode("utf-8"))
            cid = self._writer.register_channel(
                topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=self._schemas[msgtype],
                metadata={OFFERED_QOS: qos_yaml(offered_qos)})
            self._channels[topic] = (cid, msgtype)
            self.counts[topic] = 0
            return cid

    def write(self, topic: str, log_time_ns: int, cdr_bytes: bytes,
              publish_time_ns: int | None = None) -> None:
        """Append already-serialized CDR bytes on a registered topic. Thread-safe."""
        t = int(log_time_ns)
        pub = t if publish_time_ns is None else int(publish_time_ns)
        with self._lock:
            self._check_open()
            if topic not in self._channels:
                raise BagError(f"topic {topic} not registered; call add_topic first")
            self._writer.add_message(self._channels[topic][0], log_time=t,
                                     data=bytes(cdr_bytes), publish_time=pub)
            self.counts[topic] += 1

    def close(self) -> Path:
        """Finish, fsync and rename to the final path. Returns the final path."""
        with self._lock:
            if self._state == "closed":
                return self.path
            self._check_open()
            return self._finish()

    def _finish(self) -> Path:
        try:
            meta = {str(k): v if isinstance(v, str) else json.dumps(v)
                    for k, v in self.metadata.items()}
            self._writer.add_metadata(METADATA_NAME, meta)
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            os.replace(self.partial, self.path)
            _fsync_dir(self.path.parent)
        except BaseException as err:
            self.abort()
            if isinstance(err, Exception) and not isinstance(err, BagError):
                raise BagError(f"could not finish bag {self.path}: {_one_line(err)}") from err
            raise
        self._state = "closed"
        return self.path

    def abort(self) -> None:
        """Drop the recording: close and remove the partial file."""
        if self._state == "closed":
            return
        self._state = "aborted"
        with contextlib.suppress(Exception):
            self._file.close()
        self.partial.unlink(missing_ok=True)

    def _check_open(self) -> None:
        if self._state != "open":
            raise BagError(f"bag {self.path} is already {self._state}")

    def __enter__(self) -> "EpisodeWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False


# ----------------------------------------------------------------------------- reading
def _one_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0]}" if text else type(err).__name__


def _bag_error(err: Exception, what: str) -> BagError:
    """``err`` itself if already a BagError, else a one-line BagError naming ``what``."""
    return err if isinstance(err, BagError) else BagError(f"{what}: {_one_line(err)}")


def _resolve(path: str | Path) -> Path:
    """A .mcap file, or the single .mcap inside a rosbag2 folder."""
    p = Path(path)
    if p.is_dir():
        files = sorted(p.glob("*.mcap"))
        if len(files) != 1:
            raise BagError(f"bag folder {p} holds {len(files)} .mcap files; expected one")
        p = files[0]
    if not p.is_file():
        raise BagError(f"bag not found: {p}")
    with open(p, "rb") as f:
        head = f.read(8)
        size = f.seek(0, os.SEEK_END)
        tail = b""
        if size >= 16:
            f.seek(-8, os.SEEK_END)
            tail = f.read(8)
    if head != MAGIC:
        raise BagError(f"not an MCAP file (bad magic): {p}")
    if tail != MAGIC:
        raise BagError(f"truncated MCAP file (no end magic; recording did not finish): {p}")
    return p


@dataclass
class RecordedEpisode:
    """A finished episode bag: metadata, topic -> msgtype, topic -> message count."""

    path: Path
    metadata: dict[str, str] = field(default_factory=dict)
    topics: dict[str, str] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0

    def messages(self, topics: Iterable[str] | None = None, *, validate_crcs: bool = False
                 ) -> Iterator[tuple[str, str, int, bytes]]:
        """(topic, msgtype, log_time_ns, raw CDR bytes) in log-time order."""
        wanted = None if topics is None else list(topics)
        try:
            with open(self.path, "rb") as f:
                reader = SeekingReader(f, validate_crcs=validate_crcs,
                                       record_size_limit=max(self.path.stat().st_size, 1024))
                for schema, channel, msg in reader.iter_messages(topics=wanted):
                    yield (channel.topic, schema.name if schema else "", msg.log_time,
                           bytes(msg.data))
        except Exception as err:
            raise _bag_error(err, f"corrupt MCAP {self.path}") from None

    def decoded(self, topics: Iterable[str] | None = None
                ) -> Iterator[tuple[str, str, int, object]]:
        """(topic, msgtype, log_time_ns, message object) in log-time order, decoded by
        rosbags from the stored schemas, so custom types need no ROS package."""
        wanted = None if topics is None else list(topics)
        try:
            with open(self.path, "rb") as f:
                reader = SeekingReader(f, record_size_limit=max(self.path.stat().st_size, 1024))
                for schema, channel, msg in reader.iter_messages(topics=wanted):
                    if schema is None or schema.encoding != SCHEMA_ENCODING:
                        raise BagError(f"cannot decode {self.path}: {channel.topic} has no "
                                       f"{SCHEMA_ENCODING} schema")
                    store = _typestore(schema.name, schema.data.decode("utf-8"))
                    yield (channel.topic, schema.name, msg.log_time,
                           store.deserialize_cdr(msg.data, schema.name))
        except BagError:
            raise
        except Exception as err:
            raise _bag_error(err, f"cannot decode {self.path}") from None


@functools.lru_cache(maxsize=128)
def _typestore(msgtype: str, definition: str):
    """A rosbags typestore holding ``msgtype`` as its bag's schema defines it (with the types
    it uses). Built once per process and schema: rosbags' AnyReader builds one per bag,
    parsing every schema and its channels' QoS YAML, about 0.2 s a bag here."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(definition, msgtype))
    return store


def check_crcs(path: str | Path) -> Path:
    """Check the CRCs that cover the whole file: the data section (the magic, header, every
    chunk and metadata record; bags written before data CRCs were on store 0 and skip it)
    and the summary section with the footer. Any flipped byte fails one of them, or the
    magic or record structure. Raises a one-line BagError; returns the resolved path."""
    p = _resolve(path)
    data = p.read_bytes()
    end = len(data) - len(MAGIC) - _FOOTER.size
    if end < len(MAGIC) + _DATA_END.size:
        raise BagError(f"corrupt MCAP {p}: too short ({len(data)} bytes)")
    opcode, length, summary_start, offsets_start, summary_crc = _FOOTER.unpack_from(data, end)
    if opcode != 0x02 or length != 20 or not (summary_start == 0 or
                                               len(MAGIC) < summary_start <= end):
        raise BagError(f"corrupt MCAP {p}: bad footer record")
    if summary_crc and zlib.crc32(data[summary_start or end:len(data) - len(MAGIC) - 4]) \
            != summary_crc:
        raise BagError(f"corrupt MCAP {p}: summary CRC mismatch")
    data_end = (summary_start or end) - _DATA_END.size
    opcode, length, data_crc = _DATA_END.unpack_from(data, data_end)
    if opcode != 0x0F or length != 4:
        raise BagError(f"corrupt MCAP {p}: no data-end record before the summary")
    if data_crc and zlib.crc32(data[:data_end]) != data_crc:
        raise BagError(f"corrupt MCAP {p}: data CRC mismatch")
    return p


def _check_ros2(p: Path, profile: str, summary) -> None:
    """A ROS 2 bag: profile ros2, ros2msg schemas, CDR messages."""
    if profile != PROFILE:
        raise BagError(f"{p.name} is not a ROS 2 bag: MCAP profile {profile!r}, "
                       f"expected {PROFILE!r}")
    for ch in summary.channels.values():
        schema = summary.schemas.get(ch.schema_id)
        if ch.message_encoding != MESSAGE_ENCODING or schema is None or \
                schema.encoding != SCHEMA_ENCODING:
            got = (ch.message_encoding, schema.encoding if schema else "no schema")
            raise BagError(f"{p.name}: topic {ch.topic} is encoded {got[0]!r} with {got[1]!r}; "
                           f"a ROS 2 bag uses {MESSAGE_ENCODING!r} with {SCHEMA_ENCODING!r}")


def read_episode(path: str | Path) -> RecordedEpisode:
    """Open a finished ROS 2 bag (file or rosbag2 folder); raises BagError if unusable."""
    p = _resolve(path)
    try:
        with open(p, "rb") as f:
            reader = SeekingReader(f, record_size_limit=max(p.stat().st_size, 1024))
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise BagError(f"MCAP file has no summary/statistics section: {p}")
            _check_ros2(p, reader.get_header().profile, summary)
            ep = RecordedEpisode(p, start_ns=summary.statistics.message_start_time,
                         end_ns=summary.statistics.message_end_time)
            for cid, ch in sorted(summary.channels.items()):
                schema = summary.schemas.get(ch.schema_id)
                ep.topics[ch.topic] = schema.name if schema else ""
                ep.counts[ch.topic] = (ep.counts.get(ch.topic, 0)
                                       + summary.statistics.channel_message_counts.get(cid, 0))
            for rec in reader.iter_metadata():
                if rec.name == METADATA_NAME:
                    ep.metadata.update(rec.metadata)
    except Exception as err:
        raise _bag_error(err, f"corrupt MCAP {p}") from None
    return ep


def validate_bag(path: str | Path, required_topics: Iterable[str] = (), *,
                 decode: bool = False) -> RecordedEpisode:
    """Check a bag end to end (file CRCs, footer, summary, chunk CRCs, counts, schemas, topics)."""
    ep = read_episode(check_crcs(path))
    for topic in required_topics:
        if topic not in ep.topics:
            raise BagError(f"bag {ep.path.name} lacks required topic {topic}")
        if ep.counts.get(topic, 0) == 0:
            raise BagError(f"bag {ep.path.name} has no messages on required topic {topic}")
    seen = Counter(m[0] for m in ep.messages(validate_crcs=True))
    if any(seen[t] != n for t, n in ep.counts.items()):
        raise BagError(f"corrupt MCAP {ep.path}: message counts disagree with the summary")
    try:  # rosbags (what AnyReader users get) must agree too (schemas, message indexes)
        from rosbags.highlevel import AnyReader

        with AnyReader([ep.path]) as reader:
            n = sum(1 for _ in reader.messages())
    except Exception as err:
        raise BagError(f"rosbags cannot read {ep.path}: {_one_line(err)}") from None
    if n != sum(ep.counts.values()):
        raise BagError(f"corrupt MCAP {ep.path}: rosbags sees {n} messages, summary says "
                       f"{sum(ep.counts.values())}")
    if decode:
        for _ in ep.decoded():
            pass
    return ep


def is_complete(path: str | Path) -> bool:
    """True when ``path`` is a finished bag (both MCAP magics present)."""
    try:
        _resolve(path)
    except BagError:
        return False
    return True


def list_episodes(folder: str | Path) -> Iterator[Path]:
    """Finished ``.mcap`` bags under ``folder`` (recursively, sorted), skipping .partial."""
    root = Path(folder)
    if not root.is_dir():
        return
    for p in sorted(root.rglob("*.mcap")):
        if p.is_file() and is_complete(p):
            yield p
