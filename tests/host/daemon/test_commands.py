"""Command bodies: every kind round-trips on its wire grid, every bad field is refused by name."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from uwbswarm.daemon.commands import (
    MAX_BODY_BYTES,
    SHAPE_CODES,
    Command,
    CommandError,
    command_fields,
    decode_command,
    encode_body,
)
from uwbswarm_protocol import CommandKind as K

FORM = {"shape": "polygon", "spacing_m": 15.0, "altitude_m": 30.0, "centre_enu_m": (50.0, -20.0),
        "heading_deg": 45.0}
PLAN = {"plan_id": 7, "start_swarm_s": 123.456, "duration_s": 20.3, "node_ids": (4, 1, 9), **FORM}


def test_takeoff_hold_land_keep_their_api_and_bytes() -> None:
    body = encode_body(K.TAKEOFF, altitude_m=30.0)
    assert body == struct.pack("<H", 300)
    assert decode_command(K.TAKEOFF, 5, 0, body) == Command(K.TAKEOFF, 5, 0, 30.0)
    for kind in (K.HOLD, K.LAND, K.RETURN_AND_LAND):
        assert encode_body(kind) == b"" == encode_body(kind, altitude_m=None)
        assert decode_command(kind, 1, 2, b"") == Command(kind, 1, 2)
    with pytest.raises(CommandError, match="takeoff needs an altitude between 1 and 6000 m"):
        encode_body(K.TAKEOFF)
    with pytest.raises(CommandError, match="takeoff altitude_m must be between 1 and 6000 m, got 600000"):
        encode_body(K.TAKEOFF, altitude_m=600000.0)
    with pytest.raises(CommandError, match="hold takes no parameters, got 1 bytes"):
        decode_command(K.HOLD, 1, 0, b"\x00")


def test_form_move_rotate_plan_layouts_are_the_contracts() -> None:
    form = encode_body(K.FORM, **FORM)
    assert form == struct.pack("<BHHiiH", 0, 150, 300, 5000, -2000, 4500)
    command = decode_command(K.FORM, 3, 0, form)
    assert (command.shape, command.spacing_m, command.altitude_m, command.centre_enu_m,
            command.heading_deg) == ("polygon", 15.0, 30.0, (50.0, -20.0, 30.0), 45.0)
    assert encode_body(K.MOVE, by_enu_m=(100.0, -0.5, 2.25)) == struct.pack("<iih", 10000, -50, 225)
    assert decode_command(K.MOVE, 1, 0, encode_body(K.MOVE, by_enu_m=(1.0, 2.0))).by_enu_m == (1.0, 2.0, 0.0)
    assert encode_body(K.ROTATE, by_deg=-30.0) == struct.pack("<h", -3000)
    plan = encode_body(K.PLAN, **PLAN)
    assert plan == struct.pack("<BHIH", 1, 7, 123456, 203) + form + bytes([3, 4, 1, 9])
    decoded = decode_command(K.PLAN, 9, 4, plan)
    assert (decoded.plan_id, decoded.start_swarm_s, decoded.duration_s) == (7, 123.456, 20.3)
    assert decoded.node_ids == (4, 1, 9)
    assert encode_body(K.PLAN, **command_fields(decoded)) == plan
    # the biggest plan: all 32 node ids of the protocol
    biggest = encode_body(K.PLAN, **{**PLAN, "node_ids": tuple(range(31, -1, -1))})
    assert len(biggest) == 57 <= MAX_BODY_BYTES
    # a heading is an angle, taken modulo 360; a start in ms modulo 2^32
    west = encode_body(K.FORM, **{**FORM, "heading_deg": -90.0})
    assert decode_command(K.FORM, 0, 0, west).heading_deg == 270.0
    wrapped = encode_body(K.PLAN, **{**PLAN, "start_swarm_s": 2**32 / 1000 + 1.0})
    assert decode_command(K.PLAN, 0, 0, wrapped).start_swarm_s == 1.0


@pytest.mark.parametrize(("kind", "fields", "message"), [
    (K.FORM, {"shape": "hexagon"}, "form shape must be one of polygon, pair, single, line, v, grid"),
    (K.FORM, {"spacing_m": 0.0}, "form spacing_m must be between 0.1 and 6553.5 m"),
    (K.FORM, {"spacing_m": 7000.0}, "form spacing_m must be between"),
    (K.FORM, {"spacing_m": "wide"}, "form spacing_m must be a number, got 'wide'"),
    (K.FORM, {"spacing_m": True}, "form spacing_m must be a number"),
    (K.FORM, {"spacing_m": None}, "form needs spacing_m"),
    (K.FORM, {"altitude_m": 0.5}, "form altitude_m must be between 1 and 6000 m"),
    (K.FORM, {"altitude_m": float("inf")}, "form altitude_m must be finite"),
    (K.FORM, {"centre_enu_m": (1.0,)}, "form centre_enu_m must be 2 or 3 numbers, got 1"),
    (K.FORM, {"centre_enu_m": 5.0}, "form centre_enu_m must be 2 or 3 numbers"),
    (K.FORM, {"centre_enu_m": (3e7, 0.0)}, r"form centre_enu_m\[0\] must be between"),
    (K.FORM, {"centre_enu_m": (0.0, 0.0, 20.0)}, "form altitude_m 30.0 and the height of centre_enu_m 20.0"),
    (K.FORM, {"heading_deg": float("nan")}, "form heading_deg must be finite"),
    (K.FORM, {"by_deg": 3.0},
     "form takes shape, spacing_m, altitude_m, centre_enu_m, heading_deg, not by_deg"),
    (K.MOVE, {"by_enu_m": (0.0, 0.0, 400.0)}, r"move by_enu_m\[2\] must be between -327.68 and 327.67 m"),
    (K.MOVE, {"by_enu_m": None}, "move needs by_enu_m"),
    (K.MOVE, {"by_enu_m": (1, 2, 3, 4)}, "move by_enu_m must be 2 or 3 numbers, got 4"),
    (K.ROTATE, {"by_deg": 400.0}, "rotate by_deg must be between -327.67 and 327.67 degrees"),
    (K.ROTATE, {}, "rotate needs by_deg"),
    (K.HOLD, {"altitude_m": 3.0}, "hold takes no fields, not altitude_m"),
    (K.PLAN, {"plan_id": 0}, "plan plan_id must be a whole number within 1..65535, got 0"),
    (K.PLAN, {"plan_id": 70000}, "plan plan_id must be a whole number"),
    (K.PLAN, {"plan_id": 2.5}, "plan plan_id must be a whole number"),
    (K.PLAN, {"duration_s": -1.0}, "plan duration_s must be between 0 and 6553.5 s"),
    (K.PLAN, {"start_swarm_s": float("nan")}, "plan start_swarm_s must be finite"),
    (K.PLAN, {"node_ids": ()}, "plan node_ids must list 1 to 32 nodes, got 0"),
    (K.PLAN, {"node_ids": tuple(range(33))}, "plan node_ids must list 1 to 32 nodes, got 33"),
    (K.PLAN, {"node_ids": (1, 32)}, r"plan node_ids must be within 0..31, got 32"),
    (K.PLAN, {"node_ids": (1, 2, 1)}, r"plan node_ids lists node\(s\) \[1\] more than once"),
    (K.PLAN, {"node_ids": (1, "2")}, "plan node_ids must be whole numbers, got '2'"),
    (K.PLAN, {"spacing_m": -3.0}, "plan spacing_m must be between"),
])
def test_encode_refuses_each_bad_field_by_kind_and_name(kind: K, fields: dict, message: str) -> None:
    base = {K.FORM: FORM, K.PLAN: PLAN, K.MOVE: {"by_enu_m": (1.0, 2.0)}, K.ROTATE: {}, K.HOLD: {}}[kind]
    with pytest.raises(CommandError, match=message):
        encode_body(kind, **{**base, **fields})


def test_decode_refuses_bodies_a_peer_should_not_send() -> None:
    form = bytearray(encode_body(K.FORM, **FORM))
    plan = bytearray(encode_body(K.PLAN, **PLAN))
    cases = [
        (K.FORM, bytes(form[:-1]), "form body has 14 bytes, expected 15"),
        (K.FORM, bytes([9]) + bytes(form[1:]), "form shape code 9 is unknown"),
        (K.FORM, bytes(form[:1]) + struct.pack("<H", 0) + bytes(form[3:]),
         "form spacing_m 0 m is not positive"),
        (K.FORM, bytes(form[:3]) + struct.pack("<H", 5) + bytes(form[5:]),
         "form altitude_m 0.5 m is outside"),
        (K.FORM, bytes(form[:-2]) + struct.pack("<H", 36000), "form heading_deg 360 is not below 360"),
        (K.FORM, bytes(form[:5]) + struct.pack("<i", 2**31 - 1) + bytes(form[9:]),
         "form centre_enu_m .* beyond 20000 km"),
        (K.MOVE, b"\x00" * 9, "move body has 9 bytes, expected 10"),
        (K.ROTATE, struct.pack("<h", -32768), "rotate by_deg -327.68 is beyond"),
        (K.TAKEOFF, struct.pack("<H", 61000), "takeoff altitude 6100 m is above 6000 m"),
        (K.PLAN, bytes([2]) + bytes(plan[1:]), "plan version 2 is not understood"),
        (K.PLAN, bytes(plan[:10]), "plan body has 10 bytes, expected at least 26"),
        (K.PLAN, bytes(plan[:-1]), "plan body has 27 bytes, expected 28"),
        (K.PLAN, bytes(plan) + b"\x05", "plan body has 29 bytes, expected 28"),
        (K.PLAN, bytes(plan[:1]) + b"\x00\x00" + bytes(plan[3:]), "plan plan_id 0 is not a plan"),
        (K.PLAN, bytes(plan[:-1]) + b"\x04", r"plan node_ids lists node\(s\) \[4\] more than once"),
        (K.PLAN, bytes(plan[:-1]) + b"\x20", "plan node_ids must be within 0..31, got 32"),
        (K.PLAN, bytes(plan[:24]) + b"\x00", "plan node_ids must list 1 to 32 nodes, got 0"),
    ]
    for kind, body, message in cases:
        with pytest.raises(CommandError, match=message):
            decode_command(kind, 1, 0, body)


_KINDS = [K.TAKEOFF, K.FORM, K.MOVE, K.ROTATE, K.HOLD, K.LAND, K.RETURN_AND_LAND, K.PLAN]


@settings(max_examples=400, deadline=None)
@given(kind=st.sampled_from(_KINDS), body=st.binary(max_size=MAX_BODY_BYTES))
def test_any_body_decodes_or_is_refused_and_what_decodes_encodes_back(kind: K, body: bytes) -> None:
    try:
        command = decode_command(kind, 1, 0, body)
    except CommandError:
        return
    assert encode_body(kind, **command_fields(command)) == body


_form_wire = st.tuples(st.sampled_from(sorted(SHAPE_CODES)), st.integers(1, 65535), st.integers(10, 60000),
                       st.integers(-2 * 10**9, 2 * 10**9), st.integers(-2 * 10**9, 2 * 10**9),
                       st.integers(0, 35999))


def _form_fields(wire: tuple) -> dict:
    shape, spacing_dm, altitude_dm, east_cm, north_cm, heading_cdeg = wire
    return {"shape": shape, "spacing_m": spacing_dm / 10, "altitude_m": altitude_dm / 10,
            "centre_enu_m": (east_cm / 100, north_cm / 100), "heading_deg": heading_cdeg / 100}


@settings(max_examples=300, deadline=None)
@given(wire=_form_wire, plan_id=st.integers(1, 65535), start_ms=st.integers(0, 2**32 - 1),
       duration_ds=st.integers(0, 65535),
       ids=st.lists(st.integers(0, 31), min_size=1, max_size=32, unique=True))
def test_form_and_plan_round_trip_on_their_grid(wire: tuple, plan_id: int, start_ms: int, duration_ds: int,
                                                ids: list[int]) -> None:
    fields = _form_fields(wire)
    form = decode_command(K.FORM, 1, 0, encode_body(K.FORM, **fields))
    assert (form.shape, form.spacing_m, form.altitude_m, form.heading_deg) == (
        fields["shape"], fields["spacing_m"], fields["altitude_m"], fields["heading_deg"])
    assert form.centre_enu_m == (*fields["centre_enu_m"], fields["altitude_m"])
    plan = decode_command(K.PLAN, 1, 0, encode_body(K.PLAN, plan_id=plan_id, start_swarm_s=start_ms / 1000,
                                                    duration_s=duration_ds / 10, node_ids=ids, **fields))
    assert (plan.plan_id, plan.start_swarm_s, plan.duration_s, plan.node_ids) == (
        plan_id, start_ms / 1000, duration_ds / 10, tuple(ids))
    assert plan.centre_enu_m == form.centre_enu_m and plan.shape == form.shape


@settings(max_examples=200, deadline=None)
@given(east_cm=st.integers(-2 * 10**9, 2 * 10**9), north_cm=st.integers(-2 * 10**9, 2 * 10**9),
       up_cm=st.integers(-32768, 32767), by_cdeg=st.integers(-32767, 32767))
def test_move_and_rotate_round_trip(east_cm: int, north_cm: int, up_cm: int, by_cdeg: int) -> None:
    by = (east_cm / 100, north_cm / 100, up_cm / 100)
    assert decode_command(K.MOVE, 1, 0, encode_body(K.MOVE, by_enu_m=by)).by_enu_m == by
    assert decode_command(K.ROTATE, 1, 0, encode_body(K.ROTATE, by_deg=by_cdeg / 100)).by_deg == by_cdeg / 100
