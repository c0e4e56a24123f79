"""Decoding SET_POSITION_TARGET_GLOBAL_INT / _LOCAL_NED into the vehicle's own frame.

type_mask bits are ignore flags (reference 3.1): X 1, Y 2, Z 4, VX 8, VY 16, VZ 32, AX 64, AY 128,
AZ 256, FORCE_SET 512, YAW 1024, YAW_RATE 2048. As in ArduPilot's handler (GCS_Mavlink.cpp), a
group (position, velocity, acceleration) counts as ignored only when all three of its bits are
set; partly set means the whole group is used ("all 3 axis must be provided").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .geo import ned_to_enu

if TYPE_CHECKING:
    from .copter import SimulatedCopter

FloatArray = npt.NDArray[np.float64]

POS_IGNORE = 0b111
VEL_IGNORE = 0b111 << 3
ACC_IGNORE = 0b111 << 6
FORCE_SET = 1 << 9
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE = 1 << 11
MAX_VELOCITY_MPS = 1000.0   # ArduPilot rejects larger velocities as invalid

AMSL_FRAMES = (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT)
RELATIVE_FRAMES = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
TERRAIN_FRAMES = (mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)


@dataclass
class Setpoint:
    type_mask: int
    p: FloatArray | None = None          # sim ENU metres
    v: FloatArray | None = None          # ENU m/s
    a: FloatArray | None = None          # ENU m/s^2
    yaw_rad: float | None = None         # NED heading
    yaw_rate_radps: float | None = None
    terrain: bool = False
    error: str | None = None             # why it is invalid (None: valid)

    @property
    def kind(self) -> str:
        """'posvel', 'pos', 'vel', 'accel' or 'none' (nothing usable)."""
        if self.p is not None and self.v is not None:
            return "posvel"
        if self.p is not None and self.a is None:
            return "pos"
        if self.p is None and self.v is not None:
            return "vel"
        if self.p is None and self.a is not None:
            return "accel"
        return "none"


def _finite(*values: float) -> bool:
    return all(math.isfinite(x) for x in values)


def decode(core: SimulatedCopter, msg: Any, is_global: bool, *, global_frames: tuple[int, ...],
           local_frames: tuple[int, ...]) -> Setpoint:
    mask = int(msg.type_mask)
    sp = Setpoint(mask)
    pos_used = mask & POS_IGNORE != POS_IGNORE
    vel_used = mask & VEL_IGNORE != VEL_IGNORE
    acc_used = mask & ACC_IGNORE != ACC_IGNORE
    frame = int(msg.coordinate_frame)
    if mask & FORCE_SET and acc_used:
        sp.error = "force setpoints are not supported"
        return sp
    yaw_c, yaw_s = math.cos(core.yaw_rad), math.sin(core.yaw_rad)

    def rotate_body(x: float, y: float, z: float) -> FloatArray:
        return np.array([x * yaw_c - y * yaw_s, x * yaw_s + y * yaw_c, z])   # FRD -> NED

    body = frame in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED)
    if is_global:
        if frame not in global_frames:
            sp.error = f"unsupported frame {frame}"
            return sp
        if pos_used:
            lat, lon, alt = int(msg.lat_int), int(msg.lon_int), float(msg.alt)
            if abs(lat) > 900_000_000 or abs(lon) > 1_800_000_000 or not _finite(alt):
                sp.error = "bad latitude, longitude or altitude"
                return sp
            if frame in AMSL_FRAMES:
                amsl = alt
            elif frame in RELATIVE_FRAMES:
                amsl = core.home_amsl_m() + alt
            else:
                amsl = core.ground_amsl_m() + alt   # flat ground under the whole field
                sp.terrain = True
            sp.p = core.global_to_enu(lat, lon, amsl)
    else:
        if frame not in local_frames:
            sp.error = f"unsupported frame {frame}"
            return sp
        if pos_used:
            x, y, z = float(msg.x), float(msg.y), float(msg.z)
            if not _finite(x, y, z):
                sp.error = "position is not a number"
                return sp
            if frame == mavlink.MAV_FRAME_LOCAL_NED:
                p = core.origin_ned_to_enu([x, y, z])
                if p is None:
                    sp.error = "no EKF origin for a LOCAL_NED target"
                    return sp
                sp.p = p
            else:   # offsets from the current position, NED or body axes
                ned = rotate_body(x, y, z) if body else np.array([x, y, z])
                sp.p = core.estimate_enu_m + core.origin_ned_vec_to_enu(ned)
    if vel_used:
        vx, vy, vz = float(msg.vx), float(msg.vy), float(msg.vz)
        if not _finite(vx, vy, vz) or max(abs(vx), abs(vy), abs(vz)) > MAX_VELOCITY_MPS:
            sp.error = "bad velocity"
            return sp
        ned = rotate_body(vx, vy, vz) if body and not is_global else np.array([vx, vy, vz])
        sp.v = core.origin_ned_vec_to_enu(ned) if not is_global else ned_to_enu(ned)
    if acc_used:
        ax, ay, az = float(msg.afx), float(msg.afy), float(msg.afz)
        if not _finite(ax, ay, az):
            sp.error = "bad acceleration"
            return sp
        ned = rotate_body(ax, ay, az) if body and not is_global else np.array([ax, ay, az])
        sp.a = core.origin_ned_vec_to_enu(ned) if not is_global else ned_to_enu(ned)
    if not mask & YAW_IGNORE and _finite(float(msg.yaw)):
        sp.yaw_rad = float(msg.yaw)
    if not mask & YAW_RATE_IGNORE and _finite(float(msg.yaw_rate)):
        sp.yaw_rate_radps = float(msg.yaw_rate)
    if sp.kind == "none":
        sp.error = "unsupported type_mask combination"
    return sp
