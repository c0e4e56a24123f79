"""Serial framing: header, payload and CRC-32C, COBS-encoded, each frame ended by a zero byte.

`encode_frame` builds one frame; `FrameDecoder` takes the byte stream in chunks of any size and
yields decoded frames and errors, resynchronizing at the next zero byte after any damage.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from ._generated import (
    MAX_PAYLOAD_BYTES,
    MESSAGES_BY_ID,
    PROTOCOL_VERSION_MAJOR,
    SERIAL_CRC_BYTES,
    SERIAL_HEADER_BYTES,
    ErrorCode,
    Hello,
)
from .cobs import CobsError, cobs_decode, cobs_encode
from .codec import decode_payload, encode_payload, message_spec
from .crc32c import crc32c
from .errors import ProtocolError

_HEADER = struct.Struct("<BBBH")
_CRC = struct.Struct("<I")
MAX_RAW_FRAME_BYTES = SERIAL_HEADER_BYTES + MAX_PAYLOAD_BYTES + SERIAL_CRC_BYTES
# COBS adds one code byte per 254 data bytes, plus the first.
MAX_ENCODED_FRAME_BYTES = MAX_RAW_FRAME_BYTES + (MAX_RAW_FRAME_BYTES + 253) // 254


@dataclass(frozen=True)
class Frame:
    """One decoded frame: the message object, its id and the sender's sequence number."""

    msg_id: int
    seq: int
    message: Any
    # the frame as it was on the wire (COBS, with its delimiter) when a FrameDecoder read it:
    # what a log keeps of it
    encoded: bytes = field(default=b"", compare=False, repr=False)


@dataclass(frozen=True)
class FrameError:
    """One rejected frame: the spec's error code, what was wrong, and the raw bytes."""

    code: ErrorCode
    detail: str
    raw: bytes


def encode_raw_frame(
    msg_id: int, seq: int, payload: bytes, *, version_major: int = PROTOCOL_VERSION_MAJOR
) -> bytes:
    """Header + payload + CRC, before COBS. Exposed for test vectors (other versions, bad ids)."""
    if not 0 <= seq <= 0xFF:
        raise ValueError(f"seq {seq} does not fit one byte")
    body = _HEADER.pack(version_major, msg_id, seq, len(payload)) + payload
    return body + _CRC.pack(crc32c(body))


def encode_frame(message: Any, seq: int) -> bytes:
    """A message as one serial frame, delimiter included."""
    spec = message_spec(message)
    payload = encode_payload(message)
    return cobs_encode(encode_raw_frame(spec.msg_id, seq, payload)) + b"\x00"


def decode_raw_frame(raw: bytes, *, expect_direction: str | None = None,
                     check_identity: bool = False) -> Frame:
    """Check and decode one frame after COBS decoding (header + payload + CRC).

    check_identity: a hello from a board built from another spec is refused with a message that
    says so (code unsupported_version), read from the hello's fixed prefix before its other
    fields, which such a board may lay out differently."""
    if len(raw) > MAX_RAW_FRAME_BYTES:
        raise ProtocolError(ErrorCode.OVERSIZE, f"{len(raw)} bytes, at most {MAX_RAW_FRAME_BYTES}")
    if len(raw) < SERIAL_HEADER_BYTES + SERIAL_CRC_BYTES:
        raise ProtocolError(
            ErrorCode.TRUNCATED,
            f"{len(raw)} bytes, a frame has at least {SERIAL_HEADER_BYTES + SERIAL_CRC_BYTES}",
        )
    body, crc_bytes = raw[:-SERIAL_CRC_BYTES], raw[-SERIAL_CRC_BYTES:]
    expected = _CRC.unpack(crc_bytes)[0]
    actual = crc32c(body)
    if actual != expected:
        raise ProtocolError(
            ErrorCode.CRC_MISMATCH, f"CRC-32C 0x{actual:08x}, the frame says 0x{expected:08x}"
        )
    version, msg_id, seq, payload_len = _HEADER.unpack(body[:SERIAL_HEADER_BYTES])
    if version != PROTOCOL_VERSION_MAJOR:
        raise ProtocolError(
            ErrorCode.UNSUPPORTED_VERSION,
            f"protocol version {version}, this host speaks {PROTOCOL_VERSION_MAJOR}",
        )
    spec = MESSAGES_BY_ID.get(msg_id)
    if spec is None:
        raise ProtocolError(ErrorCode.UNKNOWN_MESSAGE, f"message id 0x{msg_id:02x} is not in the spec")
    if expect_direction is not None and spec.direction != expect_direction:
        raise ProtocolError(
            ErrorCode.WRONG_DIRECTION, f"{spec.name} is sent {spec.direction}, not {expect_direction}"
        )
    payload = body[SERIAL_HEADER_BYTES:]
    if check_identity and msg_id == Hello.MSG_ID:
        from .identity import SpecMismatchError, read_identity
        from .identity import check_identity as check

        try:
            check(read_identity(payload))
        except SpecMismatchError as error:
            raise ProtocolError(ErrorCode.UNSUPPORTED_VERSION, str(error)) from None
    if payload_len != len(payload):
        raise ProtocolError(
            ErrorCode.BAD_LENGTH, f"payload_len {payload_len}, the frame carries {len(payload)}"
        )
    return Frame(msg_id, seq, decode_payload(msg_id, payload))


def decode_frame(frame: bytes, *, expect_direction: str | None = None,
                 check_identity: bool = False) -> Frame:
    """Decode one complete encoded frame, with or without its trailing delimiter."""
    if frame.endswith(b"\x00"):
        frame = frame[:-1]
    if len(frame) > MAX_ENCODED_FRAME_BYTES:
        raise ProtocolError(
            ErrorCode.OVERSIZE, f"{len(frame)} encoded bytes, at most {MAX_ENCODED_FRAME_BYTES}"
        )
    try:
        raw = cobs_decode(frame)
    except CobsError as error:
        raise ProtocolError(ErrorCode.COBS_ERROR, str(error)) from None
    return decode_raw_frame(raw, expect_direction=expect_direction, check_identity=check_identity)


class FrameDecoder:
    """Streaming decoder: feed bytes as they arrive, get frames and errors in stream order.

    Memory is bounded: at most one maximum-size encoded frame is buffered; a longer run of
    non-zero bytes is reported once as oversize and skipped up to the next delimiter.
    """

    def __init__(self, *, expect_direction: str | None = None, check_identity: bool = False) -> None:
        """check_identity: refuse, in plain words, a hello from a board of another spec (a host
        talking to a board sets it; tools that read any stream, such as the vector tests, do not)."""
        self._expect_direction = expect_direction
        self._check_identity = check_identity
        self._buffer = bytearray()
        self._discarding = False
        self.frames_ok = 0
        self.frames_rejected = 0
        self.bytes_discarded = 0

    def feed(self, data: bytes | bytearray | memoryview) -> Iterator[Frame | FrameError]:
        view = bytes(data)
        start = 0
        while start <= len(view):
            end = view.find(b"\x00", start)
            piece = view[start:] if end < 0 else view[start:end]
            if not self._discarding:
                self._buffer += piece
                if len(self._buffer) > MAX_ENCODED_FRAME_BYTES:
                    self.frames_rejected += 1
                    self.bytes_discarded += len(self._buffer)
                    yield FrameError(
                        ErrorCode.OVERSIZE,
                        f"more than {MAX_ENCODED_FRAME_BYTES} bytes without a delimiter",
                        bytes(self._buffer[:64]),
                    )
                    self._buffer.clear()
                    self._discarding = True
            else:
                self.bytes_discarded += len(piece)
            if end < 0:
                break
            if self._discarding:
                self._discarding = False
            elif self._buffer:
                yield self._finish_frame(bytes(self._buffer))
            self._buffer.clear()
            start = end + 1

    def _finish_frame(self, encoded: bytes) -> Frame | FrameError:
        try:
            frame = decode_frame(encoded, expect_direction=self._expect_direction,
                                 check_identity=self._check_identity)
            frame = Frame(frame.msg_id, frame.seq, frame.message, encoded + b"\x00")
        except ProtocolError as error:
            self.frames_rejected += 1
            self.bytes_discarded += len(encoded) + 1
            return FrameError(error.code, error.detail, encoded)
        self.frames_ok += 1
        return frame
