"""Bodies of the operator commands the daemon acts on (protocol message send / command_received).

The protocol carries a command's parameters as opaque bytes; their layout is the hosts' business
and lives here, little-endian, fixed size per kind, so a body of the wrong length is refused
rather than guessed at.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from uwbswarm_protocol import CommandKind

_TAKEOFF = struct.Struct("<H")  # altitude above the take-off spot, decimetres
_EMPTY_KINDS = (CommandKind.HOLD, CommandKind.LAND, CommandKind.RETURN_AND_LAND)


class CommandError(ValueError):
    """A command body that does not decode; the text names the kind and what is wrong."""


@dataclass(frozen=True)
class Command:
    kind: CommandKind
    seq: int
    origin_node: int
    altitude_m: float | None = None


def encode_body(kind: CommandKind, *, altitude_m: float | None = None) -> bytes:
    if kind is CommandKind.TAKEOFF:
        if altitude_m is None or not 1.0 <= altitude_m <= 6000.0:
            raise CommandError(f"takeoff needs an altitude between 1 and 6000 m, got {altitude_m}")
        return _TAKEOFF.pack(round(altitude_m * 10))
    if kind in _EMPTY_KINDS:
        return b""
    raise CommandError(f"command {kind.name.lower()} is not handled by this daemon")


def decode_command(kind: CommandKind, seq: int, origin_node: int, body: bytes) -> Command:
    if kind is CommandKind.TAKEOFF:
        if len(body) != _TAKEOFF.size:
            raise CommandError(f"takeoff body has {len(body)} bytes, expected {_TAKEOFF.size}")
        (altitude_dm,) = _TAKEOFF.unpack(body)
        if altitude_dm < 10:
            raise CommandError(f"takeoff altitude {altitude_dm / 10:g} m is below 1 m")
        return Command(kind, seq, origin_node, altitude_dm / 10.0)
    if kind in _EMPTY_KINDS:
        if body:
            raise CommandError(f"{kind.name.lower()} takes no parameters, got {len(body)} bytes")
        return Command(kind, seq, origin_node)
    raise CommandError(f"command {kind.name.lower()} is not handled by this daemon")
