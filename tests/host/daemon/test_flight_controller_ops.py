"""Takeoff, land, EKF origin and external navigation through FlightControllerLink, against the
scripted fake vehicle."""

from __future__ import annotations

import math

import pytest
from fc_fake import (
    EKF_GOOD,
    EKF_NO_GPS,
    HOME_ALT_AMSL_M,
    HOME_LAT_E7,
    HOME_LON_E7,
    FakeVehicle,
    Lockstep,
    make_link,
)
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from uwbswarm.daemon.mavlink_operations import FcTimings
from uwbswarm.daemon.mavlink_setpoints import quaternion_from_euler, rotate_ned_to_body


@pytest.fixture
def vehicle():
    v = FakeVehicle()
    yield v
    v.close()


def _first_time(vehicle: FakeVehicle, command: int) -> float | None:
    sent = vehicle.commands(command)
    return sent[0][0] if sent else None


def test_takeoff_waits_for_ekf_then_guided_arm_takeoff_climb(vehicle: FakeVehicle) -> None:
    # The SITL answered NAV_TAKEOFF FAILED until its EKF used GPS (~41 s after boot).
    vehicle.ekf_flags = EKF_NO_GPS
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.takeoff(10.0, loop.t_s)

    def script():
        if loop.t_s >= 20.0:
            vehicle.ekf_flags = EKF_GOOD
        return not op.pending

    loop.run(60.0, until=script)
    assert op.state == "done", op.reason
    mode_t = _first_time(vehicle, mavlink.MAV_CMD_DO_SET_MODE)
    arm_t = _first_time(vehicle, mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
    takeoff_t = _first_time(vehicle, mavlink.MAV_CMD_NAV_TAKEOFF)
    assert mode_t is not None and arm_t is not None and takeoff_t is not None
    assert 20.0 <= mode_t < arm_t < takeoff_t  # nothing asked before the EKF was ready, in order
    assert len(vehicle.commands(mavlink.MAV_CMD_NAV_TAKEOFF)) == 1  # no blind retries
    ((_, cmd),) = vehicle.commands(mavlink.MAV_CMD_NAV_TAKEOFF)
    assert cmd.param7 == pytest.approx(10.0)
    assert link.telemetry.alt_rel_m >= 9.5
    assert "operation_done" in loop.kinds()


def test_takeoff_fails_after_bounded_retries_with_the_fc_reason(vehicle: FakeVehicle) -> None:
    def refuse(msg, now_s):
        vehicle.statustext("Takeoff: motor interlock disabled")
        return mavlink.MAV_RESULT_FAILED

    vehicle.handlers[mavlink.MAV_CMD_NAV_TAKEOFF] = refuse
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.takeoff(5.0, loop.t_s)
    loop.run(60.0, until=lambda: not op.pending)
    assert op.state == "failed"
    assert "NAV_TAKEOFF" in op.reason and "FAILED" in op.reason and "motor interlock" in op.reason, op.reason
    assert len(vehicle.commands(mavlink.MAV_CMD_NAV_TAKEOFF)) == FcTimings().takeoff_attempts
    failed = [e for e in loop.events if e.kind == "operation_failed"]
    assert failed and failed[0].level == "error"


def test_takeoff_fails_when_the_ekf_never_gets_ready(vehicle: FakeVehicle) -> None:
    vehicle.ekf_flags = EKF_NO_GPS
    link = make_link(vehicle, timings=FcTimings(ekf_wait_timeout_s=15.0))
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.takeoff(5.0, loop.t_s)
    loop.run(30.0, until=lambda: not op.pending)
    assert op.state == "failed"
    assert "EKF not ready" in op.reason and "constant-position" in op.reason, op.reason
    assert vehicle.commands(mavlink.MAV_CMD_NAV_TAKEOFF) == []
    assert vehicle.commands(mavlink.MAV_CMD_COMPONENT_ARM_DISARM) == []


def test_takeoff_arming_refused_quotes_prearm(vehicle: FakeVehicle) -> None:
    vehicle.armable = False
    vehicle.prearm_text = "PreArm: Battery below minimum arming voltage"
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.takeoff(5.0, loop.t_s)
    loop.run(60.0, until=lambda: not op.pending)
    assert op.state == "failed"
    assert "not armed" in op.reason and "Battery below minimum" in op.reason, op.reason
    assert len(vehicle.commands(mavlink.MAV_CMD_COMPONENT_ARM_DISARM)) == FcTimings().arm_attempts
    assert vehicle.commands(mavlink.MAV_CMD_NAV_TAKEOFF) == []


def test_takeoff_re_requests_guided_when_it_reverts_on_the_ground(vehicle: FakeVehicle) -> None:
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.takeoff(5.0, loop.t_s)
    done = []

    def script():
        # RC appears once GUIDED was confirmed and the copter is armed: back to STABILIZE.
        if vehicle.armed and not done and vehicle.climb_target_m is None:
            vehicle.mode = "STABILIZE"
            vehicle.handlers[mavlink.MAV_CMD_NAV_TAKEOFF] = lambda m, t: mavlink.MAV_RESULT_FAILED
            done.append(loop.t_s)
        if done and vehicle.mode == "GUIDED":
            vehicle.handlers[mavlink.MAV_CMD_NAV_TAKEOFF] = vehicle._takeoff
        return not op.pending

    loop.run(60.0, until=script)
    assert done
    assert op.state == "done", op.reason
    assert len(vehicle.commands(mavlink.MAV_CMD_DO_SET_MODE)) == 2
    assert "mode_reverted" in loop.kinds()


def test_takeoff_interrupted_by_a_failsafe_mode(vehicle: FakeVehicle) -> None:
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.takeoff(20.0, loop.t_s)

    def script():
        if vehicle.alt_rel_m > 3.0 and vehicle.mode == "GUIDED":
            vehicle.mode = "RTL"
        return not op.pending

    loop.run(60.0, until=script)
    assert op.state == "failed"
    assert "RTL" in op.reason and "failsafe" in op.reason, op.reason
    assert len(vehicle.commands(mavlink.MAV_CMD_DO_SET_MODE)) == 1  # a failsafe is not fought


def test_takeoff_accepted_but_no_climb_fails(vehicle: FakeVehicle) -> None:
    def accept_but_stay(msg, now_s):
        return mavlink.MAV_RESULT_ACCEPTED

    vehicle.handlers[mavlink.MAV_CMD_NAV_TAKEOFF] = accept_but_stay
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.takeoff(5.0, loop.t_s)
    loop.run(60.0, until=lambda: not op.pending)
    assert op.state == "failed"
    assert "no climb" in op.reason, op.reason


def test_land_sets_land_mode_and_waits_for_the_ground(vehicle: FakeVehicle) -> None:
    vehicle.mode, vehicle.armed, vehicle.alt_rel_m = "GUIDED", True, 6.0
    vehicle.landed_state = mavlink.MAV_LANDED_STATE_IN_AIR
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(2.0)
    op = link.land(loop.t_s)
    loop.run(30.0, until=lambda: not op.pending)
    assert op.state == "done", op.reason
    ((_, cmd),) = vehicle.commands(mavlink.MAV_CMD_DO_SET_MODE)
    assert cmd.param2 == 9  # LAND
    assert link.telemetry.landed_state == "ON_GROUND" and "on the ground" in op.reason


def test_land_replaces_a_pending_takeoff(vehicle: FakeVehicle) -> None:
    vehicle.ekf_flags = EKF_NO_GPS
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    takeoff = link.takeoff(5.0, loop.t_s)
    loop.run(1.0)
    land = link.land(loop.t_s)
    assert takeoff.state == "failed" and "replaced by land" in takeoff.reason
    loop.run(5.0, until=lambda: not land.pending)
    assert land.state == "done", land.reason  # already on the ground, disarmed


def test_ekf_origin_confirmed_then_external_nav(vehicle: FakeVehicle) -> None:
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.set_ekf_origin(HOME_LAT_E7, HOME_LON_E7, HOME_ALT_AMSL_M, loop.t_s)
    loop.run(5.0, until=lambda: not op.pending)
    assert op.state == "done", op.reason
    (origin,) = vehicle.messages("SET_GPS_GLOBAL_ORIGIN")
    assert (origin.target_system, origin.latitude, origin.longitude, origin.altitude) == (
        1,
        HOME_LAT_E7,
        HOME_LON_E7,
        488_000,
    )
    assert link.telemetry.ekf_origin == (HOME_LAT_E7, HOME_LON_E7, 488.0)

    link.send_external_nav(
        loop.t_s, [3.0, -4.0, -10.0], [1.0, 2.0, -0.5], quality_pct=80, reset_counter=2, heading_deg=30.0
    )
    link.send_external_nav(loop.t_s + 0.1, [3.1, -4.0, -10.0], [1.0, 2.0, -0.5], 80, 2)
    loop.step()
    first, second = vehicle.messages("ODOMETRY")
    assert (first.frame_id, first.child_frame_id) == (mavlink.MAV_FRAME_LOCAL_FRD, mavlink.MAV_FRAME_BODY_FRD)
    assert (first.x, first.y, first.z) == pytest.approx((3.0, -4.0, -10.0))
    assert first.q == pytest.approx(quaternion_from_euler(0.0, 0.0, math.radians(30.0)), abs=1e-6)
    assert (first.reset_counter, first.quality) == (2, 80)
    assert math.isnan(first.pose_covariance[0])  # unknown: the FC's own noise setting applies
    # The velocity travels in the body frame; rotating it back with q gives what we meant.
    body = (first.vx, first.vy, first.vz)
    assert rotate_ned_to_body(first.q, [1.0, 2.0, -0.5]) == pytest.approx(body, abs=1e-5)
    assert math.hypot(*body) == pytest.approx(math.hypot(1.0, 2.0, -0.5), abs=1e-5)
    # Without a heading the FC's own attitude (yaw 90 deg from the fake) is used.
    assert second.q == pytest.approx(quaternion_from_euler(0.01, -0.02, math.radians(90.0)), abs=1e-5)
    assert second.time_usec > first.time_usec


def test_external_nav_without_velocity_uses_vision_position_estimate(vehicle: FakeVehicle) -> None:
    link = make_link(vehicle)
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    link.send_external_nav(loop.t_s, [1.0, 2.0, -3.0], None, quality_pct=50, reset_counter=1)
    loop.step()
    assert vehicle.messages("ODOMETRY") == []
    (vpe,) = vehicle.messages("VISION_POSITION_ESTIMATE")
    assert (vpe.x, vpe.y, vpe.z, vpe.reset_counter) == pytest.approx((1.0, 2.0, -3.0, 1))
    assert vpe.yaw == pytest.approx(math.radians(90.0), abs=1e-5)
    with pytest.raises(ValueError, match="finite"):
        link.send_external_nav(loop.t_s, [float("nan"), 0.0, 0.0], None, 50, 1)


def test_ekf_origin_that_differs_fails_with_reason(vehicle: FakeVehicle) -> None:
    vehicle.origin = (HOME_LAT_E7 + 1000, HOME_LON_E7, 480_000)  # the EKF already has one
    link = make_link(vehicle, timings=FcTimings(origin_attempts=2))
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.set_ekf_origin(HOME_LAT_E7, HOME_LON_E7, HOME_ALT_AMSL_M, loop.t_s)
    loop.run(20.0, until=lambda: not op.pending)
    assert op.state == "failed"
    assert "reports origin" in op.reason and "not ours" in op.reason, op.reason
    assert len(vehicle.messages("SET_GPS_GLOBAL_ORIGIN")) == 2


def test_ekf_origin_without_answer_fails(vehicle: FakeVehicle) -> None:
    vehicle.handlers[mavlink.MAV_CMD_REQUEST_MESSAGE] = lambda m, t: None
    link = make_link(vehicle, timings=FcTimings(origin_attempts=3))
    loop = Lockstep(link, vehicle)
    loop.run(1.0)
    op = link.set_ekf_origin(HOME_LAT_E7, HOME_LON_E7, HOME_ALT_AMSL_M, loop.t_s)
    loop.run(20.0, until=lambda: not op.pending)
    assert op.state == "failed" and "no GPS_GLOBAL_ORIGIN came back" in op.reason, op.reason
    assert len(vehicle.messages("SET_GPS_GLOBAL_ORIGIN")) == 3
