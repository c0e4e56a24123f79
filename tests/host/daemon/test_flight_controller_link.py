"""FlightControllerLink against a scripted fake vehicle: identity, streams, modes, signing, link loss,
malformed input."""

from __future__ import annotations

import hashlib
import struct

import numpy as np
import pytest
from fc_fake import HOME_LAT_E7, FakeVehicle, Lockstep, make_link
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from uwbswarm.daemon.flight_controller import FlightControllerLink, passphrase_to_key
from uwbswarm.daemon.mavlink_modes import decode_mode, encode_custom_mode
from uwbswarm.daemon.mavlink_operations import FcTimings
from uwbswarm.geodesy import GeodeticOrigin


@pytest.fixture
def vehicle():
    v = FakeVehicle()
    yield v
    v.close()


def test_heartbeat_identity_and_rate(vehicle: FakeVehicle) -> None:
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(5.0)
    beats = [(t, m) for t, m in vehicle.received if m.get_type() == "HEARTBEAT"]
    assert len(beats) == 5, [t for t, _ in beats]  # 1 Hz over 5 s (first at the first poll)
    _, hb = beats[0]
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 191)
    assert hb.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_INVALID
    assert hb.get_header().mlen is not None and bytes(hb.get_msgbuf())[0] == 0xFD  # MAVLink 2 framing
    assert vehicle.bad == []
    assert "link_up" in loop.kinds()
    assert link.link_ok(loop.t_s)
    link.close()


def test_streams_requested_one_at_a_time_with_acks(vehicle: FakeVehicle) -> None:
    link = make_link(vehicle, telemetry_rate_hz=10.0)
    loop = Lockstep(link, vehicle)
    loop.run(4.0)
    requests = vehicle.commands(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)
    asked = {int(m.param1): m.param2 for _, m in requests}
    assert asked[mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT] == pytest.approx(100_000)
    assert asked[mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT] == pytest.approx(500_000)
    assert mavlink.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT in asked
    assert len(requests) == len(asked)  # each acknowledged at once: no repeats
    times = [t for t, _ in requests]
    assert len(set(times)) == len(times)  # one per step: the next only after the previous ack
    done = [e for e in loop.events if e.kind == "streams_requested"]
    assert done and done[0].fields["refused"] == {}
    link.close()


def test_refused_stream_is_reported_and_not_retried_forever(vehicle: FakeVehicle) -> None:
    def refuse_battery(msg, now_s):
        if int(msg.param1) == mavlink.MAVLINK_MSG_ID_BATTERY_STATUS:
            return mavlink.MAV_RESULT_DENIED
        if int(msg.param1) == mavlink.MAVLINK_MSG_ID_ATTITUDE:
            return None  # never answered
        return mavlink.MAV_RESULT_ACCEPTED

    vehicle.handlers[mavlink.MAV_CMD_SET_MESSAGE_INTERVAL] = refuse_battery
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(8.0)
    refused = {
        e.fields["message_name"]: e.fields["reason"] for e in loop.events if e.kind == "stream_refused"
    }
    assert refused["BATTERY_STATUS"] == "DENIED"
    assert "no COMMAND_ACK" in refused["ATTITUDE"]
    attitude_requests = [
        m
        for _, m in vehicle.commands(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)
        if int(m.param1) == mavlink.MAVLINK_MSG_ID_ATTITUDE
    ]
    assert len(attitude_requests) == FcTimings().stream_attempts
    link.close()


def test_only_the_flight_controller_component_counts() -> None:
    impostor = FakeVehicle(system_id=7)  # speaks as system 7 while the link expects 3
    link = FlightControllerLink(f"udpout:127.0.0.1:{impostor.port}", system_id=3, now_s=0.0)
    loop = Lockstep(link, impostor)
    loop.run(3.0)
    assert not link.link_ok(loop.t_s)
    assert "link_up" not in loop.kinds()
    assert link.counters.messages_foreign > 0 and link.counters.messages_from_fc == 0
    assert link.telemetry.heard_s is None
    link.close()
    impostor.close()


def test_telemetry_decoding(vehicle: FakeVehicle) -> None:
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    vehicle.has_position = False
    loop.run(2.0)
    tel = link.telemetry
    assert tel.lat_e7 is None and not tel.has_position()  # 0,0 = no position yet
    assert not tel.ekf_ready and "no position" in tel.ekf_not_ready_reason
    vehicle.has_position = True
    vehicle.alt_rel_m = 12.5
    loop.run(1.0)
    assert tel.lat_e7 == HOME_LAT_E7
    assert tel.alt_rel_m == pytest.approx(12.5)
    assert tel.alt_amsl_m == pytest.approx(488.0 + 12.5)
    assert tel.home_alt_amsl_m == pytest.approx(488.0)
    assert tel.heading_deg == pytest.approx(90.0)
    assert tel.yaw_rad == pytest.approx(np.pi / 2, abs=1e-6)
    assert tel.mode == "STABILIZE" and not tel.armed
    assert tel.landed_state == "ON_GROUND"
    assert tel.ekf_ready
    enu = tel.position_enu_m(GeodeticOrigin(HOME_LAT_E7 * 1e-7, 8.545594, 488.0))
    assert enu is not None and np.allclose(enu, [0.0, 0.0, 12.5], atol=0.01)
    assert isinstance(tel.as_dict()["vel_ned_mps"], list)
    link.close()


def test_mode_confirmed_from_heartbeat(vehicle: FakeVehicle) -> None:
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.set_mode("guided", loop.t_s)
    assert op.pending
    loop.run(5.0, until=lambda: not op.pending)
    assert op.state == "done", op.reason
    ((_, cmd),) = vehicle.commands(mavlink.MAV_CMD_DO_SET_MODE)
    assert (cmd.param1, cmd.param2) == (1, 4)  # custom mode enabled, GUIDED
    assert "HEARTBEAT" in op.reason
    assert link.telemetry.mode == "GUIDED"


def test_mode_that_reverts_is_requested_again(vehicle: FakeVehicle) -> None:
    # What the SITL did: GUIDED reverted to STABILIZE once RC input appeared.
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.set_mode("GUIDED", loop.t_s)
    reverted = []

    def revert_once():
        if link.telemetry.mode == "GUIDED" and not reverted:  # right after the link saw it
            vehicle.mode = "STABILIZE"
            reverted.append(loop.t_s)
        return not op.pending

    loop.run(10.0, until=revert_once)
    assert reverted
    assert op.state == "done", op.reason
    assert len(vehicle.commands(mavlink.MAV_CMD_DO_SET_MODE)) == 2
    assert "mode_reverted" in loop.kinds()


def test_mode_refused_fails_with_reason(vehicle: FakeVehicle) -> None:
    def deny(msg, now_s):
        vehicle.statustext("Mode change to GUIDED failed: requires position")
        return mavlink.MAV_RESULT_DENIED

    vehicle.handlers[mavlink.MAV_CMD_DO_SET_MODE] = deny
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.set_mode("GUIDED", loop.t_s)
    loop.run(30.0, until=lambda: not op.pending)
    assert op.state == "failed"
    assert "DENIED" in op.reason and "requires position" in op.reason, op.reason
    assert len(vehicle.commands(mavlink.MAV_CMD_DO_SET_MODE)) == FcTimings().mode_attempts


def test_mode_acked_but_never_shown_fails(vehicle: FakeVehicle) -> None:
    vehicle.handlers[mavlink.MAV_CMD_DO_SET_MODE] = lambda m, t: mavlink.MAV_RESULT_ACCEPTED
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.set_mode("GUIDED", loop.t_s)
    loop.run(30.0, until=lambda: not op.pending)
    assert op.state == "failed"
    assert "no HEARTBEAT showed GUIDED" in op.reason, op.reason


def test_unknown_mode_is_a_clear_error(vehicle: FakeVehicle) -> None:
    link = make_link(vehicle)
    with pytest.raises(ValueError, match=r"unknown ardupilot flight mode 'OFFBOARD'.*GUIDED"):
        link.set_mode("OFFBOARD", 0.0)
    link.close()


def test_px4_custom_mode_decoding() -> None:
    # px4_custom_mode.h: main mode in byte 2, sub mode in byte 3 of custom_mode.
    assert decode_mode("px4", 1, 6 << 16) == "OFFBOARD"
    assert decode_mode("px4", 1, (4 << 16) | (3 << 24)) == "AUTO.LOITER"
    assert decode_mode("px4", 1, (4 << 16) | (6 << 24)) == "AUTO.LAND"
    assert decode_mode("px4", 1, 3 << 16) == "POSCTL"
    assert decode_mode("px4", 1, 99 << 16) == "MODE_99"
    assert encode_custom_mode("px4", "auto.takeoff") == (4 << 16) | (2 << 24)
    assert decode_mode("ardupilot", 1, 4) == "GUIDED" and decode_mode("ardupilot", 1, 9) == "LAND"


def test_link_lost_and_regained_requests_streams_again(vehicle: FakeVehicle) -> None:
    link = make_link(vehicle, heartbeat_timeout_s=3.0)
    loop = Lockstep(link, vehicle)
    loop.run(5.0)
    before = len(vehicle.commands(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL))
    vehicle.heartbeat_on = vehicle.telemetry_on = False
    silent_from = loop.t_s
    loop.run(6.0)
    lost = [e for e in loop.events if e.kind == "link_lost"]
    assert len(lost) == 1
    assert 3.0 < lost[0].fields["silent_s"] <= 3.0 + loop.dt_s + 1e-9  # noticed on the first step past 3 s
    assert lost[0].t_s - silent_from <= 3.0 + loop.dt_s + 1e-9
    assert not link.link_ok(loop.t_s)
    vehicle.heartbeat_on = vehicle.telemetry_on = True
    vehicle.next_heartbeat_s = 0.0
    loop.run(4.0)
    assert "link_regained" in loop.kinds()
    assert link.link_ok(loop.t_s)
    after = len(vehicle.commands(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL))
    assert after - before >= 9  # every stream asked for again
    link.close()


def test_signing_right_key_accepted() -> None:
    key = passphrase_to_key("swarm secret")
    vehicle = FakeVehicle(signing_key=key, signing_unix_time_s=1.8e9)
    link = make_link(vehicle, signing_key=key, signing_unix_time_s=1.8e9)
    loop = Lockstep(link, vehicle)
    loop.run(3.0)
    assert link.link_ok(loop.t_s)
    assert vehicle.bad == []  # the vehicle verified every message we sent
    assert all(m.get_signed() for _, m in vehicle.received)
    c = link.counters
    assert c.bad_signature == 0 and c.unsigned_rejected == 0 and c.messages_from_fc > 0
    op = link.set_mode("GUIDED", loop.t_s)
    loop.run(5.0, until=lambda: not op.pending)
    assert op.state == "done", op.reason
    link.close()
    vehicle.close()


def test_signing_timestamps_follow_the_clock() -> None:
    key = passphrase_to_key("swarm secret")
    vehicle = FakeVehicle(signing_key=key)
    link = make_link(vehicle, signing_key=key, signing_unix_time_s=1.8e9)
    loop = Lockstep(link, vehicle)
    loop.run(10.0)
    beats = [m for _, m in vehicle.received if m.get_type() == "HEARTBEAT"]
    stamps = [struct.unpack("<Q", bytes(m.get_msgbuf())[-12:-6] + b"\0\0")[0] for m in beats]
    start = int((1.8e9 - 1_420_070_400) * 100_000)
    assert stamps[0] >= start
    assert stamps[-1] - stamps[0] >= 8.9 * 100_000  # ~9 s of 10 us ticks, not +1 per message
    link.close()
    vehicle.close()


def test_signed_flight_controller_that_reboots_is_heard_again() -> None:
    key = passphrase_to_key("swarm secret")
    vehicle = FakeVehicle(signing_key=key, signing_unix_time_s=1.8e9)
    link = make_link(vehicle, signing_key=key, signing_unix_time_s=1.8e9)
    loop = Lockstep(link, vehicle)
    loop.run(5.0)
    vehicle.heartbeat_on = vehicle.telemetry_on = False
    loop.run(5.0)
    assert "link_lost" in loop.kinds()
    # Rebooted at 10 s: its signing clock starts again from boot, below its last timestamps (but
    # within the minute a receiver allows a new stream).
    boot_ts = int((1.8e9 - 1_420_070_400) * 100_000)
    vehicle.signing_clock = lambda now_s: boot_ts + int((now_s - 10.0) * 100_000)
    vehicle.heartbeat_on = vehicle.telemetry_on = True
    vehicle.next_heartbeat_s = 0.0
    loop.run(2.0)
    assert "link_regained" in loop.kinds()
    assert link.link_ok(loop.t_s)
    link.close()
    vehicle.close()


@pytest.mark.parametrize(
    "vehicle_key", [passphrase_to_key("another secret"), None], ids=["wrong_key", "unsigned"]
)
def test_signing_wrong_key_or_unsigned_rejected(vehicle_key: bytes | None) -> None:
    vehicle = FakeVehicle(signing_key=vehicle_key)
    link = make_link(vehicle, signing_key=passphrase_to_key("swarm secret"), signing_unix_time_s=1.8e9)
    loop = Lockstep(link, vehicle)
    loop.run(3.0)
    assert not link.link_ok(loop.t_s)
    assert link.telemetry.heard_s is None and link.counters.messages_from_fc == 0
    c = link.counters
    if vehicle_key is None:
        assert c.unsigned_rejected > 0 and c.bad_signature == 0
    else:
        assert c.bad_signature > 0 and c.unsigned_rejected == 0
    link.close()
    vehicle.close()


def test_passphrase_to_key_is_mavproxys_sha256() -> None:
    assert passphrase_to_key("hello") == hashlib.sha256(b"hello").digest()
    assert len(passphrase_to_key("x")) == 32
    with pytest.raises(ValueError):
        passphrase_to_key("")


def test_signing_setup_errors() -> None:
    with pytest.raises(ValueError, match="32 bytes"):
        FlightControllerLink(
            "udpout:127.0.0.1:9", system_id=1, now_s=0.0, signing_key=b"short", signing_unix_time_s=1.8e9
        )
    with pytest.raises(ValueError, match="signing_unix_time_s"):
        FlightControllerLink("udpout:127.0.0.1:9", system_id=1, now_s=0.0, signing_key=bytes(32))


def test_malformed_input_is_counted_and_ignored(vehicle: FakeVehicle, seed: int) -> None:
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(2.0)
    attitude_before = link.telemetry.roll_rad
    rng = np.random.default_rng(seed)
    good = mavlink.MAVLink_attitude_message(0, 0.5, 0.5, 0.5, 0, 0, 0).pack(vehicle.mav)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    nan_attitude = mavlink.MAVLink_attitude_message(0, float("nan"), 0.0, 0.0, 0, 0, 0).pack(vehicle.mav)
    bad_position = mavlink.MAVLink_global_position_int_message(0, 950_000_000, 0, 0, 0, 0, 0, 0, 0).pack(
        vehicle.mav
    )
    unknown = bytearray(good)
    unknown[7:10] = (60_000).to_bytes(3, "little")  # a message id no dialect has (CRC then meaningless)
    vehicle.send_raw(bytes(bad_crc))
    vehicle.send_raw(nan_attitude)
    vehicle.send_raw(bad_position)
    vehicle.send_raw(bytes(unknown))
    vehicle.send_raw(bytes(good[:8]))  # truncated
    vehicle.send_raw(b"\x00\x01garbage")
    for _ in range(20):
        vehicle.send_raw(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8).tobytes())
    vehicle.send_raw(bytes([0xFD]) + rng.integers(0, 256, 40, dtype=np.uint8).tobytes())
    events = loop.step()
    c = link.counters
    assert c.bad_crc >= 1, (seed, c)
    assert c.invalid_fields == 2, (seed, c)
    assert c.malformed >= 2, (seed, c)
    assert c.unknown_message >= 1, (seed, c)
    assert link.telemetry.roll_rad == attitude_before  # the NaN attitude did not get in
    assert link.telemetry.lat_e7 == HOME_LAT_E7  # nor the latitude out of range
    assert all(e.level != "error" for e in events)
    loop.run(2.0)
    assert link.link_ok(loop.t_s)
    link.close()


def test_receive_until_times_out_naming_the_link(vehicle: FakeVehicle) -> None:
    link = make_link(vehicle)
    link.poll(0.0)
    with pytest.raises(TimeoutError, match=r"system 1.*udpout"):
        link.receive_until(5, timeout_s=0.05)
    link.close()


@pytest.mark.parametrize("url", ["", "udpout:localhost", "tcp:host:port:extra"])
def test_bad_urls_are_value_errors(url: str) -> None:
    with pytest.raises(ValueError, match="flight controller URL"):
        FlightControllerLink(url, system_id=1, now_s=0.0)


def test_autopilot_mismatch_is_reported() -> None:
    vehicle = FakeVehicle(autopilot="px4")
    link = FlightControllerLink(
        f"udpout:127.0.0.1:{vehicle.port}", system_id=1, now_s=0.0, autopilot="ardupilot"
    )
    loop = Lockstep(link, vehicle)
    loop.run(2.0)
    mismatch = [e for e in loop.events if e.kind == "autopilot_mismatch"]
    assert len(mismatch) == 1 and 'autopilot = "px4"' in mismatch[0].message
    link.close()
    vehicle.close()


def test_gps_battery_health_and_ekf_reasons_decoded() -> None:
    from uwbswarm.daemon.mavlink_telemetry import Telemetry, apply_message, ekf_readiness

    tel = Telemetry()
    gps = mavlink.MAVLink_gps_raw_int_message(0, 6, 0, 0, 0, 65535, 65535, 0, 0, 10, h_acc=700)
    apply_message(tel, gps, 1.0, "ardupilot")
    assert (tel.gps_fix, tel.satellites, tel.gps_hacc_m) == (6, 10, pytest.approx(0.7))
    gps_unknown = mavlink.MAVLink_gps_raw_int_message(0, 1, 0, 0, 0, 65535, 65535, 0, 0, 255)
    apply_message(tel, gps_unknown, 1.1, "ardupilot")
    assert tel.satellites is None and tel.gps_hacc_m is None
    gps_bit = mavlink.MAV_SYS_STATUS_SENSOR_GPS
    ahrs_bit = mavlink.MAV_SYS_STATUS_AHRS
    sys_status = mavlink.MAVLink_sys_status_message(
        gps_bit | ahrs_bit, gps_bit | ahrs_bit, ahrs_bit, 500, 15_800, -1, 73, 0, 0, 0, 0, 0, 0
    )
    apply_message(tel, sys_status, 1.2, "ardupilot")
    assert tel.battery_v == pytest.approx(15.8) and tel.battery_pct == 73
    assert tel.sensors_unhealthy == ("gps",)
    ready, reason = ekf_readiness(0xA7, from_estimator_status=False)
    assert not ready and "no absolute horizontal position" in reason and "constant-position" in reason
    assert ekf_readiness(0x33F, from_estimator_status=False)[0]
    # ESTIMATOR_STATUS (PX4) gives bit 1024 another meaning: GPS glitch, not "uninitialised".
    assert "GPS glitching" in ekf_readiness(0x33F | 1024, from_estimator_status=True)[1]
    text = mavlink.MAVLink_statustext_message(4, b"PreArm: Compass not calibrated")
    apply_message(tel, text, 1.3, "ardupilot")
    assert tel.statustext == "PreArm: Compass not calibrated"


def test_set_mode_without_a_flight_controller_gives_up(vehicle: FakeVehicle) -> None:
    vehicle.heartbeat_on = vehicle.telemetry_on = False
    link = make_link(vehicle, timings=FcTimings(mode_timeout_s=10.0))
    loop = Lockstep(link, vehicle)
    op = link.set_mode("GUIDED", 0.0)
    loop.run(15.0, until=lambda: not op.pending)
    assert op.state == "failed" and "heartbeat" in op.reason, op.reason
    assert vehicle.commands(mavlink.MAV_CMD_DO_SET_MODE) == []
    link.close()
