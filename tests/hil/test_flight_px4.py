"""The PX4 personality: custom_mode encoding, Offboard entry and loss rules, takeoff by command."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from uwbswarm.geodesy import GeodeticOrigin, enu_to_wgs84
from uwbswarm_hil.flight import SimulatedCopter, VehicleParams, px4_custom_mode
from uwbswarm_hil.flight.client import GroundClient, Lockstep

ORIGIN = GeodeticOrigin(-33.87, 151.21, 40.0)
SYSID = 12
DT = 0.05
FAST = {"personality": "px4", "arming_ready_s": 2.0, "ekf_ready_s": 4.0, "gps_fix_s": 1.0}
ACCEPTED, DENIED, TEMPORARILY_REJECTED = 0, 2, 1
OFFBOARD, HOLD = px4_custom_mode("OFFBOARD"), px4_custom_mode("AUTO.LOITER")
MakeFn = Callable[..., Lockstep]


@pytest.fixture
def make() -> Iterator[MakeFn]:
    made: list[tuple[SimulatedCopter, GroundClient]] = []

    def _make(seed: int = 0, **params: object) -> Lockstep:
        vehicle = SimulatedCopter(system_id=SYSID, port=0, origin=ORIGIN, start_enu_m=(10.0, -5.0, 0.0),
                                  params=VehicleParams(**{**FAST, **params}), seed=seed)
        client = GroundClient(vehicle.port)
        made.append((vehicle, client))
        return Lockstep(vehicle, client, dt_s=DT)

    yield _make
    for vehicle, client in made:
        vehicle.close()
        client.close()


def at(t: float, when: float) -> bool:
    return abs(t - when) < DT / 2


def acks(ls: Lockstep, cmd: int) -> list[int]:
    return [m.result for _, m in ls.client.of_type("COMMAND_ACK") if m.command == cmd]


def do_set_mode(ls: Lockstep, name: str) -> None:
    custom = px4_custom_mode(name)
    ls.client.command_long(SYSID, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                           (custom >> 16) & 0xFF, (custom >> 24) & 0xFF)


def setpoint(ls: Lockstep, enu: np.ndarray, vel: np.ndarray | None = None,
             frame: int = mavlink.MAV_FRAME_GLOBAL_INT) -> None:
    lat, lon, h = enu_to_wgs84(enu, ORIGIN)[0]
    v = (0.0, 0.0, 0.0) if vel is None else (vel[1], vel[0], -vel[2])
    ls.client.send(ls.client.mav.set_position_target_global_int_encode(
        0, SYSID, 1, frame, 3576 if vel is None else 3520, round(lat * 1e7), round(lon * 1e7), h, *v,
        0, 0, 0, 0, 0))


def take_off(ls: Lockstep, alt_m: float = 8.0) -> None:
    amsl = ORIGIN.height_m + alt_m

    def each(t: float) -> None:
        if at(t, 0.0):
            ls.client.send(ls.client.mav.heartbeat_encode(18, 8, 0, 0, 0))
        if at(t, 4.5):
            ls.client.command_long(SYSID, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if at(t, 5.0):
            ls.client.command_long(SYSID, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, amsl)
    ls.run_until(5.0 + alt_m / 1.5 + 3.0, each)


def test_heartbeat_speaks_px4(make: MakeFn) -> None:
    ls = make()
    ls.run_until(3.5, lambda t: ls.client.send(ls.client.mav.heartbeat_encode(18, 8, 0, 0, 0))
                 if at(t, 0.0) else None)
    hb = ls.client.last("HEARTBEAT")
    assert (hb.autopilot, hb.type, hb.custom_mode) == (mavlink.MAV_AUTOPILOT_PX4, 2, HOLD)
    assert hb.custom_mode.to_bytes(4, "little") == bytes([0, 0, 4, 3])   # main AUTO, sub LOITER
    assert not ls.client.of_type("EKF_STATUS_REPORT")                   # an ArduPilot message
    assert not ls.client.of_type("GLOBAL_POSITION_INT")                 # none without a position


def test_takeoff_by_command_then_hold(make: MakeFn) -> None:
    ls = make()
    take_off(ls, 8.0)
    v = ls.vehicle
    assert acks(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM) == [ACCEPTED]
    assert acks(ls, mavlink.MAV_CMD_NAV_TAKEOFF) == [ACCEPTED]
    modes = [m.custom_mode for t, m in ls.client.of_type("HEARTBEAT", 5.1)]
    assert modes[0] == px4_custom_mode("AUTO.TAKEOFF") and modes[-1] == HOLD
    assert v.estimate_enu_m[2] == pytest.approx(8.0, abs=0.5)
    gpi = ls.client.last("GLOBAL_POSITION_INT")
    assert gpi.relative_alt / 1000 == pytest.approx(8.0, abs=0.5)


def test_offboard_needs_a_stream_for_over_a_second_and_fails_safe_without_it(make: MakeFn) -> None:
    ls = make(gust_sigma_mps=0.0)
    take_off(ls)
    v = ls.vehicle
    hold_at = v.estimate_enu_m.copy()
    t0 = ls.t
    results: list[tuple[float, int]] = []

    def each(t: float) -> None:
        rel = t - t0
        if at(rel, 0.0):
            do_set_mode(ls, "OFFBOARD")                 # no stream at all
        if 1.0 <= rel < 6.0 + 1e-9 and ls.k % 2 == 0:   # 10 Hz from 1 s to 6 s
            setpoint(ls, hold_at + np.array([0.0, 0.0, 2.0]))
        if at(rel, 1.5) or at(rel, 2.5):
            do_set_mode(ls, "OFFBOARD")                 # streaming 0.5 s: too early; 1.5 s: fine
    ls.run_until(t0 + 9.0, each)
    results = acks(ls, mavlink.MAV_CMD_DO_SET_MODE)
    assert results == [TEMPORARILY_REJECTED, TEMPORARILY_REJECTED, ACCEPTED]
    assert [m.text for _, m in ls.client.of_type("STATUSTEXT")][:2] == [
        "Switching to Offboard is currently not available"] * 2
    beats = [(t - t0, m.custom_mode) for t, m in ls.client.of_type("HEARTBEAT", t0)]
    assert {m for t, m in beats if 2.6 < t < 7.0} == {OFFBOARD}
    # COM_OF_LOSS_T 1 s after the last setpoint (at 6 s): Hold
    assert {m for t, m in beats if t > 7.05} == {HOLD}
    assert any("offboard signal lost" in m.text for _, m in ls.client.of_type("STATUSTEXT"))
    assert v.estimate_enu_m[2] == pytest.approx(hold_at[2] + 2.0, abs=0.3)   # it flew the setpoint


def test_offboard_loss_action_land_and_auto_disarm(make: MakeFn) -> None:
    ls = make(px4_offboard_loss_action="land")
    take_off(ls, 4.0)
    v = ls.vehicle
    p = v.estimate_enu_m.copy()
    t0 = ls.t
    ls.run_until(t0 + 15.0, lambda t: (setpoint(ls, p) if t - t0 < 2.0 and ls.k % 2 == 0 else None,
                                       do_set_mode(ls, "OFFBOARD") if at(t, t0 + 1.6) else None))
    assert acks(ls, mavlink.MAV_CMD_DO_SET_MODE) == [ACCEPTED]
    assert v.mode == "AUTO.LAND" and v.landed_state == "ON_GROUND"
    assert not v.armed   # COM_DISARM_LAND 2 s after touchdown


def test_stream_gaps_restart_the_proof_of_life(make: MakeFn) -> None:
    ls = make()
    take_off(ls)
    p = ls.vehicle.estimate_enu_m.copy()
    t0 = ls.t
    # 1.6 s of setpoints with a 0.6 s hole in the middle: never 1 s of continuous 2 Hz stream
    sends = [0.0, 0.2, 0.4, 1.0, 1.2, 1.4, 1.6]
    ls.run_until(t0 + 1.7, lambda t: (setpoint(ls, p) if any(at(t - t0, s) for s in sends) else None,
                                      do_set_mode(ls, "OFFBOARD") if at(t - t0, 1.65) else None))
    assert acks(ls, mavlink.MAV_CMD_DO_SET_MODE) == [TEMPORARILY_REJECTED]


def test_px4_ignores_frames_it_does_not_support(make: MakeFn) -> None:
    ls = make()
    take_off(ls)
    v = ls.vehicle
    p = v.estimate_enu_m
    dropped, received = v.setpoints_dropped, v.setpoints_received
    ls.run_until(ls.t + 0.5, lambda t: setpoint(ls, p, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT))
    assert v.setpoints_received - received == 11
    assert v.setpoints_dropped - dropped == 11   # GLOBAL_RELATIVE_ALT (3) is not one of PX4's


def test_set_mode_message_is_acknowledged_as_do_set_mode(make: MakeFn) -> None:
    ls = make()
    ls.run_until(5.0, lambda t: (ls.client.send(ls.client.mav.heartbeat_encode(18, 8, 0, 0, 0)),
                                 ls.client.send(ls.client.mav.set_mode_encode(
                                     SYSID, 1, px4_custom_mode("POSCTL")))) if at(t, 4.5) else None)
    assert acks(ls, mavlink.MAV_CMD_DO_SET_MODE) == [ACCEPTED]
    assert ls.client.last("HEARTBEAT").custom_mode == px4_custom_mode("POSCTL")
