"""Bodies of the operator commands the daemon acts on (protocol message send / command_received).

The protocol carries a command's parameters as opaque bytes; their layout is the hosts' business
and lives here, little-endian, fixed size per kind (PLAN: fixed size for its node count), so a
body of the wrong length is refused rather than guessed at. Every field is range-checked both
ways: `encode_body` refuses a value the body cannot carry, `decode_command` one a peer should not
have sent, each with a message naming the kind and the field.

Layouts (issue 7 contract):
- TAKEOFF: u16 altitude_dm
- FORM: u8 shape code, u16 spacing_dm, u16 altitude_dm, i32 centre_east_cm, i32 centre_north_cm,
  u16 heading_cdeg (clockwise from north)
- MOVE: i32 east_cm, i32 north_cm, i16 up_cm (the formation's centre moves by this)
- ROTATE: i16 by_cdeg (positive clockwise seen from above)
- HOLD, LAND, RETURN_AND_LAND: empty
- PLAN: u8 version (1), u16 plan_id, u32 start_swarm_ms (mod 2^32), u16 duration_ds, the FORM
  layout, u8 n, n node ids (u8) in target order: 25 + n bytes, 57 for 32 drones.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from uwbswarm_protocol import CommandKind

_TAKEOFF = struct.Struct("<H")  # altitude above the take-off spot, decimetres
# shape code, spacing_dm, altitude_dm, centre_east_cm, centre_north_cm, heading_cdeg
_FORM = struct.Struct("<BHHiiH")
_MOVE = struct.Struct("<iih")  # east_cm, north_cm, up_cm
_ROTATE = struct.Struct("<h")  # by_cdeg
_PLAN_HEAD = struct.Struct("<BHIH")  # version, plan_id, start_swarm_ms, duration_ds
_PLAN_FIXED = _PLAN_HEAD.size + _FORM.size + 1  # ... then u8 n, then n node ids
_EMPTY_KINDS = (CommandKind.HOLD, CommandKind.LAND, CommandKind.RETURN_AND_LAND)

PLAN_VERSION = 1
MAX_BODY_BYTES = 200  # protocol SPEC: command body 0 ... 200 bytes
MAX_NODE_ID = 31  # protocol SPEC: node ids are u8 0 ... 31
MAX_PLAN_NODES = MAX_NODE_ID + 1
SHAPE_CODES: dict[str, int] = {"polygon": 0, "pair": 1, "single": 2, "line": 3, "v": 4, "grid": 5}
SHAPE_NAMES: dict[int, str] = {code: name for name, code in SHAPE_CODES.items()}

# The range of each field as the body carries it (wire units), and its physical range. Altitudes
# start at 1 m (as the take-off always did): a formation on the ground is not one.
_U16, _I16, _I32 = (0, 65535), (-32768, 32767), (-(2**31), 2**31 - 1)
MIN_ALTITUDE_M, MAX_ALTITUDE_M = 1.0, 6000.0
MAX_SPACING_M = 6553.5
MAX_DURATION_S = 6553.5
MAX_ROTATE_DEG = 327.67
_MS_WRAP = 2**32

_FIELDS: dict[CommandKind, tuple[str, ...]] = {
    CommandKind.TAKEOFF: ("altitude_m",),
    CommandKind.FORM: ("shape", "spacing_m", "altitude_m", "centre_enu_m", "heading_deg"),
    CommandKind.MOVE: ("by_enu_m",),
    CommandKind.ROTATE: ("by_deg",),
    CommandKind.HOLD: (),
    CommandKind.LAND: (),
    CommandKind.RETURN_AND_LAND: (),
    CommandKind.PLAN: ("plan_id", "start_swarm_s", "duration_s", "shape", "spacing_m", "altitude_m",
                       "centre_enu_m", "heading_deg", "node_ids"),
}


class CommandError(ValueError):
    """A command body that does not encode or decode; the text names the kind and what is wrong."""


@dataclass(frozen=True)
class Command:
    """One decoded command. Only the fields of its kind are set (the others are None):
    TAKEOFF altitude_m; FORM shape, spacing_m, altitude_m, centre_enu_m (east, north, altitude),
    heading_deg (clockwise from north, [0, 360)); MOVE by_enu_m; ROTATE by_deg (clockwise);
    PLAN the FORM fields plus plan_id, start_swarm_s (swarm time of the start as carried: ms mod
    2^32, so in [0, 4294967.296) s), duration_s and node_ids (in target order)."""

    kind: CommandKind
    seq: int
    origin_node: int
    altitude_m: float | None = None
    shape: str | None = None
    spacing_m: float | None = None
    centre_enu_m: tuple[float, float, float] | None = None
    heading_deg: float | None = None
    by_enu_m: tuple[float, float, float] | None = None
    by_deg: float | None = None
    plan_id: int | None = None
    start_swarm_s: float | None = None
    duration_s: float | None = None
    node_ids: tuple[int, ...] | None = None


def _name(kind: CommandKind) -> str:
    return kind.name.lower()


def _number(kind: CommandKind, field: str, value: Any) -> float:
    if value is None:
        raise CommandError(f"{_name(kind)} needs {field}")
    if isinstance(value, bool) or (not isinstance(value, int | float) and not hasattr(value, "__float__")):
        raise CommandError(f"{_name(kind)} {field} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise CommandError(f"{_name(kind)} {field} must be finite, got {value!r}")
    return number


def _scaled(kind: CommandKind, field: str, value: Any, scale: float, wire: tuple[int, int],
            low: float, high: float, unit: str) -> int:
    """The wire integer for a physical value, refused outside [low, high] (within the wire range)."""
    number = _number(kind, field, value)
    if not low <= number <= high:
        raise CommandError(f"{_name(kind)} {field} must be between {low:.10g} and {high:.10g} {unit}, "
                           f"got {number:.10g}")
    whole = round(number * scale)
    if not wire[0] <= whole <= wire[1]:  # only at the edges, by rounding
        raise CommandError(f"{_name(kind)} {field} {number:g} {unit} does not fit the body")
    return whole


def _vector(kind: CommandKind, field: str, value: Any, sizes: tuple[int, ...]) -> tuple[float, ...]:
    if value is None:
        raise CommandError(f"{_name(kind)} needs {field}")
    try:
        items = tuple(value)
    except TypeError:
        raise CommandError(f"{_name(kind)} {field} must be {' or '.join(map(str, sizes))} numbers, "
                           f"got {value!r}") from None
    if len(items) not in sizes:
        raise CommandError(f"{_name(kind)} {field} must be {' or '.join(map(str, sizes))} numbers, "
                           f"got {len(items)}")
    return tuple(_number(kind, f"{field}[{k}]", x) for k, x in enumerate(items))


def _shape_code(kind: CommandKind, shape: Any) -> int:
    if not isinstance(shape, str) or shape not in SHAPE_CODES:
        raise CommandError(f"{_name(kind)} shape must be one of {', '.join(SHAPE_CODES)}, got {shape!r}")
    return SHAPE_CODES[shape]


def _heading_cdeg(kind: CommandKind, value: Any) -> int:
    # a heading is an angle: any finite value is meaningful and taken modulo 360 degrees
    return round(_number(kind, "heading_deg", value) % 360.0 * 100) % 36000


def _pack_form(kind: CommandKind, fields: dict[str, Any]) -> bytes:
    centre = _vector(kind, "centre_enu_m", fields.get("centre_enu_m"), (2, 3))
    altitude = fields.get("altitude_m")
    if len(centre) == 3:
        if altitude is not None and _number(kind, "altitude_m", altitude) != centre[2]:
            raise CommandError(f"{_name(kind)} altitude_m {altitude} and the height of centre_enu_m "
                               f"{centre[2]} disagree")
        altitude = centre[2]
    return _FORM.pack(
        _shape_code(kind, fields.get("shape")),
        _scaled(kind, "spacing_m", fields.get("spacing_m"), 10, _U16, 0.1, MAX_SPACING_M, "m"),
        _scaled(kind, "altitude_m", altitude, 10, _U16, MIN_ALTITUDE_M, MAX_ALTITUDE_M, "m"),
        _scaled(kind, "centre_enu_m[0]", centre[0], 100, _I32, -2e7, 2e7, "m"),
        _scaled(kind, "centre_enu_m[1]", centre[1], 100, _I32, -2e7, 2e7, "m"),
        _heading_cdeg(kind, fields.get("heading_deg")))


def _whole(value: Any) -> bool:
    return not isinstance(value, bool) and (isinstance(value, int) or hasattr(value, "__index__"))


def _node_ids(kind: CommandKind, value: Any) -> tuple[int, ...]:
    if value is None:
        raise CommandError(f"{_name(kind)} needs node_ids")
    try:
        ids = tuple(value)
    except TypeError:
        raise CommandError(f"{_name(kind)} node_ids must be a sequence of node ids, got {value!r}") from None
    if not 1 <= len(ids) <= MAX_PLAN_NODES:
        raise CommandError(f"{_name(kind)} node_ids must list 1 to {MAX_PLAN_NODES} nodes, got {len(ids)}")
    for node in ids:
        if not _whole(node):
            raise CommandError(f"{_name(kind)} node_ids must be whole numbers, got {node!r}")
        if not 0 <= int(node) <= MAX_NODE_ID:
            raise CommandError(f"{_name(kind)} node_ids must be within 0..{MAX_NODE_ID}, got {node}")
    ids = tuple(int(node) for node in ids)
    if len(set(ids)) != len(ids):
        twice = sorted({node for node in ids if ids.count(node) > 1})
        raise CommandError(f"{_name(kind)} node_ids lists node(s) {twice} more than once")
    return ids


def encode_body(kind: CommandKind, **fields: Any) -> bytes:
    """The body of a `kind` command. Fields (None means absent): TAKEOFF altitude_m; FORM shape
    (one of SHAPE_CODES), spacing_m, altitude_m, centre_enu_m ((east, north) or (east, north, up)
    with up the altitude), heading_deg (clockwise from north, taken modulo 360); MOVE by_enu_m
    ((east, north) or (east, north, up)); ROTATE by_deg (clockwise); PLAN plan_id (1..65535),
    start_swarm_s (carried in ms mod 2^32), duration_s, the FORM fields, node_ids (target order).
    Raises CommandError naming the kind and the field for anything the body cannot carry."""
    if kind not in _FIELDS:
        raise CommandError(f"command {_name(kind)} is not handled by this daemon")
    given = {k: v for k, v in fields.items() if v is not None}
    unknown = sorted(set(given) - set(_FIELDS[kind]))
    if unknown:
        raise CommandError(f"{_name(kind)} takes {', '.join(_FIELDS[kind]) or 'no fields'}, "
                           f"not {', '.join(unknown)}")
    if kind is CommandKind.TAKEOFF:
        altitude = given.get("altitude_m")
        if altitude is None:
            raise CommandError(f"takeoff needs an altitude between 1 and 6000 m, got {altitude}")
        return _TAKEOFF.pack(_scaled(kind, "altitude_m", altitude, 10, _U16, MIN_ALTITUDE_M,
                                     MAX_ALTITUDE_M, "m"))
    if kind in _EMPTY_KINDS:
        return b""
    if kind is CommandKind.FORM:
        return _pack_form(kind, given)
    if kind is CommandKind.MOVE:
        by = _vector(kind, "by_enu_m", given.get("by_enu_m"), (2, 3))
        up = by[2] if len(by) == 3 else 0.0
        return _MOVE.pack(_scaled(kind, "by_enu_m[0]", by[0], 100, _I32, -2e7, 2e7, "m"),
                          _scaled(kind, "by_enu_m[1]", by[1], 100, _I32, -2e7, 2e7, "m"),
                          _scaled(kind, "by_enu_m[2]", up, 100, _I16, -327.68, 327.67, "m"))
    if kind is CommandKind.ROTATE:
        return _ROTATE.pack(_scaled(kind, "by_deg", given.get("by_deg"), 100, _I16, -MAX_ROTATE_DEG,
                                    MAX_ROTATE_DEG, "degrees"))
    # PLAN
    plan_id = given.get("plan_id")
    if not _whole(plan_id) or not 1 <= int(plan_id) <= 65535:
        raise CommandError(f"plan plan_id must be a whole number within 1..65535, got {plan_id!r}")
    start_ms = round(_number(kind, "start_swarm_s", given.get("start_swarm_s")) * 1000) % _MS_WRAP
    duration_ds = _scaled(kind, "duration_s", given.get("duration_s"), 10, _U16, 0.0, MAX_DURATION_S, "s")
    ids = _node_ids(kind, given.get("node_ids"))
    body = (_PLAN_HEAD.pack(PLAN_VERSION, int(plan_id), start_ms, duration_ds) + _pack_form(kind, given)
            + bytes([len(ids), *ids]))
    assert len(body) <= MAX_BODY_BYTES
    return body


def _unpack_form(kind: CommandKind, body: bytes) -> dict[str, Any]:
    code, spacing_dm, altitude_dm, east_cm, north_cm, heading_cdeg = _FORM.unpack(body)
    if code not in SHAPE_NAMES:
        raise CommandError(f"{_name(kind)} shape code {code} is unknown (known: "
                           f"{', '.join(f'{c} {n}' for c, n in SHAPE_NAMES.items())})")
    if spacing_dm < 1:
        raise CommandError(f"{_name(kind)} spacing_m {spacing_dm / 10:g} m is not positive")
    if not MIN_ALTITUDE_M * 10 <= altitude_dm <= MAX_ALTITUDE_M * 10:
        raise CommandError(f"{_name(kind)} altitude_m {altitude_dm / 10:g} m is outside "
                           f"{MIN_ALTITUDE_M:g}..{MAX_ALTITUDE_M:g} m")
    if not -2e9 <= east_cm <= 2e9 or not -2e9 <= north_cm <= 2e9:
        raise CommandError(f"{_name(kind)} centre_enu_m ({east_cm / 100:g}, {north_cm / 100:g}) m is "
                           f"beyond 20000 km")
    if heading_cdeg >= 36000:
        raise CommandError(f"{_name(kind)} heading_deg {heading_cdeg / 100:g} is not below 360")
    altitude_m = altitude_dm / 10.0
    return {"shape": SHAPE_NAMES[code], "spacing_m": spacing_dm / 10.0, "altitude_m": altitude_m,
            "centre_enu_m": (east_cm / 100.0, north_cm / 100.0, altitude_m),
            "heading_deg": heading_cdeg / 100.0}


def _expect_size(kind: CommandKind, body: bytes, size: int) -> None:
    if len(body) != size:
        raise CommandError(f"{_name(kind)} body has {len(body)} bytes, expected {size}")


def decode_command(kind: CommandKind, seq: int, origin_node: int, body: bytes) -> Command:
    """The command a body of `kind` carries; CommandError naming the kind and what is wrong."""
    if kind is CommandKind.TAKEOFF:
        if len(body) != _TAKEOFF.size:
            raise CommandError(f"takeoff body has {len(body)} bytes, expected {_TAKEOFF.size}")
        (altitude_dm,) = _TAKEOFF.unpack(body)
        if altitude_dm < 10:
            raise CommandError(f"takeoff altitude {altitude_dm / 10:g} m is below 1 m")
        if altitude_dm > MAX_ALTITUDE_M * 10:
            raise CommandError(f"takeoff altitude {altitude_dm / 10:g} m is above {MAX_ALTITUDE_M:g} m")
        return Command(kind, seq, origin_node, altitude_dm / 10.0)
    if kind in _EMPTY_KINDS:
        if body:
            raise CommandError(f"{kind.name.lower()} takes no parameters, got {len(body)} bytes")
        return Command(kind, seq, origin_node)
    if kind is CommandKind.FORM:
        _expect_size(kind, body, _FORM.size)
        return Command(kind, seq, origin_node, **_unpack_form(kind, body))
    if kind is CommandKind.MOVE:
        _expect_size(kind, body, _MOVE.size)
        east_cm, north_cm, up_cm = _MOVE.unpack(body)
        if not -2e9 <= east_cm <= 2e9 or not -2e9 <= north_cm <= 2e9:
            raise CommandError(f"move by_enu_m ({east_cm / 100:g}, {north_cm / 100:g}) m is beyond 20000 km")
        return Command(kind, seq, origin_node, by_enu_m=(east_cm / 100.0, north_cm / 100.0, up_cm / 100.0))
    if kind is CommandKind.ROTATE:
        _expect_size(kind, body, _ROTATE.size)
        (by_cdeg,) = _ROTATE.unpack(body)
        if abs(by_cdeg) > MAX_ROTATE_DEG * 100:
            raise CommandError(f"rotate by_deg {by_cdeg / 100:g} is beyond +-{MAX_ROTATE_DEG:g} degrees")
        return Command(kind, seq, origin_node, by_deg=by_cdeg / 100.0)
    if kind is CommandKind.PLAN:
        if len(body) < _PLAN_FIXED:
            raise CommandError(f"plan body has {len(body)} bytes, expected at least {_PLAN_FIXED + 1}")
        version, plan_id, start_ms, duration_ds = _PLAN_HEAD.unpack_from(body)
        if version != PLAN_VERSION:
            raise CommandError(f"plan version {version} is not understood (this daemon reads version "
                               f"{PLAN_VERSION})")
        count = body[_PLAN_FIXED - 1]
        _expect_size(kind, body, _PLAN_FIXED + count)
        if plan_id < 1:
            raise CommandError("plan plan_id 0 is not a plan (ids start at 1)")
        form = _unpack_form(kind, body[_PLAN_HEAD.size:_PLAN_HEAD.size + _FORM.size])
        ids = _node_ids(kind, body[_PLAN_FIXED:])
        return Command(kind, seq, origin_node, plan_id=plan_id, start_swarm_s=start_ms / 1000.0,
                       duration_s=duration_ds / 10.0, node_ids=ids, **form)
    raise CommandError(f"command {kind.name.lower()} is not handled by this daemon")


def command_fields(command: Command) -> dict[str, Any]:
    """The fields of a command that are set, as encode_body takes them (for logs and re-encoding)."""
    names: Sequence[str] = _FIELDS.get(command.kind, ())
    return {name: getattr(command, name) for name in names if getattr(command, name) is not None}
