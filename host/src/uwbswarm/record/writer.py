"""Recorder: a drone's MCAP log, JSON messages on the topics of schemas.TOPICS.

Crash safety. An MCAP file's summary and indexes are only written by Writer.finish(), and a
chunk lives in memory until it is finalised; a reader that streams the data section recovers
every complete chunk of a file that was never finished (reference notes, section 6: 4869/5000
messages recovered from a writer killed without finish(); the open chunk was lost). So
maybe_flush() closes the open chunk every `flush_every_s`, writes it and fsyncs the file: a
daemon killed at any moment leaves a file readable up to its last flush. mcap 1.6.0's public
Writer.flush() does the chunk closing ("Finishes the chunk in progress, if any, writes
everything buffered so far to the output stream, and flushes the stream. This does not fsync"),
so no private member of the writer is touched; we add the fsync.

Rotation: with `rotate_bytes` or `rotate_after_s` the recorder finishes the file and opens the
next one (`flight.mcap`, `flight-001.mcap`, `flight-002.mcap`, ...), each a complete MCAP file
with its own schemas and channels. The size counts what is on disk, so a file ends up to one
chunk or one flush past `rotate_bytes`. An existing file is never overwritten: the next free
numbered name is taken instead (a daemon restarted after a crash keeps the crash's log).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any, Literal

from mcap.writer import CompressionType, Writer

from uwbswarm import __version__
from uwbswarm.record.jsonvalue import NotJsonError, to_json_value
from uwbswarm.record.schemas import TOPICS, Topic

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"
PROFILE = ""  # no well-known MCAP profile applies to JSON channels
METADATA_NAME = "uwbswarm"

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}


def _close_open_chunk(writer: Writer) -> None:
    """Write the chunk in progress and flush the stream (no fsync).

    Writer.flush() is public in mcap 1.6.0; 1.4.0 (foxglove/mcap master of August 2026) lacks
    it and closes a chunk only when it outgrows chunk_size (foxglove/mcap pull request 1839
    adds the method). So the recorder needs mcap >= 1.6.0.
    tests/host/record/test_recorder.py fails if a later release stops closing the chunk.
    """
    flush = getattr(writer, "flush", None)
    if flush is None:
        raise RuntimeError("this mcap has no Writer.flush(): uwbswarm's recorder needs mcap >= 1.6.0")
    flush()


def log_time_ns(now_s: float) -> int:
    """The daemon clock in seconds → MCAP log time (uint64 nanoseconds)."""
    if isinstance(now_s, bool) or not isinstance(now_s, int | float) or not math.isfinite(now_s) \
            or now_s < 0:
        raise ValueError(f"now_s must be a finite number of seconds >= 0, got {now_s!r}")
    return round(now_s * 1e9)


def numbered_path(path: Path, number: int) -> Path:
    """flight.mcap → flight-001.mcap (number 0 is the path itself)."""
    return path if number == 0 else path.with_name(f"{path.stem}-{number:03d}{path.suffix}")


class Recorder:
    """Writes one drone's log. Not thread-safe: one owner (the daemon's loop) calls it.

    drone_id and `metadata` go into an MCAP metadata record named "uwbswarm" in every file.
    chunk_bytes: a chunk is also closed when it grows past this (uncompressed) size.
    """

    def __init__(self, path: str | Path, *, drone_id: int, flush_every_s: float = 1.0,
                 metadata: Mapping[str, str] = {},
                 rotate_bytes: int | None = None, rotate_after_s: float | None = None,
                 chunk_bytes: int = 1024 * 1024,
                 compression: Literal["zstd", "lz4", "none"] = "zstd") -> None:
        if not math.isfinite(flush_every_s) or flush_every_s <= 0:
            raise ValueError(f"flush_every_s must be a positive number of seconds, got {flush_every_s}")
        if rotate_bytes is not None and rotate_bytes <= 0:
            raise ValueError(f"rotate_bytes must be positive, got {rotate_bytes}")
        if rotate_after_s is not None and not (math.isfinite(rotate_after_s) and rotate_after_s > 0):
            raise ValueError(f"rotate_after_s must be a positive number of seconds, got {rotate_after_s}")
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of {', '.join(_COMPRESSION)}, got {compression!r}")
        self._base = Path(path)
        self._drone_id = int(drone_id)
        self._flush_every_s = float(flush_every_s)
        self._metadata = {"drone_id": str(self._drone_id), "uwbswarm_version": __version__,
                          **{str(k): str(v) for k, v in metadata.items()}}
        self._rotate_bytes = rotate_bytes
        self._rotate_after_s = rotate_after_s
        self._chunk_bytes = int(chunk_bytes)
        self._compression = _COMPRESSION[compression]
        self._next_number = 0
        self.paths: list[Path] = []  # every file written, in order; the last one is open
        self.messages_written = 0  # over all files
        self.messages_flushed = 0  # of which on disk (fsynced) as of the last flush
        self.flushes = 0
        self._closed = False
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._channels: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._file_started_s: float | None = None
        self._last_flush_s: float | None = None
        self._open_next()

    # -- public API --------------------------------------------------------------------------

    @property
    def path(self) -> Path:
        """The file being written now."""
        return self.paths[-1]

    def write(self, topic: str, now_s: float, message: Mapping[str, Any]) -> None:
        """Record `message` on `topic` at the daemon time `now_s` (also its "t_s" unless given).

        A topic not in TOPICS or a message without a required key of its schema is a programming
        error: ValueError naming the topic and the key. NaN and infinities are written as null.
        """
        spec = TOPICS.get(topic)
        if spec is None:
            raise ValueError(f"unknown topic {topic!r} (known: {', '.join(TOPICS)})")
        if not isinstance(message, Mapping):
            raise ValueError(f"{topic}: a message must be a mapping, got {type(message).__name__}")
        for key in spec.required:
            if key not in message:
                raise ValueError(f"{topic}: message lacks required key {key!r} "
                                 f"(schema {spec.schema_name})")
        time_ns = log_time_ns(now_s)
        self._check_open()
        try:
            value = to_json_value(message)
        except NotJsonError as error:
            raise ValueError(f"{topic}: {error}") from None
        value.setdefault("t_s", float(now_s))
        data = json.dumps(value, allow_nan=False, separators=(",", ":")).encode()
        if self._file_started_s is None:
            self._file_started_s = float(now_s)
        if self._last_flush_s is None:
            self._last_flush_s = float(now_s)
        if self._rotation_due(now_s):
            self._rotate(now_s)
        channel_id = self._channel(spec)
        assert self._writer is not None
        self._writer.add_message(channel_id, log_time=time_ns, data=data, publish_time=time_ns,
                                 sequence=self.messages_written & 0xFFFFFFFF)
        self.messages_written += 1

    def maybe_flush(self, now_s: float) -> bool:
        """Close the open chunk, write it and fsync, if flush_every_s has passed since the last
        flush (or the first message). True when it flushed."""
        if self._closed:
            return False
        if self._last_flush_s is None:
            self._last_flush_s = float(now_s)
            return False
        if now_s - self._last_flush_s < self._flush_every_s:
            return False
        self._last_flush_s = float(now_s)
        if self.messages_flushed == self.messages_written:
            return False  # nothing new: spare the disk an fsync
        self.flush()
        return True

    def flush(self) -> None:
        """Close the open chunk, write everything and fsync the file now."""
        self._check_open()
        assert self._writer is not None and self._stream is not None
        _close_open_chunk(self._writer)
        os.fsync(self._stream.fileno())
        self.messages_flushed = self.messages_written
        self.flushes += 1

    def close(self) -> None:
        """Finish the file (summary, indexes, footer), fsync and close it. Idempotent."""
        if self._closed:
            return
        self._finish_file()
        self._closed = True
        self.messages_flushed = self.messages_written

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- files -------------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"the recorder of {self._base} is closed")

    def _open_next(self) -> None:
        while True:
            path = numbered_path(self._base, self._next_number)
            self._next_number += 1
            try:
                stream = open(path, "xb")  # noqa: SIM115 (owned until _finish_file closes it)
            except FileExistsError:
                continue
            break
        self._stream = stream
        self.paths.append(path)
        self._writer = Writer(stream, chunk_size=self._chunk_bytes, compression=self._compression)
        self._writer.start(profile=PROFILE, library=f"uwbswarm {__version__}")
        self._writer.add_metadata(METADATA_NAME, dict(self._metadata))
        # On disk at once: a daemon killed before its first flush leaves a valid, empty log.
        stream.flush()
        os.fsync(stream.fileno())
        self._channels = {}
        self._schema_ids = {}  # /board/rx and /board/tx share one schema record
        self._file_started_s = None

    def _finish_file(self) -> None:
        assert self._writer is not None and self._stream is not None
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        self._writer = None
        self._stream = None

    def _rotation_due(self, now_s: float) -> bool:
        if self._channels == {}:
            return False  # nothing in this file yet: rotating would leave it empty
        assert self._stream is not None
        if self._rotate_bytes is not None and self._stream.tell() >= self._rotate_bytes:
            return True
        return (self._rotate_after_s is not None and self._file_started_s is not None
                and now_s - self._file_started_s >= self._rotate_after_s)

    def _rotate(self, now_s: float) -> None:
        self._finish_file()
        self.messages_flushed = self.messages_written
        self._open_next()
        self._file_started_s = float(now_s)

    def _channel(self, spec: Topic) -> int:
        """The channel of a topic in the current file, registered (with its schema) on first use,
        so a log lists exactly the topics it holds."""
        channel_id = self._channels.get(spec.name)
        if channel_id is None:
            assert self._writer is not None
            schema_id = self._schema_ids.get(spec.schema_name)
            if schema_id is None:
                schema_id = self._writer.register_schema(
                    spec.schema_name, SCHEMA_ENCODING, json.dumps(spec.schema).encode())
                self._schema_ids[spec.schema_name] = schema_id
            channel_id = self._writer.register_channel(spec.name, MESSAGE_ENCODING, schema_id)
            self._channels[spec.name] = channel_id
        return channel_id

