"""Position targets out (SET_POSITION_TARGET_GLOBAL_INT) and their echoes back.

type_mask bits are IGNORE flags (MAVLink POSITION_TARGET_TYPEMASK): X 1, Y 2, Z 4, VX 8, VY 16,
VZ 32, AX 64, AY 128, AZ 256, FORCE_SET 512, YAW 1024, YAW_RATE 2048. ArduPilot documents
position+velocity 3520 (0x0DC0) and position only 3576 (0x0DF8)
(ArduPilot/ardupilot_wiki:dev/source/docs/copter-commands-in-guided-mode.rst); with a yaw target the
YAW bit (1024) is cleared. PX4 Offboard accepts the same position and position+velocity
combinations on SET_POSITION_TARGET_GLOBAL_INT (PX4/PX4-Autopilot:docs/en/flight_modes/offboard.md).

Acceptance is read from what the flight controller says its target is, never assumed:
- POSITION_TARGET_GLOBAL_INT: ArduPilot sends it while GUIDED has a position target, in
  MAV_FRAME_GLOBAL (altitude AMSL) with type_mask 0xFDF8 (reference 3.3 and the SITL observation);
  we convert AMSL to above-home with GLOBAL_POSITION_INT's alt - relative_alt.
- POSITION_TARGET_LOCAL_NED: in GUIDED's position+velocity sub-mode ArduPilot has no "waypoint",
  so only this local echo comes, north-east-down metres from the EKF origin (GPS_GLOBAL_ORIGIN).
  ArduPilot moves a position+velocity target forward with its velocity between our updates
  (AC_PosControl's input_pos_vel_accel), so a setpoint p, v sent at t predicts the echo at t' as
  p + v (t' - t).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

IGNORE_YAW = 1024
IGNORE_YAW_RATE = 2048
TYPE_MASK_POS_VEL = 3520  # position + velocity (feed-forward), accelerations/yaw/yaw-rate ignored
TYPE_MASK_POS = 3576  # position only: hold / go-to (no time synchronisation on ArduPilot)
IGNORE_POSITION = 0b111
FRAME_GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT  # 6

EARTH_RADIUS_M = 6_378_137.0  # WGS84 equatorial radius: local flat-earth offsets over < 10 km

# How close the echo must be: 0.5 m (lat/lon ints are ~1 cm; ArduPilot stores targets in cm), plus
# what timing uncertainty of one echo period moves a target flying at its setpoint velocity.
ECHO_TOLERANCE_M = 0.5
ECHO_TIMING_S = 0.2
HISTORY_S = 3.0  # setpoints kept for matching echoes that lag the stream
PREDICT_MAX_S = 1.5  # beyond this a position+velocity target is not extrapolated further


def type_mask_for(has_velocity: bool, has_yaw: bool) -> int:
    mask = TYPE_MASK_POS_VEL if has_velocity else TYPE_MASK_POS
    return mask & ~IGNORE_YAW if has_yaw else mask


def offset_ne_m(lat0_e7: int, lon0_e7: int, lat_e7: float, lon_e7: float) -> tuple[float, float]:
    """North and east metres from (lat0, lon0) to (lat, lon), local flat earth."""
    lat0_rad = math.radians(lat0_e7 * 1e-7)
    north = math.radians((lat_e7 - lat0_e7) * 1e-7) * EARTH_RADIUS_M
    east = math.radians((lon_e7 - lon0_e7) * 1e-7) * EARTH_RADIUS_M * math.cos(lat0_rad)
    return north, east


@dataclass(frozen=True)
class SetpointRecord:
    t_s: float
    lat_e7: int
    lon_e7: int
    alt_rel_m: float
    vel_ned_mps: tuple[float, float, float] | None
    type_mask: int

    def predicted(self, at_s: float) -> tuple[float, float, float]:
        """(north m, east m, alt_rel m) of this target at `at_s`, relative to its own lat/lon."""
        if self.vel_ned_mps is None:
            return 0.0, 0.0, self.alt_rel_m
        dt = min(max(at_s - self.t_s, 0.0), PREDICT_MAX_S)
        vn, ve, vd = self.vel_ned_mps
        return vn * dt, ve * dt, self.alt_rel_m - vd * dt

    def speed_mps(self) -> float:
        return 0.0 if self.vel_ned_mps is None else math.hypot(*self.vel_ned_mps)


@dataclass(frozen=True)
class EchoCheck:
    """One echo compared with our recent setpoints. matched None: it could not be compared."""

    t_s: float
    message: str
    matched: bool | None
    horizontal_error_m: float | None
    vertical_error_m: float | None
    reason: str


@dataclass(frozen=True)
class SetpointStatus:
    accepted: bool
    reason: str
    echo_age_s: float | None = None
    horizontal_error_m: float | None = None
    vertical_error_m: float | None = None


class SetpointHistory:
    def __init__(self) -> None:
        self.records: deque[SetpointRecord] = deque()
        self.first_s: float | None = None
        self.stream_start_s: float | None = None  # start of the current gap-free run of setpoints

    def add(self, record: SetpointRecord, max_gap_s: float) -> None:
        last = self.records[-1] if self.records else None
        if last is None or record.t_s - last.t_s > max_gap_s:
            self.stream_start_s = record.t_s
        if self.first_s is None:
            self.first_s = record.t_s
        self.records.append(record)
        while self.records and record.t_s - self.records[0].t_s > HISTORY_S:
            self.records.popleft()

    @property
    def last(self) -> SetpointRecord | None:
        return self.records[-1] if self.records else None

    def stream_duration_s(self, now_s: float, max_gap_s: float) -> float:
        """How long setpoints have come without a gap longer than max_gap_s, up to now."""
        last = self.last
        if last is None or self.stream_start_s is None or now_s - last.t_s > max_gap_s:
            return 0.0
        return now_s - self.stream_start_s

    def check(
        self,
        t_s: float,
        message: str,
        echo_alt_rel_m: float | None,
        echo_ne_from: Any,
    ) -> EchoCheck:
        """Best match of an echo against the setpoints sent up to t_s.

        `echo_ne_from(record)` gives the echo's (north, east) metres from the record's lat/lon."""
        candidates = [r for r in self.records if r.t_s <= t_s]
        if not candidates:
            return EchoCheck(t_s, message, None, None, None, "no setpoint sent before this echo")
        best: tuple[float, float | None, SetpointRecord] | None = None
        for record in candidates:
            dn, de, alt_pred = record.predicted(t_s)
            en, ee = echo_ne_from(record)
            horizontal = math.hypot(en - dn, ee - de)
            vertical = None if echo_alt_rel_m is None else abs(echo_alt_rel_m - alt_pred)
            score = horizontal + (vertical or 0.0)
            if best is None or score < best[0] + (best[1] or 0.0):
                best = (horizontal, vertical, record)
        assert best is not None
        horizontal, vertical, record = best
        tolerance_m = ECHO_TOLERANCE_M + record.speed_mps() * ECHO_TIMING_S
        ok = horizontal <= tolerance_m and (vertical is None or vertical <= tolerance_m)
        if ok:
            note = "" if vertical is not None else " (altitude not compared: home altitude unknown)"
            reason = f"{message} matches our setpoint within {horizontal:.2f} m{note}"
        else:
            vert = "" if vertical is None else f", {vertical:.2f} m vertically"
            reason = (
                f"{message} is {horizontal:.2f} m horizontally{vert} from our setpoint "
                f"(tolerance {tolerance_m:.2f} m)"
            )
        return EchoCheck(t_s, message, ok, horizontal, vertical, reason)


def check_global_echo(
    history: SetpointHistory, t_s: float, msg: Any, home_alt_amsl_m: float | None
) -> EchoCheck:
    """Compare a POSITION_TARGET_GLOBAL_INT with our setpoints."""
    name = "POSITION_TARGET_GLOBAL_INT"
    if msg.type_mask & IGNORE_POSITION == IGNORE_POSITION:
        return EchoCheck(t_s, name, None, None, None, "the echo carries no position")
    frame = int(msg.coordinate_frame)
    if frame in (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT):
        alt_rel = None if home_alt_amsl_m is None else float(msg.alt) - home_alt_amsl_m
    elif frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
        alt_rel = float(msg.alt)
    else:  # terrain-relative or unknown: compare horizontally only
        alt_rel = None
    lat, lon = int(msg.lat_int), int(msg.lon_int)
    return history.check(t_s, name, alt_rel, lambda r: offset_ne_m(r.lat_e7, r.lon_e7, lat, lon))


def check_local_echo(
    history: SetpointHistory,
    t_s: float,
    msg: Any,
    origin: tuple[int, int, float] | None,
    home_alt_amsl_m: float | None,
) -> EchoCheck:
    """Compare a POSITION_TARGET_LOCAL_NED (metres from the EKF origin) with our setpoints."""
    name = "POSITION_TARGET_LOCAL_NED"
    if msg.type_mask & IGNORE_POSITION == IGNORE_POSITION:
        return EchoCheck(t_s, name, None, None, None, "the echo carries no position")
    if int(msg.coordinate_frame) != mavlink.MAV_FRAME_LOCAL_NED:
        return EchoCheck(t_s, name, None, None, None, f"echo in frame {msg.coordinate_frame}, not LOCAL_NED")
    if origin is None:
        return EchoCheck(
            t_s, name, None, None, None, "a local echo cannot be checked before GPS_GLOBAL_ORIGIN is known"
        )
    lat0, lon0, origin_alt_amsl_m = origin
    alt_rel = None if home_alt_amsl_m is None else origin_alt_amsl_m - float(msg.z) - home_alt_amsl_m

    def ne_from(record: SetpointRecord) -> tuple[float, float]:
        rn, re_ = offset_ne_m(lat0, lon0, record.lat_e7, record.lon_e7)
        return float(msg.x) - rn, float(msg.y) - re_

    return history.check(t_s, name, alt_rel, ne_from)


def quaternion_from_euler(
    roll_rad: float, pitch_rad: float, yaw_rad: float
) -> tuple[float, float, float, float]:
    """w, x, y, z of the body-FRD to NED rotation (aerospace Z-Y-X order)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def rotate_ned_to_body(q: Sequence[float], v_ned: Sequence[float]) -> tuple[float, float, float]:
    """Express an NED vector in the body frame of q (body -> NED): v_body = R(q)^T v_ned."""
    w, x, y, z = q
    r = (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )
    return tuple(sum(r[row][col] * v_ned[row] for row in range(3)) for col in range(3))  # type: ignore[return-value]
