"""What the flight controller tells us, decoded from its MAVLink messages into one `Telemetry`.

Every field we read is checked (finite floats, integers in range, "unknown" sentinels such as
UINT16_MAX); a message with a value we cannot use is refused as a whole (`TelemetryRejectedError`) so a
malformed message never half-updates the state.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uwbswarm.geodesy import GeodeticOrigin, wgs84_to_enu

from .mavlink_modes import SAFETY_ARMED, Autopilot, decode_mode

# EKF readiness for flying on a position (GPS or external navigation): the estimator must have an
# attitude, a horizontal velocity, an absolute horizontal position and a vertical position, and
# must not be in constant-position mode (what ArduPilot's EKF3 does while it has no position
# source) nor uninitialised nor glitching. The observed ArduPilot SITL accepted NAV_TAKEOFF from
# flags 0x33f on (reference "Observed on ArduPilot Copter SITL"), which meets this rule; before the
# EKF used GPS it answered MAV_RESULT_FAILED.
# EKF_STATUS_REPORT (ArduPilot) uses EKF_STATUS_FLAGS; ESTIMATOR_STATUS (PX4) uses
# ESTIMATOR_STATUS_FLAGS: the low ten bits mean the same, the bits above differ.
EKF_REQUIRED_FLAGS: dict[int, str] = {
    mavlink.EKF_ATTITUDE: "attitude",
    mavlink.EKF_VELOCITY_HORIZ: "horizontal velocity",
    mavlink.EKF_POS_HORIZ_ABS: "absolute horizontal position",
    mavlink.EKF_POS_VERT_ABS: "vertical position",
}
EKF_FORBIDDEN_FLAGS: dict[int, str] = {
    mavlink.EKF_CONST_POS_MODE: "constant-position mode (no position source)",
    mavlink.EKF_UNINITIALIZED: "not initialised",
    mavlink.EKF_GPS_GLITCHING: "GPS glitching",
}
ESTIMATOR_FORBIDDEN_FLAGS: dict[int, str] = {
    mavlink.ESTIMATOR_CONST_POS_MODE: "constant-position mode (no position source)",
    mavlink.ESTIMATOR_GPS_GLITCH: "GPS glitching",
    mavlink.ESTIMATOR_ACCEL_ERROR: "accelerometer error",
}
EKF_REPORT_TIMEOUT_S = 3.0  # an EKF report older than this says nothing about now

LANDED_STATES = {
    number: entry.name.removeprefix("MAV_LANDED_STATE_")
    for number, entry in mavlink.enums["MAV_LANDED_STATE"].items()
    if not entry.name.endswith("_ENUM_END")
}
SYSTEM_STATES = {
    number: entry.name.removeprefix("MAV_STATE_")
    for number, entry in mavlink.enums["MAV_STATE"].items()
    if not entry.name.endswith("_ENUM_END")
}
SENSOR_NAMES = {
    number: entry.name.removeprefix("MAV_SYS_STATUS_SENSOR_").removeprefix("MAV_SYS_STATUS_").lower()
    for number, entry in mavlink.enums["MAV_SYS_STATUS_SENSOR"].items()
    if not entry.name.endswith("_ENUM_END")
}
_UINT16_UNKNOWN = 65535


class TelemetryRejectedError(ValueError):
    """A message whose fields we cannot use (NaN, out of range)."""


@dataclass
class Telemetry:
    """The flight controller's state as last reported. Times are the daemon's clock (now_s).

    lat_e7/lon_e7 are None until the FC reports a position (ArduPilot sends 0,0 before its EKF has
    one). Altitudes: alt_amsl_m above mean sea level, alt_rel_m above home; home_alt_amsl_m is
    GLOBAL_POSITION_INT's alt - relative_alt."""

    heard_s: float | None = None  # last HEARTBEAT from the flight controller
    autopilot: str = "unknown"  # what its HEARTBEAT says it is
    mode: str = "UNKNOWN"
    custom_mode: int | None = None
    armed: bool = False
    system_status: str = "UNKNOWN"
    failsafe: bool = False  # system_status CRITICAL or EMERGENCY (the FC is in a failsafe)
    landed_state: str = "UNDEFINED"
    ekf_flags: int | None = None
    ekf_flags_s: float | None = None
    ekf_ready: bool = False
    ekf_not_ready_reason: str = "no EKF report received yet"
    ekf_origin: tuple[int, int, float] | None = None  # lat_e7, lon_e7, alt_amsl_m from GPS_GLOBAL_ORIGIN
    position_s: float | None = None
    lat_e7: int | None = None
    lon_e7: int | None = None
    alt_amsl_m: float | None = None
    alt_rel_m: float | None = None
    home_alt_amsl_m: float | None = None
    vel_ned_mps: tuple[float, float, float] | None = None
    heading_deg: float | None = None
    attitude_s: float | None = None
    roll_rad: float | None = None
    pitch_rad: float | None = None
    yaw_rad: float | None = None
    gps_fix: int = 0  # GPS_FIX_TYPE: 0-1 none, 2 2D, 3 3D, 4 DGPS, 5 RTK float, 6 RTK fixed
    satellites: int | None = None
    gps_hacc_m: float | None = None
    battery_pct: int | None = None
    battery_v: float | None = None
    sensors_unhealthy: tuple[str, ...] = ()
    statustext: str | None = None  # last STATUSTEXT
    statustext_s: float | None = None

    def has_position(self) -> bool:
        return self.lat_e7 is not None and self.lon_e7 is not None and self.alt_amsl_m is not None

    def position_enu_m(self, origin: GeodeticOrigin) -> np.ndarray | None:
        """The FC's position in the ENU frame of `origin` (whose height is taken as AMSL, as the
        daemon's datum is), or None before the FC has a position."""
        if not self.has_position():
            return None
        assert self.lat_e7 is not None and self.lon_e7 is not None and self.alt_amsl_m is not None
        lla = [self.lat_e7 * 1e-7, self.lon_e7 * 1e-7, self.alt_amsl_m]
        return wgs84_to_enu(lla, origin)[0]

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values (for the /fc/telemetry log channel)."""
        out = asdict(self)
        out["sensors_unhealthy"] = list(self.sensors_unhealthy)
        for key in ("vel_ned_mps", "ekf_origin"):
            if out[key] is not None:
                out[key] = list(out[key])
        return out


def _finite(*values: float) -> None:
    for value in values:
        if not math.isfinite(value):
            raise TelemetryRejectedError("a field is not a finite number")


def ekf_readiness(flags: int, from_estimator_status: bool) -> tuple[bool, str]:
    """(ready, reason in words) for one EKF flags word."""
    missing = [name for bit, name in EKF_REQUIRED_FLAGS.items() if not flags & bit]
    forbidden = ESTIMATOR_FORBIDDEN_FLAGS if from_estimator_status else EKF_FORBIDDEN_FLAGS
    bad = [name for bit, name in forbidden.items() if flags & bit]
    if not missing and not bad:
        return True, f"EKF ready (flags 0x{flags:x})"
    words = []
    if missing:
        words.append("no " + ", no ".join(missing))
    if bad:
        words.append(", ".join(bad))
    return False, f"EKF not ready: {'; '.join(words)} (flags 0x{flags:x})"


def apply_message(tel: Telemetry, msg: Any, now_s: float, autopilot: Autopilot) -> str | None:
    """Update `tel` from one message of the flight controller; returns the message type when it
    was one we use. Raises TelemetryRejectedError (nothing changed) for values we cannot use."""
    kind = msg.get_type()
    if kind == "HEARTBEAT":
        tel.heard_s = now_s
        tel.custom_mode = int(msg.custom_mode)
        tel.mode = decode_mode(autopilot, int(msg.base_mode), int(msg.custom_mode))
        tel.armed = bool(msg.base_mode & SAFETY_ARMED)
        tel.system_status = SYSTEM_STATES.get(int(msg.system_status), f"STATE_{msg.system_status}")
        tel.failsafe = msg.system_status in (mavlink.MAV_STATE_CRITICAL, mavlink.MAV_STATE_EMERGENCY)
    elif kind == "GLOBAL_POSITION_INT":
        lat, lon = int(msg.lat), int(msg.lon)
        if not (-900_000_000 <= lat <= 900_000_000 and -1_800_000_000 <= lon <= 1_800_000_000):
            raise TelemetryRejectedError(f"GLOBAL_POSITION_INT lat/lon {lat}, {lon} out of range")
        tel.position_s = now_s
        tel.vel_ned_mps = (msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0)
        tel.heading_deg = None if msg.hdg == _UINT16_UNKNOWN else msg.hdg / 100.0
        if lat == 0 and lon == 0:
            # ArduPilot streams 0,0 until its EKF has a position (observed on SITL): no position yet.
            tel.lat_e7 = tel.lon_e7 = None
            tel.alt_amsl_m = tel.alt_rel_m = None
        else:
            tel.lat_e7, tel.lon_e7 = lat, lon
            tel.alt_amsl_m = msg.alt / 1000.0
            tel.alt_rel_m = msg.relative_alt / 1000.0
            tel.home_alt_amsl_m = (msg.alt - msg.relative_alt) / 1000.0
    elif kind == "ATTITUDE":
        _finite(msg.roll, msg.pitch, msg.yaw)
        tel.attitude_s = now_s
        tel.roll_rad, tel.pitch_rad, tel.yaw_rad = float(msg.roll), float(msg.pitch), float(msg.yaw)
    elif kind == "GPS_RAW_INT":
        tel.gps_fix = int(msg.fix_type)
        tel.satellites = None if msg.satellites_visible == 255 else int(msg.satellites_visible)
        h_acc_mm = getattr(msg, "h_acc", 0)
        tel.gps_hacc_m = h_acc_mm / 1000.0 if h_acc_mm else None
    elif kind == "SYS_STATUS":
        if msg.battery_remaining >= 0:
            tel.battery_pct = int(msg.battery_remaining)
        if msg.voltage_battery != _UINT16_UNKNOWN:
            tel.battery_v = msg.voltage_battery / 1000.0
        watched = msg.onboard_control_sensors_present & msg.onboard_control_sensors_enabled
        unhealthy = watched & ~msg.onboard_control_sensors_health
        tel.sensors_unhealthy = tuple(name for bit, name in SENSOR_NAMES.items() if unhealthy & bit)
    elif kind == "BATTERY_STATUS":
        if msg.id == 0 and msg.battery_remaining >= 0:
            tel.battery_pct = int(msg.battery_remaining)
    elif kind == "EXTENDED_SYS_STATE":
        tel.landed_state = LANDED_STATES.get(int(msg.landed_state), f"STATE_{msg.landed_state}")
    elif kind in ("EKF_STATUS_REPORT", "ESTIMATOR_STATUS"):
        tel.ekf_flags = int(msg.flags)
        tel.ekf_flags_s = now_s
    elif kind == "GPS_GLOBAL_ORIGIN":
        lat, lon = int(msg.latitude), int(msg.longitude)
        if not (-900_000_000 <= lat <= 900_000_000 and -1_800_000_000 <= lon <= 1_800_000_000):
            raise TelemetryRejectedError(f"GPS_GLOBAL_ORIGIN lat/lon {lat}, {lon} out of range")
        tel.ekf_origin = (lat, lon, msg.altitude / 1000.0)
    elif kind == "STATUSTEXT":
        text = msg.text
        if isinstance(text, bytes | bytearray):
            text = bytes(text).decode("utf-8", errors="replace")
        tel.statustext = str(text).rstrip("\x00")
        tel.statustext_s = now_s
    else:
        return None
    return kind


def refresh_ekf_ready(tel: Telemetry, now_s: float, estimator_status: bool) -> None:
    """Recompute ekf_ready from the last EKF flags, their age, and whether a position is known."""
    if tel.ekf_flags is None or tel.ekf_flags_s is None:
        tel.ekf_ready = False
        tel.ekf_not_ready_reason = "no EKF report received yet"
        return
    age_s = now_s - tel.ekf_flags_s
    if age_s > EKF_REPORT_TIMEOUT_S:
        tel.ekf_ready = False
        tel.ekf_not_ready_reason = f"no EKF report for {age_s:.1f} s"
        return
    ready, reason = ekf_readiness(tel.ekf_flags, estimator_status)
    if ready and not tel.has_position():
        ready, reason = False, f"{reason}, but the FC reports no position yet (lat/lon 0,0)"
    tel.ekf_ready = ready
    tel.ekf_not_ready_reason = "" if ready else reason
