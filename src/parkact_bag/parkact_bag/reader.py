"""Reading rosbag2-compatible MCAP, and recovering unfinalised files. No rclpy.

A file cut short (the recorder killed) has no summary: :func:`read_bag` then reads the chunks
that are complete, says so, and never modifies the file.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from .schema import BagError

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
    metadata: dict = field(default_factory=dict)       # MCAP metadata records: name -> {key: value}

    def of(self, topic: str) -> list[BagMessage]:
        return [m for m in self.messages if m.topic == topic]

    def count_undecodable(self, topic: str) -> None:
        """One more message of ``topic`` that its schema cannot decode, or that decodes to
        values no message carries (damage): skipped by the reader, reported by ``report``."""
        self.undecodable[topic] = self.undecodable.get(topic, 0) + 1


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
        metadata = {}
        schemas, topic_types, qos, msgs = {}, {}, {}, []
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                raise McapError("no summary")
            it = reader.iter_messages(topics=topics)
            for schema, channel, message in it:
                _collect(schema, channel, message, schemas, topic_types, qos, msgs)
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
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
    return Bag(path, topic_types, qos, schemas, msgs, recovered, note, metadata=metadata)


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
            # (the factory keeps a decoder per schema id: one id for every type decoded the
            # second type with the first's layout)
            fn = factory.decoder_for("cdr", Schema(id=len(cache) + 1, name=m.type_name, encoding="ros2msg",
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
            bag.count_undecodable(topic)
            continue
        if not checked:
            missing = [f for f in fields if not hasattr(value, f)]
            if missing:
                raise BagError(f"{bag.path}: the schema of {topic} ({m.type_name}) has no field "
                               f"{', '.join(missing)}: damaged, or another version of the type")
            checked = True
        yield m, value
