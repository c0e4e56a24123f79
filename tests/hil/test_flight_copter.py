"""The simulated ArduPilot Copter, driven over loopback MAVLink 2 as a companion computer would.

Every test runs on virtual time in lockstep (the client sends, the vehicle receives exactly that
and steps, the client reads exactly what it sent), so nothing depends on the machine's speed.
Start-up times are shortened (EKF ready after 4 s instead of 41) except where the observed SITL
timing itself is the subject.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from uwbswarm.geodesy import GeodeticOrigin, enu_to_wgs84
from uwbswarm_hil.flight import SimulatedCopter, VehicleParams
from uwbswarm_hil.flight.client import GroundClient, Lockstep

ORIGIN = GeodeticOrigin(48.137, 11.575, 520.0)
SYSID = 7
FAST = {"arming_ready_s": 2.0, "ekf_ready_s": 4.0, "rc_input_s": 1.0, "gps_fix_s": 1.0}
DT = 0.05
GUIDED, STABILIZE, LOITER, LAND = 4, 0, 5, 9
ACCEPTED, DENIED, UNSUPPORTED, FAILED = 0, 2, 3, 4
MakeFn = Callable[..., Lockstep]


@pytest.fixture
def make() -> Iterator[MakeFn]:
    made: list[tuple[SimulatedCopter, GroundClient]] = []

    def _make(seed: int = 0, start: tuple[float, float, float] = (0.0, 0.0, 0.0), *,
              signing_key: bytes | None = None, client_key: bytes | None = None,
              **params: object) -> Lockstep:
        vehicle = SimulatedCopter(system_id=SYSID, port=0, origin=ORIGIN, start_enu_m=start,
                                  params=VehicleParams(**{**FAST, **params}), seed=seed,
                                  signing_key=signing_key)
        client = GroundClient(vehicle.port, signing_key=client_key)
        made.append((vehicle, client))
        return Lockstep(vehicle, client, dt_s=DT)

    yield _make
    for vehicle, client in made:
        vehicle.close()
        client.close()


def at(t: float, when: float) -> bool:
    return abs(t - when) < DT / 2


def hello(ls: Lockstep) -> None:
    ls.client.send(ls.client.mav.heartbeat_encode(18, 8, 0, 0, 0))


def command(ls: Lockstep, cmd: int, *params: float) -> None:
    ls.client.command_long(SYSID, cmd, *params)


def set_mode(ls: Lockstep, mode: int) -> None:
    ls.client.send(ls.client.mav.set_mode_encode(SYSID, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode))


def acks(ls: Lockstep, cmd: int, since_s: float = -1.0) -> list[int]:
    return [m.result for _, m in ls.client.of_type("COMMAND_ACK", since_s) if m.command == cmd]


def texts(ls: Lockstep) -> list[str]:
    return [m.text for _, m in ls.client.of_type("STATUSTEXT")]


def global_target(ls: Lockstep, enu: np.ndarray, vel_enu: np.ndarray | None = None, *,
                  frame: int = mavlink.MAV_FRAME_GLOBAL_INT, alt: float | None = None) -> None:
    """SET_POSITION_TARGET_GLOBAL_INT at an ENU point (AMSL altitude unless alt is given)."""
    lat, lon, h = enu_to_wgs84(enu, ORIGIN)[0]
    mask = 3576 if vel_enu is None else 3520
    v = (0.0, 0.0, 0.0) if vel_enu is None else (vel_enu[1], vel_enu[0], -vel_enu[2])
    ls.client.send(ls.client.mav.set_position_target_global_int_encode(
        0, SYSID, 1, frame, mask, round(lat * 1e7), round(lon * 1e7), h if alt is None else alt,
        *v, 0, 0, 0, 0, 0))


def fly_up(ls: Lockstep, alt_m: float = 10.0) -> None:
    """Boot, GUIDED after the RC revert and EKF readiness, arm, take off, wait at the top."""
    def each(t: float) -> None:
        if at(t, 0.0):
            hello(ls)
        if at(t, 4.5):
            set_mode(ls, GUIDED)
        if at(t, 5.0):
            command(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if at(t, 5.5):
            command(ls, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt_m)
    ls.run_until(5.5 + alt_m / 2.5 + 4.0, each)
    assert ls.vehicle.mode == "GUIDED" and ls.vehicle.armed, texts(ls)
    assert abs(ls.vehicle.estimate_enu_m[2] - ls.vehicle.home_enu_m[2] - alt_m) < 0.3


# ---------------------------------------------------------------------- start-up as observed on SITL
def test_silent_until_spoken_to_then_heartbeat_from_0_9_s(make: MakeFn) -> None:
    ls = make()
    ls.run_until(2.0)
    assert ls.client.messages == [] and ls.vehicle.datagrams_sent == 0   # nobody to answer yet
    ls.run_until(12.0, lambda t: hello(ls) if at(t, 2.5) else None)
    beats = ls.client.of_type("HEARTBEAT")
    times = [t for t, _ in beats]
    assert times[0] == pytest.approx(2.9, abs=1e-6)   # 0.9 s after boot + whole seconds
    assert np.allclose(np.diff(times), 1.0)
    hb = beats[0][1]
    assert (hb.get_srcSystem(), hb.get_srcComponent(), hb.type, hb.autopilot) == (SYSID, 1, 2, 3)
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert all(m.get_header().incompat_flags == 0 for _, m in ls.client.messages)   # MAVLink 2, unsigned
    assert all(m.get_msgbuf()[0] == mavlink.PROTOCOL_MARKER_V2 for _, m in ls.client.messages)


def test_sitl_start_up_timing_with_default_parameters(make: MakeFn) -> None:
    ls = make(arming_ready_s=23.0, ekf_ready_s=41.0, rc_input_s=5.0, gps_fix_s=10.0)

    def each(t: float) -> None:
        if at(t, 0.0):
            hello(ls)
        if at(t, 22.0) or at(t, 24.0):
            command(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)    # in STABILIZE (after the revert)
        if at(t, 24.5):
            command(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    ls.run_until(43.0, each)
    gpi = ls.client.of_type("GLOBAL_POSITION_INT")
    assert gpi[0][0] == pytest.approx(2.5, abs=1e-6)
    assert all(m.lat == 0 and m.lon == 0 for t, m in gpi if t < 41.0)
    assert all(m.lat != 0 and m.lon != 0 for t, m in gpi if t >= 41.05)
    assert acks(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM) == [FAILED, ACCEPTED, ACCEPTED]
    ekf = ls.client.of_type("EKF_STATUS_REPORT")
    assert all(m.flags != 0x33F for t, m in ekf if t < 41.0)
    assert ekf[-1][1].flags == 0x33F
    gps = ls.client.last("GPS_RAW_INT")
    assert (gps.fix_type, gps.satellites_visible) == (6, 10)


def test_guided_reverts_to_stabilize_once_when_rc_appears(make: MakeFn) -> None:
    ls = make(rc_input_s=3.0)

    def each(t: float) -> None:
        if at(t, 0.0):
            hello(ls)
        if at(t, 1.0) or at(t, 5.0):
            set_mode(ls, GUIDED)
    ls.run_until(10.0, each)
    assert acks(ls, mavlink.MAVLINK_MSG_ID_SET_MODE) == [ACCEPTED, ACCEPTED]
    modes = [(t, m.custom_mode) for t, m in ls.client.of_type("HEARTBEAT")]
    assert [m for t, m in modes if 1.0 < t < 3.0] == [GUIDED, GUIDED]
    assert [m for t, m in modes if 3.0 < t < 5.0] == [STABILIZE, STABILIZE]
    assert all(m == GUIDED for t, m in modes if t > 5.0)   # once only


def test_rc_revert_can_be_switched_off(make: MakeFn) -> None:
    ls = make(rc_input_s=3.0, rc_mode_revert=False)
    ls.run_until(6.0, lambda t: (hello(ls), set_mode(ls, GUIDED)) if at(t, 0.5) else None)
    assert ls.client.last("HEARTBEAT").custom_mode == GUIDED


# ---------------------------------------------------------------------- arming and takeoff
def test_arming_failures_say_why(make: MakeFn) -> None:
    ls = make()

    def each(t: float) -> None:
        if at(t, 0.0):
            hello(ls)
        if at(t, 1.0):
            command(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)    # before arming_ready_s
        if at(t, 2.5):
            set_mode(ls, GUIDED)
        if at(t, 3.0):
            command(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)    # GUIDED, EKF has no position yet
        if at(t, 3.5):
            set_mode(ls, LAND)
        if at(t, 4.5):
            command(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)    # LAND is not armable
    ls.run_until(5.0, each)
    assert acks(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM) == [FAILED, FAILED, FAILED]
    assert texts(ls) == ["PreArm: AHRS not healthy", "PreArm: Need Position Estimate",
                         "Arm: Mode not armable"]
    assert not ls.vehicle.armed


def test_takeoff_refused_until_the_ekf_is_ready_then_climbs(make: MakeFn) -> None:
    ls = make(ekf_ready_s=8.0)
    takeoff = mavlink.MAV_CMD_NAV_TAKEOFF

    def each(t: float) -> None:
        if at(t, 0.0):
            hello(ls)
        if at(t, 1.5):
            set_mode(ls, GUIDED)
        if at(t, 3.0):
            command(ls, takeoff, 0, 0, 0, 0, 0, 0, 10)                    # not armed
        if at(t, 3.5):
            command(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)   # forced past the PreArm check
        if at(t, 4.0):
            command(ls, takeoff, 0, 0, 0, 0, 0, 0, 10)                    # armed, EKF not using GPS
        if at(t, 8.5):
            command(ls, takeoff, 0, 0, 0, 0, 0, 0, -1)                    # target below us
        if at(t, 9.0):
            ls.client.send(ls.client.mav.command_int_encode(SYSID, 1, mavlink.MAV_FRAME_GLOBAL, takeoff, 0, 0,
                                                            0, 0, 0, 0, 0, 0, 10))   # wrong frame
        if at(t, 9.5):
            ls.client.send(ls.client.mav.command_int_encode(SYSID, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                                            takeoff, 0, 0, 0, 0, 0, 0, 0, 0, 10))
        if at(t, 11.0):
            command(ls, takeoff, 0, 0, 0, 0, 0, 0, 20)                    # already flying
    ls.run_until(16.0, each)
    assert acks(ls, takeoff) == [FAILED, FAILED, FAILED, DENIED, ACCEPTED, FAILED]
    states = [(t, m.landed_state) for t, m in ls.client.of_type("EXTENDED_SYS_STATE")]
    assert {s for t, s in states if 10.0 < t < 13.0} == {mavlink.MAV_LANDED_STATE_TAKEOFF}
    assert states[-1][1] == mavlink.MAV_LANDED_STATE_IN_AIR
    rel = ls.client.last("GLOBAL_POSITION_INT").relative_alt / 1000
    assert rel == pytest.approx(10.0, abs=0.3)
    climb = [m.vz for t, m in ls.client.of_type("GLOBAL_POSITION_INT") if 10.5 < t < 12.5]
    assert -260 <= min(climb) <= -200   # WPNAV_SPEED_UP 2.5 m/s, NED down positive in cm/s


def test_every_command_gets_an_ack_unknown_ones_unsupported(make: MakeFn) -> None:
    ls = make()
    ls.run_until(1.0, lambda t: (hello(ls), command(ls, 31000), command(ls, mavlink.MAV_CMD_DO_SET_HOME, 1))
                 if at(t, 0.5) else None)
    assert acks(ls, 31000) == [UNSUPPORTED] and acks(ls, mavlink.MAV_CMD_DO_SET_HOME) == [UNSUPPORTED]


# ---------------------------------------------------------------------- setpoints
def test_setpoints_dropped_outside_guided_and_echoed_in_guided(make: MakeFn) -> None:
    ls = make()
    fly_up(ls)
    v = ls.vehicle
    start = v.estimate_enu_m
    target = start + np.array([30.0, 0.0, 0.0])
    t0 = ls.t
    ls.run_until(t0 + 3.0, lambda t: set_mode(ls, LOITER) if at(t, t0) else
                 global_target(ls, target) if at(t, t0 + 0.5) else None)
    assert v.setpoints_dropped == 1
    assert np.linalg.norm(v.estimate_enu_m - start) < 0.5          # LOITER held; the target was ignored
    assert not ls.client.of_type("POSITION_TARGET_GLOBAL_INT", t0 + 0.2)
    t1 = ls.t
    ls.run_until(t1 + 8.0, lambda t: set_mode(ls, GUIDED) if at(t, t1) else
                 global_target(ls, target) if at(t, t1 + 0.5) else None)
    echoes = ls.client.of_type("POSITION_TARGET_GLOBAL_INT", t1 + 0.5)
    assert echoes and echoes[0][0] - (t1 + 0.5) <= 0.25 + 1e-9
    echo = echoes[-1][1]
    lat, lon, h = enu_to_wgs84(target, ORIGIN)[0]
    assert (echo.coordinate_frame, echo.type_mask) == (mavlink.MAV_FRAME_GLOBAL, 0xFDF8)
    assert (echo.lat_int, echo.lon_int) == (round(lat * 1e7), round(lon * 1e7))
    assert echo.alt == pytest.approx(h, abs=0.01)
    # SITL was within 0.2 m of a target 30 m away 7 s after it was sent; here (a trapezoidal WPNav
    # profile, drag taken up by the velocity I term) 0.25 m after 7.5 s, on its own estimate
    assert np.linalg.norm(v.estimate_enu_m - target) < 0.3
    local = ls.client.last("POSITION_TARGET_LOCAL_NED")
    assert (local.coordinate_frame, local.type_mask) == (mavlink.MAV_FRAME_LOCAL_NED, 3576)


def test_relative_altitude_targets_are_above_home(make: MakeFn) -> None:
    ls = make()
    fly_up(ls)
    v = ls.vehicle
    target = v.estimate_enu_m + np.array([0.0, 5.0, 0.0])
    t0 = ls.t
    relative = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    ls.run_until(t0 + 6.0, lambda t: global_target(ls, target, frame=relative, alt=15.0)
                 if at(t, t0) else None)
    echo = ls.client.last("POSITION_TARGET_GLOBAL_INT")
    assert echo.alt == pytest.approx(v.home_amsl_m() + 15.0, abs=0.01)    # echoed as AMSL
    assert v.estimate_enu_m[2] - v.home_enu_m[2] == pytest.approx(15.0, abs=0.2)


def test_pos_vel_targets_track_a_moving_point(make: MakeFn, seed: int) -> None:
    ls = make(seed, wind_enu_mps=(3.0, -2.0, 0.0), gust_sigma_mps=1.0)
    fly_up(ls)
    v = ls.vehicle
    p0 = v.estimate_enu_m.copy()
    vel = np.array([4.0, 3.0, 0.5])
    t0 = ls.t
    errors_est, errors_true = [], []

    def each(t: float) -> None:
        if ls.k % 2 == 0:   # 10 Hz
            global_target(ls, p0 + vel * (t - t0), vel)
        if t > t0 + 5.0:
            target = p0 + vel * (t - t0)
            errors_est.append(np.linalg.norm(v.estimate_enu_m - target))
            errors_true.append(np.linalg.norm(v.true_position_enu_m - target))
    ls.run_until(t0 + 20.0, each)
    print(f"seed {seed}: tracking error on the estimate max {max(errors_est):.2f} m, of the truth max "
          f"{max(errors_true):.2f} m")
    assert max(errors_est) < 0.5, f"seed {seed}"
    assert max(errors_true) < 3.0, f"seed {seed}"          # the estimate's own error on top
    assert not ls.client.of_type("POSITION_TARGET_GLOBAL_INT", t0 + 0.5)   # no waypoint in PosVelAccel
    local = ls.client.last("POSITION_TARGET_LOCAL_NED")
    assert local.type_mask == 3072
    assert (local.vx, local.vy, local.vz) == pytest.approx((3.0, 4.0, -0.5), abs=1e-3)


def test_waypoint_speed_limit_and_velocity_limit(make: MakeFn) -> None:
    ls = make(gust_sigma_mps=0.0)
    fly_up(ls)
    v = ls.vehicle
    t0 = ls.t
    speeds = []
    target = v.estimate_enu_m + np.array([250.0, 0.0, 0.0])
    ls.run_until(t0 + 20.0, lambda t: (global_target(ls, target) if at(t, t0) else None,
                                       speeds.append(math.hypot(*v.true_velocity_enu_mps[:2]))))
    assert max(speeds) == pytest.approx(10.0, abs=0.3)        # WPNAV_SPEED, not time synchronized
    speeds.clear()
    t1 = ls.t

    def fast(t: float) -> None:
        if ls.k % 2 == 0:
            ls.client.send(ls.client.mav.set_position_target_local_ned_encode(
                0, SYSID, 1, mavlink.MAV_FRAME_LOCAL_NED, 3527, 0, 0, 0, 0.0, -25.0, 0, 0, 0, 0, 0, 0))
        speeds.append(math.hypot(*v.true_velocity_enu_mps[:2]))
    ls.run_until(t1 + 10.0, fast)
    assert 11.5 < max(speeds) <= 12.2                          # max_speed_mps 12 caps a 25 m/s demand


def test_guid_timeout_stops_velocity_targets_but_not_positions(make: MakeFn) -> None:
    ls = make(gust_sigma_mps=0.0)
    fly_up(ls)
    v = ls.vehicle
    t0 = ls.t
    speed: dict[float, float] = {}

    def each(t: float) -> None:
        if at(t, t0):
            ls.client.send(ls.client.mav.set_position_target_local_ned_encode(
                0, SYSID, 1, mavlink.MAV_FRAME_LOCAL_NED, 3527, 0, 0, 0, 3.0, 0.0, 0.0, 0, 0, 0, 0, 0))
        speed[round(t - t0, 2)] = math.hypot(*v.estimate_velocity_enu_mps[:2])
    ls.run_until(t0 + 8.0, each)
    assert speed[2.9] > 2.7                     # still flying just before GUID_TIMEOUT (3 s)
    assert speed[4.0] < 0.5 and speed[6.0] < 0.2  # stopping right after it
    target = v.estimate_enu_m + np.array([0.0, 40.0, 0.0])
    t1 = ls.t
    ls.run_until(t1 + 12.0, lambda t: global_target(ls, target) if at(t, t1) else None)
    assert np.linalg.norm(v.estimate_enu_m - target) < 0.3   # a position target has no timeout


@pytest.mark.parametrize("bad", ["nan velocity", "unsupported frame", "force"])
def test_invalid_setpoint_stops_and_holds(make: MakeFn, bad: str) -> None:
    ls = make(gust_sigma_mps=0.0)
    fly_up(ls)
    v = ls.vehicle
    t0 = ls.t
    mav = ls.client.mav

    def each(t: float) -> None:
        if at(t, t0):
            ls.client.send(mav.set_position_target_local_ned_encode(
                0, SYSID, 1, mavlink.MAV_FRAME_LOCAL_NED, 3527, 0, 0, 0, 5.0, 0.0, 0.0, 0, 0, 0, 0, 0))
        if at(t, t0 + 2.0):
            frame, mask, vx = mavlink.MAV_FRAME_LOCAL_NED, 3527, 5.0
            if bad == "nan velocity":
                vx = float("nan")
            elif bad == "unsupported frame":
                frame = mavlink.MAV_FRAME_MISSION
            else:
                mask = 3527 & ~(0b111 << 6) | 512
            ls.client.send(mav.set_position_target_local_ned_encode(0, SYSID, 1, frame, mask, 0, 0, 0, vx,
                                                                    0, 0, 0, 0, 0, 0, 0))
    ls.run_until(t0 + 6.0, each)
    assert math.hypot(*v.estimate_velocity_enu_mps[:2]) < 0.2
    assert ls.client.last("POSITION_TARGET_LOCAL_NED").type_mask == 3079   # VelAccel with zero velocity


# ---------------------------------------------------------------------- estimation
def test_estimate_is_not_the_truth_and_stays_bounded(make: MakeFn, seed: int) -> None:
    ls = make(seed)
    fly_up(ls)
    v = ls.vehicle
    t0 = ls.t
    err = []
    ls.run_until(t0 + 30.0, lambda t: err.append(v.estimate_enu_m - v.true_position_enu_m))
    e = np.array(err)
    horizontal = np.linalg.norm(e[:, :2], axis=1)
    print(f"seed {seed}: estimate error horizontal mean {horizontal.mean():.2f} max {horizontal.max():.2f} m")
    assert horizontal.min() > 0.0 and np.ptp(e[:, 0]) > 0.01, f"seed {seed}: the estimate never moves"
    assert horizontal.max() < 2.5, f"seed {seed}"   # GPS sigma 0.5 m per axis
    gpi = ls.client.last("GLOBAL_POSITION_INT")
    lat, lon, _ = enu_to_wgs84(v.estimate_enu_m, ORIGIN)[0]
    assert abs(gpi.lat - lat * 1e7) < 30 and abs(gpi.lon - lon * 1e7) < 30   # it reports its estimate


def horizontal_error(v: SimulatedCopter) -> float:
    return float(np.linalg.norm((v.estimate_enu_m - v.true_position_enu_m)[:2]))


def extnav(ls: Lockstep, noise_m: float, rng: np.random.Generator, reset: int = 0) -> None:
    """ODOMETRY as the companion would send it: its own position fix (truth plus its error)."""
    p = ls.vehicle.true_position_enu_m + rng.normal(0, noise_m, 3)
    ls.client.send(ls.client.mav.odometry_encode(
        0, mavlink.MAV_FRAME_LOCAL_FRD, mavlink.MAV_FRAME_BODY_FRD, p[1], p[0], -p[2], [1, 0, 0, 0],
        float("nan"), float("nan"), float("nan"), float("nan"), float("nan"), float("nan"),
        [float("nan")] * 21, [float("nan")] * 21, reset, 0, 80))


def test_gps_denied_flies_on_external_nav_and_drifts_without_it(make: MakeFn, seed: int) -> None:
    ls = make(seed, gps_denied=True, gust_sigma_mps=0.5)
    v = ls.vehicle
    rng = np.random.default_rng(seed + 100)
    lat, lon, h = ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.height_m
    mav = ls.client.mav

    def boot(t: float) -> None:
        if at(t, 0.0):
            hello(ls)
        if at(t, 1.5):
            set_mode(ls, GUIDED)
        if t > 2.0 and ls.k % 2 == 0:
            extnav(ls, 0.05, rng)    # before the origin: ignored
        if at(t, 3.0):
            command(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if at(t, 4.0):
            ls.client.send(mav.set_gps_global_origin_encode(SYSID, round(lat * 1e7), round(lon * 1e7),
                                                            round(h * 1000)))
        if at(t, 6.0):
            command(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if at(t, 6.5):
            command(ls, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10)
    ls.run_until(14.0, boot)
    assert v.extnav_ignored > 0 and v.extnav_received > 0
    assert acks(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM) == [FAILED, ACCEPTED]
    assert acks(ls, mavlink.MAV_CMD_NAV_TAKEOFF) == [ACCEPTED]
    origin = ls.client.last("GPS_GLOBAL_ORIGIN")
    assert (origin.latitude, origin.longitude) == (round(lat * 1e7), round(lon * 1e7))
    assert ls.client.last("GPS_RAW_INT").fix_type == 0
    assert ls.client.last("EKF_STATUS_REPORT").flags == 0x33F
    # with external nav: the estimate stays within the companion's own error
    t0 = ls.t
    aided = []
    ls.run_until(t0 + 20.0, lambda t: (extnav(ls, 0.05, rng) if ls.k % 2 == 0 else None,
                                       aided.append(horizontal_error(v))))
    # without it: dead reckoning, the error grows, the EKF says so, the failsafe lands
    t1 = ls.t
    drift = []
    ls.run_until(t1 + 0.95, lambda t: drift.append(horizontal_error(v)))
    print(f"seed {seed}: aided error max {max(aided):.3f} m; 0.95 s without: {drift[-1]:.3f} m")
    assert max(aided) < 0.3, f"seed {seed}"
    assert ls.client.last("EKF_STATUS_REPORT").flags == 0x33F   # not yet timed out (extnav_timeout_s 1 s)
    ls.run_until(t1 + 12.0)
    flags = ls.client.last("EKF_STATUS_REPORT").flags
    assert not flags & mavlink.EKF_POS_HORIZ_ABS, f"seed {seed}: flags {flags:#x}"
    assert "EKF Failsafe: changed to LAND mode" in texts(ls)
    assert v.mode == "LAND"


def test_dead_reckoning_error_grows_with_time(make: MakeFn, seed: int) -> None:
    ls = make(seed, gps_denied=True, gust_sigma_mps=0.0, ekf_failsafe_s=100.0, imu_bias_mps2=0.1)
    v = ls.vehicle
    rng = np.random.default_rng(seed)
    mav = ls.client.mav

    def each(t: float) -> None:
        if at(t, 0.0):
            hello(ls)
            ls.client.send(mav.set_gps_global_origin_encode(SYSID, round(ORIGIN.lat_deg * 1e7),
                                                            round(ORIGIN.lon_deg * 1e7),
                                                            round(ORIGIN.height_m * 1e3)))
        if at(t, 1.5):
            set_mode(ls, GUIDED)
        if t < 14.0 and ls.k % 2 == 0:
            extnav(ls, 0.02, rng)
        if at(t, 3.0):
            command(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if at(t, 3.5):
            command(ls, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10)
    err: dict[int, float] = {}
    ls.run_until(34.0, lambda t: (each(t), err.__setitem__(round(t * 20), horizontal_error(v))))
    e5, e10, e20 = err[round(19.0 * 20)], err[round(24.0 * 20)], err[round(34.0 * 20)]
    print(f"seed {seed}: drift after 5 s {e5:.2f} m, 10 s {e10:.2f} m, 20 s {e20:.2f} m")
    assert e5 < e10 < e20, f"seed {seed}"
    assert e20 > 5.0, f"seed {seed}"   # 0.5 * 0.1/sqrt(2)... per axis * t^2: metres after 20 s


# ---------------------------------------------------------------------- landing, disarming, failing
def test_land_disarms_on_touchdown(make: MakeFn) -> None:
    ls = make()
    fly_up(ls, 5.0)
    t0 = ls.t
    ls.run_until(t0 + 20.0, lambda t: command(ls, mavlink.MAV_CMD_NAV_LAND) if at(t, t0) else None)
    assert acks(ls, mavlink.MAV_CMD_NAV_LAND) == [ACCEPTED]
    states = [(t, m.landed_state) for t, m in ls.client.of_type("EXTENDED_SYS_STATE", t0 + 0.5)]
    assert states[0][1] == mavlink.MAV_LANDED_STATE_LANDING
    assert states[-1][1] == mavlink.MAV_LANDED_STATE_ON_GROUND
    beats = ls.client.of_type("HEARTBEAT", t0 + 0.5)
    assert beats[0][1].custom_mode == LAND and beats[0][1].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert not beats[-1][1].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert ls.vehicle.true_position_enu_m[2] == 0.0 and not ls.vehicle.armed
    # 5 m at LAND_SPEED 0.5 m/s (below LAND_ALT_LOW), plus the land detector's 1 s
    disarmed = next(t for t, m in beats if not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    assert 10.0 < disarmed - t0 < 13.5


def test_auto_disarm_on_the_ground_after_disarm_delay(make: MakeFn) -> None:
    ls = make(disarm_delay_s=10.0)
    armed_s: list[float] = []

    def each(t: float) -> None:
        if at(t, 0.0):
            hello(ls)
        if at(t, 5.0):
            set_mode(ls, GUIDED)
            command(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if ls.vehicle.armed:
            armed_s.append(t)
    ls.run_until(20.0, each)
    assert acks(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM) == [ACCEPTED]
    assert armed_s[-1] - armed_s[0] == pytest.approx(10.0, abs=0.11)


def test_a_failed_flight_controller_goes_silent_and_falls(make: MakeFn) -> None:
    ls = make()
    fly_up(ls)
    v = ls.vehicle
    v.fail()
    sent = v.datagrams_sent
    ls.run_until(ls.t + 5.0, lambda t: hello(ls))
    assert v.datagrams_sent == sent and v.datagrams_received == ls.client.datagrams_sent
    assert v.true_position_enu_m[2] == 0.0 and v.body.last_impact_mps > 10.0


def test_a_cut_link_loses_both_ways_and_the_vehicle_flies_on(make: MakeFn) -> None:
    ls = make(gust_sigma_mps=0.0)
    fly_up(ls)
    v = ls.vehicle
    v.set_link_down(True)
    sent = v.datagrams_sent
    t0 = ls.t
    target = v.estimate_enu_m + np.array([10.0, 0.0, 0.0])
    ls.run_until(t0 + 6.0, lambda t: global_target(ls, target) if at(t, t0) else None)
    assert v.datagrams_sent == sent and v.datagrams_received == ls.client.datagrams_sent
    assert v.armed and v.estimate_enu_m[0] < target[0] - 9.0    # the target never arrived
    v.set_link_down(False)
    t1 = ls.t
    ls.run_until(t1 + 8.0, lambda t: global_target(ls, target) if at(t, t1) else None)
    assert ls.client.of_type("HEARTBEAT", t1) and np.linalg.norm(v.estimate_enu_m - target) < 0.3


def test_battery_drains_with_flight_time(make: MakeFn) -> None:
    ls = make(battery_capacity_mah=500.0)
    fly_up(ls)
    first = ls.client.of_type("BATTERY_STATUS")[0][1]
    ls.run_until(ls.t + 30.0)
    last = ls.client.last("BATTERY_STATUS")
    sys_status = ls.client.last("SYS_STATUS")
    assert last.battery_remaining < first.battery_remaining - 40   # 30 A for 30 s: 250 mAh of 500
    assert last.voltages[0] < first.voltages[0]
    assert sys_status.battery_remaining == last.battery_remaining


# ---------------------------------------------------------------------- streams
def test_message_interval_requests(make: MakeFn) -> None:
    ls = make()
    gpi = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
    interval = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL

    def each(t: float) -> None:
        if at(t, 0.0):
            hello(ls)
        if at(t, 3.0):
            command(ls, interval, gpi, 100_000)
            command(ls, interval, mavlink.MAVLINK_MSG_ID_ATTITUDE, -1)
            command(ls, interval, 9999, 100_000)
            command(ls, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    ls.run_until(8.0, each)
    assert acks(ls, interval) == [ACCEPTED, ACCEPTED, FAILED]
    rate = len(ls.client.of_type("GLOBAL_POSITION_INT", 4.0)) / 4.0
    assert rate == pytest.approx(10.0, abs=0.3)
    assert not ls.client.of_type("ATTITUDE", 3.1)
    assert ls.client.last("AUTOPILOT_VERSION").capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2


# ---------------------------------------------------------------------- signing
KEY = bytes(range(32))


@pytest.mark.parametrize("client_key", [KEY, bytes(32 * [7]), None],
                         ids=["right key", "wrong key", "unsigned"])
def test_signing_accepts_only_the_right_key(make: MakeFn, client_key: bytes | None) -> None:
    ls = make(signing_key=KEY, client_key=client_key)
    ls.run_until(5.0, lambda t: (hello(ls), command(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1))
                 if at(t, 3.0) else None)
    v = ls.vehicle
    if client_key == KEY:
        assert acks(ls, mavlink.MAV_CMD_COMPONENT_ARM_DISARM) == [ACCEPTED] and v.armed
        assert all(m.get_header().incompat_flags & 1 for _, m in ls.client.messages)   # it signs its own
        assert ls.client.mav.signing.goodsig_count > 0 and ls.client.mav.signing.badsig_count == 0
    else:
        assert v.datagrams_sent == 0 and not v.armed   # dropped: no reply address was ever learnt
        assert (v.rejected_bad_signature, v.rejected_unsigned) == ((2, 0) if client_key else (0, 2))


# ---------------------------------------------------------------------- determinism
def trajectory(make: MakeFn, seed: int) -> tuple[np.ndarray, list[bytes]]:
    ls = make(seed, wind_enu_mps=(2.0, 0.0, 0.0), gust_sigma_mps=1.0)
    fly_up(ls)
    v = ls.vehicle
    p0 = v.estimate_enu_m.copy()
    track = []
    t0 = ls.t

    def each(t: float) -> None:
        if ls.k % 2 == 0:
            global_target(ls, p0 + np.array([3.0, 1.0, 0.0]) * (t - t0), np.array([3.0, 1.0, 0.0]))
        track.append(np.concatenate([v.true_position_enu_m, v.estimate_enu_m]))
    ls.run_until(t0 + 5.0, each)
    return np.array(track), [m.get_msgbuf() for _, m in ls.client.messages]


def test_same_seed_same_inputs_same_flight(make: MakeFn, seed: int) -> None:
    a, msgs_a = trajectory(make, seed)
    b, msgs_b = trajectory(make, seed)
    c, _ = trajectory(make, seed + 1000)
    assert np.array_equal(a, b) and msgs_a == msgs_b, f"seed {seed}"
    assert not np.array_equal(a, c), f"seed {seed}"


# ---------------------------------------------------------------------- the rest of the surface
def test_rtl_climbs_returns_home_and_lands(make: MakeFn) -> None:
    ls = make(gust_sigma_mps=0.0)
    fly_up(ls, 5.0)
    v = ls.vehicle
    away = v.estimate_enu_m + np.array([20.0, 0.0, 0.0])
    t0 = ls.t
    heights = []
    ls.run_until(t0 + 60.0, lambda t: (global_target(ls, away) if at(t, t0) else None,
                                       command(ls, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) if at(t, t0 + 6.0)
                                       else None, heights.append(float(v.estimate_enu_m[2]))))
    assert acks(ls, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == [ACCEPTED]
    assert max(heights) == pytest.approx(v.home_enu_m[2] + 15.0, abs=0.3)   # RTL_ALT 15 m
    assert np.linalg.norm((v.true_position_enu_m - v.home_enu_m)[:2]) < 2.0
    assert v.landed_state == "ON_GROUND" and not v.armed


def test_body_frame_velocity_follows_the_heading(make: MakeFn) -> None:
    ls = make(gust_sigma_mps=0.0)
    fly_up(ls)
    v = ls.vehicle
    heading = v.yaw_rad
    t0 = ls.t
    ls.run_until(t0 + 2.5, lambda t: ls.client.send(ls.client.mav.set_position_target_local_ned_encode(
        0, SYSID, 1, mavlink.MAV_FRAME_BODY_NED, 3527, 0, 0, 0, 2.0, 0.0, 0.0, 0, 0, 0, 0, 0)))
    ve, vn = v.estimate_velocity_enu_mps[:2]
    assert math.hypot(ve, vn) == pytest.approx(2.0, abs=0.2)
    assert abs(math.atan2(ve, vn) - heading) < 0.05    # forward is where the nose points


def test_external_nav_frames_and_the_first_origin(make: MakeFn) -> None:
    ls = make(gps_denied=True)
    v = ls.vehicle
    mav = ls.client.mav
    origin_e7 = (round(ORIGIN.lat_deg * 1e7), round(ORIGIN.lon_deg * 1e7))

    def each(t: float) -> None:
        if at(t, 0.0):
            hello(ls)
            ls.client.send(mav.set_gps_global_origin_encode(SYSID, *origin_e7, round(ORIGIN.height_m * 1e3)))
        if at(t, 0.5):   # a second origin is ignored and not answered (GCS_MAVLINK::set_ekf_origin)
            ls.client.send(mav.set_gps_global_origin_encode(SYSID, origin_e7[0] + 1000, origin_e7[1], 0))
        if at(t, 1.0):   # ArduPilot takes ODOMETRY only as a LOCAL_FRD pose with a BODY_FRD twist
            ls.client.send(mav.odometry_encode(0, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
                                               0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, [0] * 21, [0] * 21,
                                               0, 0, 90))
        if t >= 1.5:
            p = v.true_position_enu_m + np.array([0.3, -0.2, 0.0])   # a companion with an offset
            ls.client.send(mav.vision_position_estimate_encode(0, p[1], p[0], -p[2], 0, 0, 0))
    ls.run_until(8.0, each)
    assert len(ls.client.of_type("GPS_GLOBAL_ORIGIN")) == 1 and v.ekf_origin[:2] == origin_e7
    assert v.extnav_ignored == 1 and v.ekf_ready
    np.testing.assert_allclose((v.estimate_enu_m - v.true_position_enu_m)[:2], [0.3, -0.2], atol=0.05)
    local = ls.client.last("LOCAL_POSITION_NED")
    assert (local.x, local.y) == pytest.approx((v.estimate_enu_m[1], v.estimate_enu_m[0]), abs=1e-3)
