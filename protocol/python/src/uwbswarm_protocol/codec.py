"""Message payloads to bytes and back, driven by the generated field tables.

Encoding validates every value against the spec, so a host never puts on the wire what a board
would reject; decoding checks lengths, ranges, enums and flag sets, and rejects trailing bytes.
"""

from __future__ import annotations

import struct
from typing import Any

from ._generated import MESSAGES_BY_CLASS, MESSAGES_BY_ID, ErrorCode
from ._schema import FieldSpec, MessageSpec
from .errors import ProtocolError

_INT_FORMATS = {
    "u8": struct.Struct("<B"),
    "u16": struct.Struct("<H"),
    "u32": struct.Struct("<I"),
    "u64": struct.Struct("<Q"),
    "i8": struct.Struct("<b"),
    "i16": struct.Struct("<h"),
    "i32": struct.Struct("<i"),
    "i64": struct.Struct("<q"),
}


def _check_int(spec: FieldSpec, value: Any, where: str, validate: bool = True) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ProtocolError(ErrorCode.BAD_FIELD_VALUE, f"{where}: expected an integer, got {value!r}")
    number = int(value)
    if not validate:
        return number
    if spec.kind == "enum":
        if number not in spec.allowed:
            raise ProtocolError(
                ErrorCode.BAD_FIELD_VALUE, f"{where}: {number} is not a value of {spec.py_type.__name__}"
            )
    elif spec.kind == "flags":
        if number < 0 or number & ~spec.mask:
            raise ProtocolError(
                ErrorCode.BAD_FIELD_VALUE, f"{where}: 0x{number:x} has bits outside {spec.py_type.__name__}"
            )
    elif not spec.min <= number <= spec.max:
        raise ProtocolError(ErrorCode.BAD_FIELD_VALUE, f"{where}: {number} outside [{spec.min}, {spec.max}]")
    return number


def _encode_fields(
    fields: tuple[FieldSpec, ...], obj: Any, out: bytearray, where: str, validate: bool
) -> None:
    for spec in fields:
        value = getattr(obj, spec.name)
        place = f"{where}.{spec.name}"
        if spec.kind in ("int", "enum", "flags"):
            out += _INT_FORMATS[spec.base].pack(_check_int(spec, value, place, validate))
        elif spec.kind in ("str", "bytes"):
            if spec.kind == "str":
                if isinstance(value, bytes) and not validate:
                    data = value  # test vectors: deliberately malformed UTF-8
                elif not isinstance(value, str):
                    raise ProtocolError(ErrorCode.BAD_FIELD_VALUE, f"{place}: expected str")
                else:
                    data = value.encode("utf-8")
            else:
                if not isinstance(value, bytes | bytearray):
                    raise ProtocolError(ErrorCode.BAD_FIELD_VALUE, f"{place}: expected bytes")
                data = bytes(value)
            if spec.fixed_len:
                if len(data) != spec.fixed_len:
                    raise ProtocolError(
                        ErrorCode.BAD_FIELD_VALUE,
                        f"{place}: needs exactly {spec.fixed_len} bytes, got {len(data)}",
                    )
                out += data
            else:
                if len(data) > spec.max_len and validate:
                    raise ProtocolError(
                        ErrorCode.BAD_FIELD_VALUE, f"{place}: {len(data)} bytes, at most {spec.max_len}"
                    )
                out.append(len(data))
                out += data
        elif spec.kind == "struct":
            assert spec.struct is not None
            _encode_fields(spec.struct.fields, value, out, place, validate)
        else:  # array
            assert spec.struct is not None
            if len(value) > spec.max_len and validate:
                raise ProtocolError(
                    ErrorCode.BAD_FIELD_VALUE, f"{place}: {len(value)} entries, at most {spec.max_len}"
                )
            out.append(len(value))
            for index, element in enumerate(value):
                _encode_fields(spec.struct.fields, element, out, f"{place}[{index}]", validate)


class _Reader:
    __slots__ = ("data", "offset")

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.offset = 0

    def take(self, count: int, where: str) -> bytes:
        end = self.offset + count
        if end > len(self.data):
            raise ProtocolError(
                ErrorCode.BAD_LENGTH, f"{where}: payload ends at {len(self.data)} bytes, field needs {end}"
            )
        chunk = self.data[self.offset : end]
        self.offset = end
        return chunk


class _FastPathRefusedError(Exception):
    """A value the fast path will not accept; the general path then says what is wrong."""


class _FixedLayout:
    """A struct made only of integers and fixed structs, unpacked with one struct.Struct: a
    daemon decodes some 300 such entries per report, and walking them field by field costs a
    Raspberry Pi milliseconds. Values are checked exactly as the general path checks them."""

    __slots__ = ("build", "fmt")

    def __init__(self, fmt: struct.Struct, build: Any) -> None:
        self.fmt = fmt
        self.build = build


def _fixed_builder(fields: tuple[FieldSpec, ...], cls: Any, codes: list[str]) -> Any:
    steps: list[tuple[str, Any, FieldSpec]] = []
    for spec in fields:
        if spec.kind == "struct":
            assert spec.struct is not None
            sub = _fixed_builder(spec.struct.fields, spec.struct.cls, codes)
            if sub is None:
                return None
            steps.append((spec.name, sub, spec))
        elif spec.kind in ("int", "enum", "flags"):
            codes.append(_INT_FORMATS[spec.base].format[1:])
            steps.append((spec.name, None, spec))
        else:
            return None

    def build(values: tuple[int, ...], i: int) -> tuple[Any, int]:
        kwargs: dict[str, Any] = {}
        for name, sub, spec in steps:
            if sub is not None:
                kwargs[name], i = sub(values, i)
                continue
            number = values[i]
            i += 1
            if spec.kind == "enum":
                if number not in spec.allowed:
                    raise _FastPathRefusedError
            elif spec.kind == "flags":
                if number < 0 or number & ~spec.mask:
                    raise _FastPathRefusedError
            elif not spec.min <= number <= spec.max:
                raise _FastPathRefusedError
            kwargs[name] = spec.py_type(number) if spec.py_type is not None else number
        return cls(**kwargs), i

    return build


_FIXED: dict[int, _FixedLayout | None] = {}


def _fixed_layout(fields: tuple[FieldSpec, ...], cls: Any) -> _FixedLayout | None:
    key = id(fields)
    if key not in _FIXED:
        codes: list[str] = []
        build = _fixed_builder(fields, cls, codes)
        layout = (None if build is None or not codes
                  else _FixedLayout(struct.Struct("<" + "".join(codes)), build))
        _FIXED[key] = layout
    return _FIXED[key]


def _decode_fields(fields: tuple[FieldSpec, ...], cls: Any, reader: _Reader, where: str) -> Any:
    fixed = _fixed_layout(fields, cls)
    if fixed is not None and reader.offset + fixed.fmt.size <= len(reader.data):
        try:
            obj, _ = fixed.build(fixed.fmt.unpack_from(reader.data, reader.offset), 0)
        except _FastPathRefusedError:
            pass  # the general path below raises the precise error
        else:
            reader.offset += fixed.fmt.size
            return obj
    values: dict[str, Any] = {}
    for spec in fields:
        place = f"{where}.{spec.name}"
        if spec.kind in ("int", "enum", "flags"):
            fmt = _INT_FORMATS[spec.base]
            number = _check_int(spec, fmt.unpack(reader.take(fmt.size, place))[0], place)
            values[spec.name] = spec.py_type(number) if spec.py_type is not None else number
        elif spec.kind in ("str", "bytes"):
            if spec.fixed_len:
                data = reader.take(spec.fixed_len, place)
            else:
                length = reader.take(1, place)[0]
                if length > spec.max_len:
                    raise ProtocolError(
                        ErrorCode.BAD_FIELD_VALUE, f"{place}: length {length}, at most {spec.max_len}"
                    )
                data = reader.take(length, place)
            if spec.kind == "str":
                try:
                    values[spec.name] = data.decode("utf-8")
                except UnicodeDecodeError:
                    raise ProtocolError(ErrorCode.BAD_FIELD_VALUE, f"{place}: not UTF-8") from None
            else:
                values[spec.name] = data
        elif spec.kind == "struct":
            assert spec.struct is not None
            values[spec.name] = _decode_fields(spec.struct.fields, spec.struct.cls, reader, place)
        else:
            assert spec.struct is not None
            count = reader.take(1, place)[0]
            if count > spec.max_len:
                raise ProtocolError(
                    ErrorCode.BAD_FIELD_VALUE, f"{place}: {count} entries, at most {spec.max_len}"
                )
            values[spec.name] = [
                _decode_fields(spec.struct.fields, spec.struct.cls, reader, f"{place}[{i}]")
                for i in range(count)
            ]
    return cls(**values)


def message_spec(message: Any) -> MessageSpec:
    try:
        return MESSAGES_BY_CLASS[type(message)]
    except KeyError:
        raise TypeError(f"{type(message).__name__} is not a protocol message") from None


def encode_payload(message: Any, *, validate: bool = True) -> bytes:
    """The payload bytes of a message object, validated against the spec. `validate=False`
    exists for making negative test vectors; nothing else should use it."""
    spec = message_spec(message)
    out = bytearray()
    _encode_fields(spec.fields, message, out, spec.name, validate)
    return bytes(out)


def decode_payload(msg_id: int, payload: bytes, *, allow_zero_padding: bool = False) -> Any:
    """The message object for a payload. CAN FD single frames carry zero padding after the
    payload; only then may trailing bytes remain, and only zeros."""
    spec = MESSAGES_BY_ID.get(msg_id)
    if spec is None:
        raise ProtocolError(ErrorCode.UNKNOWN_MESSAGE, f"message id 0x{msg_id:02x} is not in the spec")
    reader = _Reader(bytes(payload))
    message = _decode_fields(spec.fields, spec.cls, reader, spec.name)
    rest = reader.data[reader.offset :]
    if rest and not (allow_zero_padding and not any(rest)):
        raise ProtocolError(ErrorCode.BAD_LENGTH, f"{spec.name}: {len(rest)} bytes after the last field")
    return message
