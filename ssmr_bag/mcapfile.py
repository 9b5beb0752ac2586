"""Writing rosbag2 bags (MCAP storage, metadata version 9) as Jazzy's ``ros2 bag record`` does.

No ROS import here: the recorder (``ssmr_record``) and the repair tool (``ssmr_bag recover``)
share it. The MCAP file is written by the ``mcap`` library (chunked, with message indexes,
chunk CRCs and a summary); this module adds what rosbag2 puts around it:

* a ``ros2msg`` schema per type with the full concatenated definition (the ``.msg`` file
  and, after ``=====...`` / ``MSG: pkg/Type`` separators, each dependency once);
* channel metadata ``offered_qos_profiles`` (YAML) and ``topic_type_hash`` (RIHS01);
* a ``rosbag2`` metadata record with ``serialized_metadata``, and ``metadata.yaml``.
"""

from __future__ import annotations

import os
import re
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

#: rosbag2's MCAP plugin default chunk size (mcap::McapWriterOptions, 768 KiB).
DEFAULT_CHUNK_SIZE = 768 * 1024
METADATA_VERSION = 9
ROS_DISTRO = os.environ.get("ROS_DISTRO", "jazzy")
SEPARATOR = "=" * 80 + "\n"
COMPRESSIONS = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4,
                "zstd": CompressionType.ZSTD}

_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
               "int32", "uint32", "int64", "uint64", "string", "wstring"}
_TYPE_RE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$")
_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE


class BagError(Exception):
    """A bag cannot be written or read; the message is meant for the user."""


# --- message definitions ----------------------------------------------------------------------

def _share_dirs() -> list[Path]:
    """Install prefixes' share/ folders: AMENT_PREFIX_PATH, then this interpreter's prefix."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes += [sys.prefix, sys.base_prefix]
    out: list[Path] = []
    for p in prefixes:
        d = Path(p) / "share"
        if d.is_dir() and d not in out:
            out.append(d)
    return out


def _msg_file(pkg: str, name: str) -> Path | None:
    for share in _share_dirs():
        f = share / pkg / "msg" / f"{name}.msg"
        if f.is_file():
            return f
    return None


def _dependencies(text: str, pkg: str) -> list[str]:
    """Complex field types of a .msg text, as ``pkg/Type``, sorted (as rosbag2 writes them)."""
    deps = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        typ = line.split()[0]
        typ = typ.split("[", 1)[0].split("<", 1)[0]
        if typ in _PRIMITIVES:
            continue
        if "/" not in typ:
            typ = f"{pkg}/{typ}"
        m = _TYPE_RE.match(typ)
        if m:
            deps.add(f"{m.group(1)}/{m.group(2)}")
    return sorted(deps)


def message_definition(msgtype: str) -> tuple[str, str]:
    """(schema encoding, full text) for ``pkg/msg/Type``, as rosbag2 stores it.

    From the installed ``.msg`` files (``share/<pkg>/msg``); when they are not installed, from
    the rosbags type store of Jazzy (same fields, comments stripped); else ``("", "")``.
    """
    seen: set[str] = set()

    def text_of(typ: str) -> str:
        m = _TYPE_RE.match(typ)
        f = _msg_file(m.group(1), m.group(2)) if m else None
        if f is None:
            raise LookupError(typ)
        text = f.read_text()
        out = text
        for dep in _dependencies(text, m.group(1)):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + SEPARATOR + f"MSG: {dep}\n" + text_of(dep)
        return out

    try:
        return "ros2msg", text_of(msgtype)
    except LookupError:
        pass
    try:
        from rosbags.typesys import Stores, get_typestore

        text, _ = get_typestore(Stores.ROS2_JAZZY).generate_msgdef(msgtype, ros_version=2)
        return "ros2msg", text
    except Exception:  # noqa: BLE001 - unknown to the store too: no schema, like rosbag2
        return "", ""


# --- QoS --------------------------------------------------------------------------------------

def _duration(ns: int) -> dict[str, int]:
    if ns >= 9223372036854775807 or ns < 0:
        return dict(_INFINITE)
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def qos_dict(profile: Any) -> dict[str, Any]:
    """A ``rclpy.qos.QoSProfile`` as rosbag2 writes it in version 9 (enum names, lower case)."""

    def name(policy) -> str:
        return policy.name.lower() if hasattr(policy, "name") else str(policy)

    def dur(d) -> dict[str, int]:
        return _duration(d.nanoseconds if hasattr(d, "nanoseconds") else int(d))

    return {
        "history": name(profile.history),
        "depth": int(profile.depth),
        "reliability": name(profile.reliability),
        "durability": name(profile.durability),
        "deadline": dur(profile.deadline),
        "lifespan": dur(profile.lifespan),
        "liveliness": name(profile.liveliness),
        "liveliness_lease_duration": dur(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def dump_qos(profiles: list[dict[str, Any]]) -> str:
    """The channel metadata string ``offered_qos_profiles`` (a YAML sequence; '' when none)."""
    if not profiles:
        return ""
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=False)


def load_qos(text: str) -> list[dict[str, Any]]:
    try:
        value = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return value if isinstance(value, list) else []


# --- writer -----------------------------------------------------------------------------------

@dataclass
class Topic:
    """One recorded topic: what goes into its channel and its metadata.yaml entry."""

    name: str
    msgtype: str
    channel_id: int
    offered_qos: list[dict[str, Any]] = field(default_factory=list)
    type_hash: str = ""
    serialization_format: str = "cdr"
    count: int = 0


class BagWriter:
    """A rosbag2 bag directory being written: ``DIR/metadata.yaml`` and ``DIR/DIR_0.mcap``.

    Messages go into chunks of ``chunk_size`` bytes (uncompressed); a chunk is written to the
    file when it is full or on :meth:`flush`. A process killed at any time leaves every chunk
    written before intact (see :func:`salvage`). :meth:`close` writes the summary and the
    metadata; until then the bag has no ``metadata.yaml``, as with rosbag2.
    """

    def __init__(self, path: str | Path, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 compression: str = "none", library: str = "ssmr_record",
                 custom_data: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        if compression not in COMPRESSIONS:
            raise BagError(f"unknown compression {compression!r} (none, lz4, zstd)")
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagError(f"output {self.path} exists already, not overwriting")
        if chunk_size < 1024:
            raise BagError(f"chunk size must be >= 1024 bytes (got {chunk_size})")
        self.path.mkdir(parents=True, exist_ok=True)
        self.file_name = f"{self.path.resolve().name}_0.mcap"
        self.compression = compression
        self.custom_data = dict(custom_data or {})
        self._stream = open(self.path / self.file_name, "wb")  # noqa: SIM115 - closed in close()
        try:
            self._mcap = Writer(self._stream, chunk_size=chunk_size,
                                compression=COMPRESSIONS[compression], enable_crcs=True)
        except McapError as exc:
            self._stream.close()
            raise BagError(f"compression {compression}: {exc}") from exc
        self._mcap.start(profile="ros2", library=library)
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, Topic] = {}
        self._by_channel: dict[int, Topic] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.closed = False

    def add_topic(self, name: str, msgtype: str, *, offered_qos: list[dict[str, Any]] = (),
                  type_hash: str = "", definition: tuple[str, str] | None = None,
                  serialization_format: str = "cdr") -> Topic:
        """Register a topic (schema once per type, one channel per topic)."""
        if name in self.topics:
            return self.topics[name]
        if msgtype not in self._schemas:
            encoding, text = definition if definition is not None else message_definition(msgtype)
            self._schemas[msgtype] = self._mcap.register_schema(msgtype, encoding, text.encode())
        offered = list(offered_qos)
        meta = {"offered_qos_profiles": dump_qos(offered), "topic_type_hash": type_hash}
        cid = self._mcap.register_channel(name, serialization_format, self._schemas[msgtype], meta)
        topic = Topic(name, msgtype, cid, offered, type_hash, serialization_format)
        self.topics[name] = topic
        self._by_channel[cid] = topic
        return topic

    def write(self, topic: Topic, log_time: int, data: bytes, publish_time: int = 0,
              sequence: int = 0) -> None:
        """One serialized message; ``log_time`` is the receive time (ns)."""
        self._mcap.add_message(topic.channel_id, log_time, data, publish_time or log_time,
                               sequence & 0xFFFFFFFF)
        topic.count += 1
        if self.start_ns is None or log_time < self.start_ns:
            self.start_ns = log_time
        if self.end_ns is None or log_time > self.end_ns:
            self.end_ns = log_time

    def flush(self) -> None:
        """Write the chunk in progress to the file (readable after a hard kill from here on)."""
        self._mcap.flush()

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def metadata(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping, as Jazzy writes it (version 9)."""
        start = self.start_ns or 0
        duration = (self.end_ns - self.start_ns) if self.start_ns is not None else 0
        count = self.message_count
        return {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.msgtype,
                        "serialization_format": t.serialization_format,
                        "offered_qos_profiles": t.offered_qos,
                        "type_description_hash": t.type_hash,
                    },
                    "message_count": t.count,
                }
                for t in self.topics.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{
                "path": self.file_name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }],
            "custom_data": self.custom_data or None,
            "ros_distro": ROS_DISTRO,
        }

    def close(self) -> None:
        """Finish the MCAP file (summary, indexes, footer) and write ``metadata.yaml``."""
        if self.closed:
            return
        self.closed = True
        info = self.metadata()
        self._mcap.add_metadata("rosbag2", {
            "serialized_metadata": yaml.safe_dump(info, sort_keys=False),
        })
        self._mcap.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
        tmp.replace(self.path / "metadata.yaml")


# --- recovery ---------------------------------------------------------------------------------

@dataclass
class Salvaged:
    """What :func:`salvage` found: the records of every sound chunk, and why it stopped."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    stopped: str = ""  # empty if the file ended with its footer
    damaged: int = 0  # chunks dropped: their CRC did not match, or they did not parse
    untyped: int = 0  # channels left out by recover(): their schema was in a lost chunk


def salvage(path: str | Path) -> Salvaged:
    """Read an MCAP file front to back, keeping the records of the chunks whose CRC holds.

    A file cut short by a hard kill ends inside a chunk (or its message index): every chunk
    before it is kept, the partial one is dropped. A damaged chunk (a flipped bit) is dropped
    and the reading goes on. Records outside the chunks are not kept: they carry no CRC, and
    a flipped bit can turn any of them into a "message" (a message index, say); ours and
    rosbag2's files keep every schema, channel and message in chunks.
    """
    out = Salvaged()
    with open(path, "rb") as f:
        reader = StreamReader(f, emit_chunks=True, record_size_limit=1 << 32)
        try:
            for rec in reader.records:
                if not isinstance(rec, Chunk):
                    continue
                try:
                    records = breakup_chunk(rec, validate_crc=True)
                except (McapError, ValueError, struct.error, EOFError, LookupError):
                    # CRCValidationError is a ValueError; a chunk without a CRC (0) can be
                    # short of its own records' lengths.
                    out.damaged += 1
                    continue
                for r in records:
                    if isinstance(r, Schema):
                        out.schemas.setdefault(r.id, r)
                    elif isinstance(r, Channel):
                        out.channels.setdefault(r.id, r)
                    elif isinstance(r, Message):
                        out.messages.append(r)
        except McapError as exc:
            out.stopped = type(exc).__name__ + (f": {exc}" if str(exc) else "")
        except (ValueError, OSError, UnicodeDecodeError, struct.error, EOFError) as exc:
            out.stopped = f"{type(exc).__name__}: {exc}"
    return out


def recover(src_mcap: str | Path, out_dir: str | Path, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
            ) -> tuple[BagWriter, Salvaged]:
    """Write a finalized bag in ``out_dir`` from what :func:`salvage` reads of ``src_mcap``."""
    found = salvage(src_mcap)
    w = BagWriter(out_dir, chunk_size=chunk_size, library="ssmr_bag recover",
                  custom_data={"recovered_from": str(src_mcap)})
    topics: dict[int, Topic] = {}
    try:
        for cid, ch in sorted(found.channels.items()):
            schema = found.schemas.get(ch.schema_id)
            if schema is None:  # its chunk was lost: the type of its messages is unknown
                found.untyped += 1
                continue
            msgtype = schema.name
            definition = (schema.encoding, schema.data.decode(errors="replace"))
            topics[cid] = w.add_topic(
                ch.topic, msgtype, definition=definition,
                offered_qos=load_qos(ch.metadata.get("offered_qos_profiles", "")),
                type_hash=ch.metadata.get("topic_type_hash", ""),
                serialization_format=ch.message_encoding)
        for m in sorted(found.messages, key=lambda m: m.log_time):
            if m.channel_id in topics:
                w.write(topics[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
        w.close()
    except BaseException:
        w._stream.close()
        raise
    return w, found
