"""read_log: every message of a log, complete or cut short by a killed daemon.

A finished file ends with a summary, a footer and the closing magic; a file whose writer was
killed ends after its last complete chunk, perhaps with part of a chunk after it. mcap's
seeking reader (make_reader) needs the summary and fails on such a file; its NonSeekingReader,
with log_time_order=False, streams the data section and recovers every complete chunk, then
raises EndOfFile (reference notes, section 6, verified with mcap 1.6.0). We stream the records
with the StreamReader under NonSeekingReader, which also gives the metadata records, and stop
at the first damaged record with the reason, keeping what came before it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import EndOfFile
from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

MCAP_MAGIC = b"\x89MCAP0\r\n"  # mcap.dev/spec: the 8 bytes a file starts and ends with


class LogError(ValueError):
    """The file cannot be read as an MCAP log (missing, not MCAP, damaged before any data)."""


@dataclass(frozen=True)
class LogMessage:
    topic: str
    log_time_ns: int
    data: Any  # the decoded JSON (None for a channel that is not JSON)
    sequence: int = 0

    @property
    def log_time_s(self) -> float:
        return self.log_time_ns * 1e-9


@dataclass(frozen=True)
class SchemaInfo:
    name: str
    encoding: str
    text: str  # the schema document as stored

    def document(self) -> Any:
        return json.loads(self.text) if self.encoding == "jsonschema" else None


@dataclass
class LogContents:
    path: Path
    messages: list[LogMessage]  # in file order (the order they were written)
    schemas: dict[str, SchemaInfo]  # topic -> its channel's schema
    encodings: dict[str, str]  # topic -> message encoding
    metadata: dict[str, dict[str, str]]  # metadata record name -> key/values
    complete: bool  # the file ends with its footer and magic
    stop_reason: str = ""  # why reading stopped early (empty when complete)
    profile: str = ""
    library: str = ""
    _by_topic: dict[str, list[LogMessage]] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        for message in self.messages:
            self._by_topic.setdefault(message.topic, []).append(message)

    @property
    def topics(self) -> list[str]:
        """Topics with a channel in the file (with or without messages)."""
        return list(self.schemas)

    def topic(self, name: str) -> list[LogMessage]:
        return self._by_topic.get(name, [])

    def has(self, name: str) -> bool:
        return bool(self._by_topic.get(name))

    @property
    def drone_id(self) -> str | None:
        return self.metadata.get("uwbswarm", {}).get("drone_id")

    @property
    def recovery(self) -> str:
        """One line: how much was read and, for a cut-short file, why it stopped."""
        count = len(self.messages)
        if self.complete:
            return f"complete, {count} messages"
        return f"truncated after {count} messages ({self.stop_reason})"


def read_log(path: str | Path) -> LogContents:
    """Read an MCAP log. Raises LogError when the file is missing, unreadable or not MCAP."""
    path = Path(path)
    try:
        stream = open(path, "rb")  # noqa: SIM115 (closed below)
    except OSError as error:
        raise LogError(f"{path}: cannot read: {error.strerror}") from None
    with stream:
        start = stream.read(len(MCAP_MAGIC))
        if start != MCAP_MAGIC:
            what = "the file is empty" if not start else f"it starts with {start!r}"
            raise LogError(f"{path}: not an MCAP file ({what}, not the MCAP magic)")
        stream.seek(0)
        return _read(path, stream)


def _read(path: Path, stream: Any) -> LogContents:
    schemas_by_id: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    topic_schemas: dict[str, SchemaInfo] = {}
    encodings: dict[str, str] = {}
    metadata: dict[str, dict[str, str]] = {}
    messages: list[LogMessage] = []
    header: Header | None = None
    complete = False
    reason = ""
    size = os.fstat(stream.fileno()).st_size
    good_end = 0  # file offset after the last record read whole (a chunk's records: its end)
    try:
        for record in StreamReader(stream, validate_crcs=True).records:
            good_end = stream.tell()
            if isinstance(record, Header):
                header = record
            elif isinstance(record, Schema):
                schemas_by_id[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                schema = schemas_by_id.get(record.schema_id)
                topic_schemas[record.topic] = (SchemaInfo(schema.name, schema.encoding,
                                                          schema.data.decode("utf-8", "replace"))
                                               if schema else SchemaInfo("", "", ""))
                encodings[record.topic] = record.message_encoding
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    reason = f"message {len(messages)} on unknown channel {record.channel_id}"
                    break
                data = None
                if channel.message_encoding == "json":
                    try:
                        data = json.loads(record.data)
                    except (ValueError, UnicodeDecodeError):
                        reason = (f"message {len(messages)} on {channel.topic} is not valid JSON")
                        break
                messages.append(LogMessage(channel.topic, record.log_time, data, record.sequence))
            elif isinstance(record, Metadata):
                metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Footer):
                complete = True
    except EndOfFile:
        reason = _cut_short(complete, good_end, size)
    except Exception as error:
        # A damaged tail can raise anything the record parsers and decompressors raise: a CRC
        # mismatch, a record length beyond reason, zstd refusing a half-written frame, struct or
        # UnicodeDecodeError on garbage. What came before it is kept. A parser that ran into the
        # end of the file met a record cut short, not garbage.
        if complete or stream.tell() >= size:
            reason = _cut_short(complete, good_end, size)
        else:
            reason = f"damaged record after the last good one: {type(error).__name__}: {error}"
    if reason:
        complete = False
    if header is None:
        raise LogError(f"{path}: not an MCAP file (no header record)")
    return LogContents(path, messages, topic_schemas, encodings, metadata, complete, reason,
                       header.profile, header.library)


def _cut_short(footer_seen: bool, good_end: int, size: int) -> str:
    if footer_seen:
        return "the file ends without its closing magic (or with a damaged one)"
    if good_end >= size:
        return "the file ends after its last complete chunk: the writer never finished it"
    return (f"the last {size - good_end} bytes are an unfinished record: the writer stopped "
            f"while writing it")
