"""The position and velocity controller a copter flies with, on its own estimate.

Shaped after ArduPilot's AC_PosControl, in the small: a square-root position controller (linear
near the target, constant deceleration far from it, so it never overshoots under its acceleration
limit) gives a velocity demand, plus the target's velocity as feed-forward; a PI velocity
controller gives the acceleration, limited horizontally and vertically. Gains are ArduPilot's
Copter defaults (PSC_POSXY_P 1.0, PSC_VELXY_P 2.0, PSC_VELXY_I 1.0, PSC_POSZ_P 1.0,
PSC_VELZ_P 5.0; AC_PosControl.cpp). Position-only targets go through `WaypointTrack`, the
straight-line, trapezoidal-speed path that ArduPilot's WPNav flies at WPNAV_SPEED; it is not time
synchronized, which is why a formation streams position + velocity instead.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from .params import VehicleParams

FloatArray = npt.NDArray[np.float64]

POS_XY_P = 1.0
VEL_XY_P = 2.0
VEL_XY_I = 1.0
VEL_XY_IMAX_MPS2 = 2.0
POS_Z_P = 1.0
VEL_Z_P = 5.0
VEL_Z_I = 1.0
VEL_Z_IMAX_MPS2 = 2.0
GRAVITY_MPS2 = 9.80665


def sqrt_controller(error: float, gain: float, accel_limit: float) -> float:
    """Velocity that closes `error` metres: gain * error near the target, and far from it the
    speed from which the vehicle can still stop at accel_limit (continuous at the joint)."""
    if accel_limit <= 0 or gain <= 0:
        return error * gain
    linear_m = accel_limit / (gain * gain)
    size = abs(error)
    if size <= linear_m:
        return error * gain
    return math.copysign(math.sqrt(2.0 * accel_limit * (size - linear_m / 2.0)), error)


def limit_horizontal(vec: FloatArray, limit: float) -> FloatArray:
    size = math.hypot(vec[0], vec[1])
    if size > limit > 0:
        vec = vec.copy()
        vec[:2] *= limit / size
    return vec


def stopping_point(p_est: FloatArray, v_est: FloatArray, params: VehicleParams) -> FloatArray:
    """Where the vehicle comes to rest braking at its acceleration limits from now."""
    out = p_est.copy()
    out[:2] += v_est[:2] * math.hypot(v_est[0], v_est[1]) / (2.0 * params.max_accel_mps2)
    out[2] += v_est[2] * abs(v_est[2]) / (2.0 * params.max_accel_z_mps2)
    return out


class WaypointTrack:
    """A straight line from start to destination flown at a trapezoidal speed profile."""

    def __init__(self, start_m: FloatArray, dest_m: FloatArray, *, speed_h_mps: float,
                 speed_up_mps: float, speed_dn_mps: float, accel_mps2: float,
                 initial_speed_mps: float = 0.0) -> None:
        self.dest_m = np.array(dest_m, dtype=float)
        self.ref_m = np.array(start_m, dtype=float)
        delta = self.dest_m - self.ref_m
        length = float(np.linalg.norm(delta))
        self.dir = delta / length if length > 1e-9 else np.zeros(3)
        self.speed_up_mps = speed_up_mps
        self.speed_dn_mps = speed_dn_mps
        self.accel_mps2 = accel_mps2
        self.set_speed(speed_h_mps)
        self.speed_mps = min(max(initial_speed_mps, 0.0), self.speed_limit_mps)

    def set_speed(self, speed_h_mps: float) -> None:
        """The fastest speed along the line that keeps each component within its own limit."""
        limits = [speed_h_mps / max(math.hypot(self.dir[0], self.dir[1]), 1e-9)]
        if self.dir[2] > 1e-9:
            limits.append(self.speed_up_mps / self.dir[2])
        elif self.dir[2] < -1e-9:
            limits.append(self.speed_dn_mps / -self.dir[2])
        self.speed_limit_mps = min(limits)

    @property
    def remaining_m(self) -> float:
        return float(np.linalg.norm(self.dest_m - self.ref_m))

    def advance(self, dt_s: float) -> tuple[FloatArray, FloatArray]:
        """Move the reference point on by dt; returns (reference position, reference velocity)."""
        remaining = self.remaining_m
        stop_speed = math.sqrt(2.0 * self.accel_mps2 * remaining)
        self.speed_mps = min(self.speed_mps + self.accel_mps2 * dt_s, self.speed_limit_mps, stop_speed)
        step = min(self.speed_mps * dt_s, remaining)
        self.ref_m = self.ref_m + self.dir * step
        if self.remaining_m < 1e-6:
            self.ref_m = self.dest_m.copy()
            self.speed_mps = 0.0
        return self.ref_m, self.dir * self.speed_mps


class PositionController:
    """Position + velocity demand -> acceleration demand (ENU, metres and seconds)."""

    def __init__(self, params: VehicleParams) -> None:
        self.params = params
        self._i_xy = np.zeros(2)
        self._i_z = 0.0
        self._v_target: FloatArray | None = None

    def reset(self) -> None:
        self._i_xy[:] = 0.0
        self._i_z = 0.0
        self._v_target = None

    def velocity_demand(self, p_target: FloatArray | None, z_target: float | None, v_ff: FloatArray,
                        p_est: FloatArray, speed_h_limit_mps: float | None = None,
                        climb_limit_mps: float | None = None,
                        descent_limit_mps: float | None = None) -> FloatArray:
        """Desired velocity: feed-forward plus the square-root correction towards the target,
        within the speed and climb limits. p_target None: no horizontal position control."""
        prm = self.params
        v = np.array(v_ff, dtype=float)
        if p_target is not None:
            err = p_target[:2] - p_est[:2]
            dist = math.hypot(err[0], err[1])
            if dist > 1e-9:
                v[:2] += err / dist * sqrt_controller(dist, POS_XY_P, prm.max_accel_mps2)
        if z_target is not None:
            v[2] += sqrt_controller(z_target - p_est[2], POS_Z_P, prm.max_accel_z_mps2)
        limit = prm.max_speed_mps if speed_h_limit_mps is None else min(speed_h_limit_mps, prm.max_speed_mps)
        v = limit_horizontal(v, limit)
        up = prm.max_climb_mps if climb_limit_mps is None else min(climb_limit_mps, prm.max_climb_mps)
        down = prm.max_descent_mps if descent_limit_mps is None else \
            min(descent_limit_mps, prm.max_descent_mps)
        v[2] = min(max(v[2], -down), up)
        return v

    def accel_demand(self, v_des: FloatArray, v_est: FloatArray, a_ff: FloatArray, dt_s: float,
                     horizontal: bool = True) -> FloatArray:
        """The velocity demand is first shaped to the acceleration limits (as AC_PosControl's
        input shaping does), its rate of change becoming feed-forward; the PI loop then only
        corrects what the shaped target and the vehicle disagree on."""
        prm = self.params
        if self._v_target is None:
            self._v_target = np.array(v_est, dtype=float)
        target = self._v_target
        if not horizontal:
            target[:2] = v_est[:2]
        step = v_des - target
        step = limit_horizontal(step, prm.max_accel_mps2 * dt_s)
        step[2] = min(max(step[2], -prm.max_accel_z_mps2 * dt_s), prm.max_accel_z_mps2 * dt_s)
        target += step
        shaping = step / dt_s
        err = target - v_est
        a = np.zeros(3)
        if horizontal:
            self._i_xy = np.clip(self._i_xy + VEL_XY_I * err[:2] * dt_s, -VEL_XY_IMAX_MPS2, VEL_XY_IMAX_MPS2)
            a[:2] = shaping[:2] + VEL_XY_P * err[:2] + self._i_xy + a_ff[:2]
            a = limit_horizontal(a, prm.max_accel_mps2)
        self._i_z = min(max(self._i_z + VEL_Z_I * err[2] * dt_s, -VEL_Z_IMAX_MPS2), VEL_Z_IMAX_MPS2)
        a[2] = min(max(shaping[2] + VEL_Z_P * err[2] + self._i_z + a_ff[2], -prm.max_accel_z_mps2),
                   prm.max_accel_z_mps2)
        return a
