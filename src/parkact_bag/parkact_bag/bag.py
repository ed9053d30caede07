"""rosbag2-compatible MCAP files: writing, reading, and recovering unfinalised ones. No rclpy.

What rosbag2 (Jazzy, ``rosbag2_storage_mcap``) writes, and so what this writes:

- header profile ``ros2``; one schema per message type, encoding ``ros2msg``, its text the
  installed ``.msg`` of the type followed by each dependency (depth first, sorted, once),
  each after ``\\n`` + 80 ``=`` + ``\\nMSG: <name as written>\\n`` (rosbag2's
  ``LocalMessageDefinitionSource``); the ``.msg`` files are found through the ament index;
- channels with message encoding ``cdr`` and metadata ``offered_qos_profiles`` (a YAML list
  in the Jazzy string style, ``history: keep_last`` ...);
- messages with ``log_time`` = receive time and ``publish_time`` = the header stamp;
- chunked (zstd or none), with a summary section and statistics.

A file cut short (the recorder killed) has no summary: :func:`read_bag` then reads the
chunks that are complete, says so, and never modifies the file.
"""
from __future__ import annotations

import os
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import yaml

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
DELIMITER = "=" * 80
INFINITE = {"sec": 9223372036, "nsec": 854775807}


class BagError(Exception):
    """A bag that cannot be read or written; the message is one line for the user."""


# ---------------------------------------------------------------------------- schemas
def _msg_path(type_name: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    parts = type_name.split("/")
    if len(parts) == 2:
        pkg, ns, name = parts[0], "msg", parts[1]
    elif len(parts) == 3:
        pkg, ns, name = parts
    else:
        raise BagError(f"message type name {type_name!r} not understood")
    try:
        share = get_package_share_directory(pkg)
    except PackageNotFoundError:
        raise BagError(f"no installed package {pkg} for {type_name}") from None
    path = Path(share) / ns / f"{name}.msg"
    if not path.is_file():
        raise BagError(f"no .msg definition installed for {type_name} ({path})")
    return path


def message_definition(type_name: str) -> str:
    """The ``ros2msg`` text rosbag2 stores for ``type_name`` (e.g. ``parkact_msgs/msg/Current``)."""
    seen: set[str] = set()

    def dependencies(text: str, package: str) -> list[str]:
        deps = set()
        for m in _FIELD_TYPE.finditer(text):
            t = m.group(1)
            if t in PRIMITIVES:
                continue
            deps.add(t if "/" in t else f"{package}/{t}")
        return sorted(deps)

    def append(name: str) -> str:
        text = _msg_path(name).read_text()
        out = text
        for dep in dependencies(text, name.split("/")[0]):
            if dep not in seen:
                seen.add(dep)
                out += f"\n{DELIMITER}\nMSG: {dep}\n" + append(dep)
        return out

    return append(type_name)


def first_field_is_stamp(definition: str) -> bool:
    """True when a message's CDR starts with a ``builtin_interfaces/Time`` (a Header or a stamp)."""
    for line in definition.split(DELIMITER)[0].splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line:          # blank, comment, or a constant (TYPE NAME=VALUE)
            continue
        return line.split()[0] in ("std_msgs/Header", "Header", "builtin_interfaces/Time")
    return False


def stamp_ns(cdr: bytes) -> int | None:
    """The leading ``Time`` of a CDR payload (sec int32, nanosec uint32), in ns."""
    if len(cdr) < 12:
        return None
    fmt = "<iI" if cdr[1] == 1 else ">iI"
    sec, nsec = struct.unpack_from(fmt, cdr, 4)
    return sec * 1_000_000_000 + nsec


def qos_yaml(profiles) -> str:
    """``offered_qos_profiles``: rclpy QoSProfiles -> the YAML rosbag2 (Jazzy) writes."""
    def dur(d):
        ns = d.nanoseconds
        if ns <= 0 or ns >= INFINITE["sec"] * 1_000_000_000:
            return dict(INFINITE)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}
    items = []
    for q in profiles:
        items.append({
            "history": q.history.name.lower(), "depth": int(q.depth),
            "reliability": q.reliability.name.lower(), "durability": q.durability.name.lower(),
            "deadline": dur(q.deadline), "lifespan": dur(q.lifespan),
            "liveliness": q.liveliness.name.lower(), "liveliness_lease_duration": dur(q.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)})
    return yaml.safe_dump(items, sort_keys=False).strip() if items else ""


# ---------------------------------------------------------------------------- writing
class BagWriter:
    """An MCAP file in the ros2 profile. ``chunk_size`` bounds what a crash can lose."""

    def __init__(self, path: str | Path, compression: str = "zstd", chunk_size: int = 256 * 1024):
        from mcap.writer import CompressionType, Writer
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.exists():
            raise BagError(f"{self.path} exists: refusing to overwrite a recording")
        comp = {"zstd": CompressionType.ZSTD, "none": CompressionType.NONE}.get(compression)
        if comp is None:
            raise BagError(f"compression {compression!r} is not zstd or none")
        # buffered, and flushed here on close: mcap wraps a raw file in a BufferedWriter of its
        # own that finish() never flushes (the footer would be lost). A chunk is far larger than
        # the buffer, so it reaches the file as it is written (what a crash leaves is readable)
        self._file = open(self.path, "xb")
        self._w = Writer(self._file, chunk_size=chunk_size, compression=comp)
        self._w.start(profile="ros2", library="parkact-recorder (rosbag2 mcap layout)")
        self._schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.stamped: dict[str, bool] = {}
        self.counts: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self._types: dict[str, str] = {}        # topic -> type
        self.finished = False

    def add_topic(self, topic: str, type_name: str, offered_qos: str, definition: str | None = None) -> int:
        if topic in self.channels:
            return self.channels[topic]
        if type_name not in self._schemas:
            text = definition if definition is not None else message_definition(type_name)
            self._schemas[type_name] = self._w.register_schema(type_name, "ros2msg", text.encode())
            self.stamped[type_name] = first_field_is_stamp(text)
        cid = self._w.register_channel(topic, "cdr", self._schemas[type_name],
                                       {"offered_qos_profiles": offered_qos})
        self.channels[topic] = cid
        self.counts[topic] = 0
        self._seq[topic] = 0
        self._types[topic] = type_name
        return cid

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        if publish_time_ns is None:
            publish_time_ns = stamp_ns(data) if self.stamped[self._types[topic]] else None
            if publish_time_ns is None:
                publish_time_ns = log_time_ns
        self._seq[topic] += 1
        self._w.add_message(self.channels[topic], log_time=log_time_ns, data=data,
                            publish_time=publish_time_ns, sequence=self._seq[topic])
        self.counts[topic] += 1

    def close(self) -> None:
        if not self.finished:
            self.finished = True
            self._w.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()


# ---------------------------------------------------------------------------- reading
@dataclass
class BagMessage:
    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass
class Bag:
    path: Path
    topics: dict[str, str]              # topic -> type
    qos: dict[str, str]                 # topic -> offered_qos_profiles YAML
    schemas: dict[str, str]             # type -> definition text
    messages: list[BagMessage]
    recovered: bool                     # the file had no summary (recorder killed)
    note: str = ""
    undecodable: dict = field(default_factory=dict)    # topic -> messages its schema cannot decode

    def of(self, topic: str) -> list[BagMessage]:
        return [m for m in self.messages if m.topic == topic]


def read_bag(path: str | Path, topics=None) -> Bag:
    """Read a bag completely (read-only). Raises :class:`BagError` with a one-line reason."""
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader, make_reader
    path = Path(path)
    if not path.is_file():
        raise BagError(f"{path}: no such file")
    with open(path, "rb") as f:
        head = f.read(8)
        if head[:5] != b"\x89MCAP":
            raise BagError(f"{path}: not an MCAP file")
        f.seek(0)
        try:
            profile = make_reader(f).get_header().profile      # at the start: there even if cut short
        except Exception:  # noqa: BLE001
            raise BagError(f"{path}: damaged MCAP header") from None
        if profile != "ros2":
            raise BagError(f"{path}: MCAP profile {profile!r}, not a ROS 2 bag (profile 'ros2')")
        f.seek(0)
        recovered = False
        schemas, topic_types, qos, msgs = {}, {}, {}, []
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                raise McapError("no summary")
            it = reader.iter_messages(topics=topics)
            for schema, channel, message in it:
                _collect(schema, channel, message, schemas, topic_types, qos, msgs)
            for ch in summary.channels.values():
                sch = summary.schemas.get(ch.schema_id)
                if sch is not None and (topics is None or ch.topic in topics):
                    topic_types.setdefault(ch.topic, sch.name)
                    qos.setdefault(ch.topic, ch.metadata.get("offered_qos_profiles", ""))
        except BagError:
            raise
        except Exception:  # noqa: BLE001 - any damage: fall back to a linear scan of what is intact
            recovered = True
            f.seek(0)
            schemas, topic_types, qos, msgs = {}, {}, {}, []
            reader = NonSeekingReader(f)
            try:
                # in file order: sorting by log time would buffer all and lose all at the cut
                for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=False):
                    _collect(schema, channel, message, schemas, topic_types, qos, msgs)
            except Exception:  # noqa: BLE001
                pass        # the record that was being written when the recorder died
            if not msgs and not topic_types:
                raise BagError(f"{path}: damaged beyond recovery (no complete chunk)")
    note = (f"{path.name} was not finalised (recorder killed?): recovered {len(msgs)} messages "
            f"from its complete chunks") if recovered else ""
    return Bag(path, topic_types, qos, schemas, msgs, recovered, note)


def _collect(schema, channel, message, schemas, topic_types, qos, msgs):
    if schema is None:
        return
    schemas.setdefault(schema.name, schema.data.decode())
    topic_types.setdefault(channel.topic, schema.name)
    qos.setdefault(channel.topic, channel.metadata.get("offered_qos_profiles", ""))
    msgs.append(BagMessage(channel.topic, schema.name, message.log_time, message.publish_time, message.data))


def decoder():
    """Decode CDR with the bag's own schemas (``mcap-ros2-support``): no ROS needed."""
    from mcap_ros2.decoder import DecoderFactory
    factory = DecoderFactory()
    cache = {}

    def decode(bag: Bag, m: BagMessage):
        fn = cache.get(m.type_name)
        if fn is None:
            from mcap.records import Schema
            fn = factory.decoder_for("cdr", Schema(id=1, name=m.type_name, encoding="ros2msg",
                                                   data=bag.schemas[m.type_name].encode()))
            cache[m.type_name] = fn
        return fn(m.data)
    return decode


def iter_topic(bag: Bag, topic: str, fields: tuple[str, ...] = ()) -> Iterator[tuple[BagMessage, object]]:
    """Decoded messages of ``topic``; one that its schema cannot decode (another layout of the
    type on the wire, damage) is skipped and counted in ``bag.undecodable``.

    ``fields``: what the caller reads. The bag's own schema decides the decoded layout, so a
    damaged or foreign schema without one of them is a :class:`BagError`, not an AttributeError
    later.
    """
    dec = decoder()
    checked = not fields
    for m in bag.of(topic):
        try:
            value = dec(bag, m)
        except Exception:  # noqa: BLE001 - struct.error, McapROS2DecodeError, ...
            bag.undecodable[topic] = bag.undecodable.get(topic, 0) + 1
            continue
        if not checked:
            missing = [f for f in fields if not hasattr(value, f)]
            if missing:
                raise BagError(f"{bag.path}: the schema of {topic} ({m.type_name}) has no field "
                               f"{', '.join(missing)}: damaged, or another version of the type")
            checked = True
        yield m, value
