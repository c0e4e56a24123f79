"""Setpoints: encoding, acceptance judged from the flight controller's echo, and PX4's Offboard
proof-of-life stream."""

from __future__ import annotations

import math

import pytest
from fc_fake import HOME_ALT_AMSL_M, HOME_LAT_E7, HOME_LON_E7, FakeVehicle, Lockstep, make_link
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from uwbswarm.daemon.flight_controller import FlightControllerLink
from uwbswarm.daemon.mavlink_operations import FcTimings

METRE_E7 = 1e7 / (6_378_137.0 * math.pi / 180.0)  # lat_e7 units per metre northwards


@pytest.fixture
def vehicle():
    v = FakeVehicle()
    yield v
    v.close()


def _stream(loop: Lockstep, seconds: float, setpoint, until=None) -> bool:
    """Run the loop, sending setpoint(t) after every poll (as the daemon's control loop does)."""

    def each_step():
        setpoint(loop.t_s)
        return until() if until is not None else False

    return loop.run(seconds, until=each_step)


def test_setpoint_encoding(vehicle: FakeVehicle) -> None:
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(0.5)
    t = loop.t_s
    link.send_setpoint(t, HOME_LAT_E7 + 123, HOME_LON_E7 - 45, 15.25, [1.5, -2.0, 0.5])
    link.send_setpoint(t, HOME_LAT_E7, HOME_LON_E7, 15.0, None)
    link.send_setpoint(t, HOME_LAT_E7, HOME_LON_E7, 15.0, [0.0, 0.0, 0.0], yaw_rad=1.0)
    link.send_setpoint(t, HOME_LAT_E7, HOME_LON_E7, 15.0, None, yaw_rad=-1.0)
    loop.step()
    posvel, pos, posvel_yaw, pos_yaw = vehicle.messages("SET_POSITION_TARGET_GLOBAL_INT")
    for m in (posvel, pos, posvel_yaw, pos_yaw):
        assert m.coordinate_frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        assert (m.target_system, m.target_component) == (1, 1)
        assert (m.get_srcSystem(), m.get_srcComponent()) == (1, 191)
    assert posvel.type_mask == 3520 and pos.type_mask == 3576
    assert posvel_yaw.type_mask == 3520 - 1024 and pos_yaw.type_mask == 3576 - 1024
    assert (posvel.lat_int, posvel.lon_int) == (HOME_LAT_E7 + 123, HOME_LON_E7 - 45)
    assert posvel.alt == pytest.approx(15.25)
    assert (posvel.vx, posvel.vy, posvel.vz) == pytest.approx((1.5, -2.0, 0.5))
    assert posvel_yaw.yaw == pytest.approx(1.0) and pos_yaw.yaw == pytest.approx(-1.0)
    assert posvel.time_boot_ms == round(t * 1000)
    assert link.last_setpoint is not None and link.last_setpoint.type_mask == 2552


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((0, 0, 10.0, None), "0,0"),
        ((HOME_LAT_E7, HOME_LON_E7, float("nan"), None), "altitude"),
        ((HOME_LAT_E7, HOME_LON_E7, 10.0, [1.0, float("inf"), 0.0]), "velocity"),
        ((HOME_LAT_E7, HOME_LON_E7, 10.0, [1.0, 2.0]), "velocity"),
        ((950_000_000, HOME_LON_E7, 10.0, None), "out of range"),
        ((47.3977, HOME_LON_E7, 10.0, None), "integers"),
    ],
)
def test_setpoint_values_that_must_never_reach_the_fc(vehicle: FakeVehicle, args, match: str) -> None:
    link = make_link(vehicle)
    with pytest.raises(ValueError, match=match):
        link.send_setpoint(0.0, *args)
    assert link.datagrams_sent == 0
    link.close()


def test_position_setpoint_accepted_from_the_amsl_global_echo(vehicle: FakeVehicle) -> None:
    vehicle.mode, vehicle.armed, vehicle.alt_rel_m = "GUIDED", True, 15.0
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    assert not link.setpoint_status(loop.t_s).accepted  # nothing sent yet
    _stream(loop, 2.0, lambda t: link.send_setpoint(t, HOME_LAT_E7 + 500, HOME_LON_E7, 15.0, None))
    status = link.setpoint_status(loop.t_s)
    assert status.accepted, status.reason
    assert "POSITION_TARGET_GLOBAL_INT" in status.reason
    # The echo came in MAV_FRAME_GLOBAL (AMSL, 503 m): compared with the home altitude taken off.
    assert status.vertical_error_m == pytest.approx(0.0, abs=0.01)
    assert status.horizontal_error_m == pytest.approx(0.0, abs=0.02)
    assert status.echo_age_s is not None and status.echo_age_s <= 0.2


def test_moving_position_velocity_setpoints_accepted_from_the_local_echo(vehicle: FakeVehicle) -> None:
    # In GUIDED's pos+vel sub-mode ArduPilot has no waypoint: only POSITION_TARGET_LOCAL_NED,
    # metres from the EKF origin (which the link fetches with REQUEST_MESSAGE).
    vehicle.mode, vehicle.armed, vehicle.alt_rel_m = "GUIDED", True, 10.0
    vehicle.origin = (HOME_LAT_E7, HOME_LON_E7, round((HOME_ALT_AMSL_M - 2.0) * 1000))
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(3.0)
    assert link.telemetry.ekf_origin is not None

    def moving(t: float) -> None:  # 5 m/s north along a line
        north_m = 5.0 * (t - 3.0)
        link.send_setpoint(t, HOME_LAT_E7 + round(north_m * METRE_E7), HOME_LON_E7, 10.0, [5.0, 0.0, 0.0])

    _stream(loop, 3.0, moving)
    status = link.setpoint_status(loop.t_s)
    assert status.accepted, status.reason
    assert "POSITION_TARGET_LOCAL_NED" in status.reason
    assert status.vertical_error_m == pytest.approx(0.0, abs=0.05)  # origin 2 m below home: handled


def test_setpoint_rejected_in_the_wrong_mode(vehicle: FakeVehicle) -> None:
    vehicle.mode = "LOITER"  # ArduPilot drops position targets outside GUIDED, silently
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    _stream(loop, 2.0, lambda t: link.send_setpoint(t, HOME_LAT_E7, HOME_LON_E7, 10.0, None))
    status = link.setpoint_status(loop.t_s)
    assert not status.accepted
    assert "LOITER, not GUIDED" in status.reason


def test_setpoint_rejected_without_echo_and_when_the_echo_stops(vehicle: FakeVehicle) -> None:
    vehicle.mode = "GUIDED"
    vehicle.echo_on = False
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    send = lambda t: link.send_setpoint(t, HOME_LAT_E7, HOME_LON_E7, 10.0, None)  # noqa: E731
    _stream(loop, 2.0, send)
    status = link.setpoint_status(loop.t_s)
    assert not status.accepted and "no POSITION_TARGET echo" in status.reason
    vehicle.echo_on = True
    _stream(loop, 1.0, send)
    assert link.setpoint_status(loop.t_s).accepted
    vehicle.echo_on = False
    _stream(loop, 2.0, send)
    status = link.setpoint_status(loop.t_s)
    assert not status.accepted and "no POSITION_TARGET echo for" in status.reason, status.reason


def test_setpoint_rejected_when_the_fc_target_differs(vehicle: FakeVehicle) -> None:
    vehicle.mode = "GUIDED"
    vehicle.echo_offset_e7 = round(8.0 * METRE_E7)  # the FC's target is 8 m north of ours
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    _stream(loop, 2.0, lambda t: link.send_setpoint(t, HOME_LAT_E7, HOME_LON_E7, 10.0, None))
    status = link.setpoint_status(loop.t_s)
    assert not status.accepted
    assert status.horizontal_error_m == pytest.approx(8.0, abs=0.05)
    assert "from our setpoint" in status.reason


def _px4() -> tuple[FakeVehicle, FlightControllerLink, Lockstep]:
    vehicle = FakeVehicle(autopilot="px4")
    link = make_link(vehicle)
    return vehicle, link, Lockstep(link, vehicle)


def test_px4_offboard_waits_for_the_proof_of_life_stream() -> None:
    vehicle, link, loop = _px4()
    loop.run(1.0)
    op = link.set_mode("OFFBOARD", loop.t_s)
    started = loop.t_s
    _stream(
        loop,
        10.0,
        lambda t: link.send_setpoint(t, HOME_LAT_E7, HOME_LON_E7, 5.0, None),
        until=lambda: not op.pending,
    )
    assert op.state == "done", op.reason
    ((t_mode, cmd),) = vehicle.commands(mavlink.MAV_CMD_DO_SET_MODE)
    assert (cmd.param1, cmd.param2, cmd.param3) == (1, 6, 0)  # custom, main mode OFFBOARD
    first_setpoint_t = vehicle.messages("SET_POSITION_TARGET_GLOBAL_INT")
    assert first_setpoint_t
    # requested only after >= offboard_stream_min_s of continuous setpoints
    assert t_mode - started >= FcTimings().offboard_stream_min_s
    assert link.telemetry.mode == "OFFBOARD"
    status = link.setpoint_status(loop.t_s)
    assert status.accepted, status.reason
    vehicle.close()


def test_px4_offboard_without_a_stream_fails_and_sends_nothing() -> None:
    vehicle, link, loop = _px4()
    loop.run(1.0)
    op = link.set_mode("OFFBOARD", loop.t_s)
    loop.run(10.0, until=lambda: not op.pending)
    assert op.state == "failed" and "proof of life" in op.reason, op.reason
    assert vehicle.commands(mavlink.MAV_CMD_DO_SET_MODE) == []
    vehicle.close()


def test_offboard_stream_readiness_needs_no_gaps() -> None:
    vehicle, link, loop = _px4()
    send = lambda t: link.send_setpoint(t, HOME_LAT_E7, HOME_LON_E7, 5.0, None)  # noqa: E731
    _stream(loop, 2.0, send)
    assert link.offboard_stream_ready(loop.t_s)
    loop.run(0.7)  # a gap longer than PX4's 2 Hz proof of life
    assert not link.offboard_stream_ready(loop.t_s)
    _stream(loop, 1.0, send)
    assert not link.offboard_stream_ready(loop.t_s)  # the run restarted
    _stream(loop, 0.7, send)  # 1.7 s since the restart
    assert link.offboard_stream_ready(loop.t_s)
    vehicle.close()


def test_px4_takeoff_uses_amsl_altitude_and_no_mode_change() -> None:
    vehicle, link, loop = _px4()
    loop.run(1.0)
    op = link.takeoff(8.0, loop.t_s)
    loop.run(30.0, until=lambda: not op.pending)
    assert op.state == "done", op.reason
    ((_, cmd),) = vehicle.commands(mavlink.MAV_CMD_NAV_TAKEOFF)
    assert cmd.param7 == pytest.approx(HOME_ALT_AMSL_M + 8.0)
    assert vehicle.commands(mavlink.MAV_CMD_DO_SET_MODE) == []
    vehicle.close()
