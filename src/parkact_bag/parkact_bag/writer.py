"""Writing rosbag2-compatible MCAP: profile ``ros2``, ``cdr`` messages with ``log_time`` = receive
time and ``publish_time`` = the header stamp, chunked (zstd or none), a summary with statistics."""
from __future__ import annotations

import os
from pathlib import Path

from .schema import BagError, first_field_is_stamp, schema_for, stamp_ns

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
            encoding, text = ("ros2msg", definition) if definition is not None else schema_for(type_name)
            self._schemas[type_name] = self._w.register_schema(type_name, encoding, text.encode())
            self.stamped[type_name] = encoding == "ros2msg" and first_field_is_stamp(text)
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

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """An MCAP metadata record (written with the summary's index)."""
        self._w.add_metadata(name, data)

    def close(self) -> None:
        if not self.finished:
            self.finished = True
            try:
                self._w.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
            finally:
                try:
                    self._file.close()
                except OSError:
                    pass           # (a full disk: the buffered tail is lost, the chunks before it are not)


