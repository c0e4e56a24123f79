"""What the vehicle is trying to do at this instant: the guidance behind each mode.

Every guidance turns the estimate into a `Demand` for the position controller and says what the
autopilot would report as its target (the POSITION_TARGET_* echo). Sub-mode names are
ArduPilot's ModeGuided::SubMode (TakeOff, WP, Pos, PosVelAccel, VelAccel, Accel), whose echoes
differ (GCS_Mavlink.cpp send_position_target_global_int / _local_ned): only WP and Pos have a
waypoint, so only they are echoed as POSITION_TARGET_GLOBAL_INT.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .control import WaypointTrack
from .params import VehicleParams

FloatArray = npt.NDArray[np.float64]


def _zeros() -> FloatArray:
    return np.zeros(3)


@dataclass
class Demand:
    p_target: FloatArray | None = None      # horizontal position target ([:2] used)
    z_target: float | None = None           # height target (ENU up)
    v_ff: FloatArray = field(default_factory=_zeros)
    a_ff: FloatArray = field(default_factory=_zeros)
    horizontal_control: bool = True          # False: level attitude, the wind carries it
    speed_h_limit_mps: float | None = None   # tighter limits than the vehicle's own (WPNav)
    climb_limit_mps: float | None = None
    descent_limit_mps: float | None = None
    climbing: bool = False                   # the land detector must not fire


@dataclass
class Context:
    now_s: float
    dt_s: float
    p_est: FloatArray
    v_est: FloatArray
    position_ok: bool
    home_up_m: float


@dataclass
class Echo:
    submode: str
    position_m: FloatArray | None = None     # sim ENU
    velocity_mps: FloatArray | None = None   # ENU
    accel_mps2: FloatArray | None = None     # ENU
    waypoint: bool = False                   # has a waypoint (POSITION_TARGET_GLOBAL_INT)


class Guidance:
    submode = "None"
    landing = False          # landed_state LANDING while this flies
    taking_off = False       # landed_state TAKEOFF while this flies
    look_ahead = False       # yaw faces the direction of travel (WP_YAW_BEHAVIOR default)

    def demand(self, ctx: Context) -> Demand:
        raise NotImplementedError

    def echo(self) -> Echo | None:
        return None

    @property
    def done(self) -> bool:
        return False


class Hold(Guidance):
    """Stay at a point (LOITER, BRAKE, PX4 Hold, ArduPilot GUIDED Pos after a takeoff)."""

    def __init__(self, target_m: FloatArray, submode: str = "Pos") -> None:
        self.target_m = np.array(target_m, dtype=float)
        self.submode = submode

    def demand(self, ctx: Context) -> Demand:
        return Demand(self.target_m, float(self.target_m[2]))

    def echo(self) -> Echo:
        return Echo(self.submode, self.target_m.copy(), waypoint=True)


class Waypoint(Guidance):
    """Fly a straight line to a position at WPNAV speed (position-only targets)."""

    look_ahead = True

    def __init__(self, start_m: FloatArray, dest_m: FloatArray, params: VehicleParams, *,
                 speed_h_mps: float, initial_speed_mps: float = 0.0, submode: str = "WP",
                 speed_up_mps: float | None = None, speed_dn_mps: float | None = None) -> None:
        self.track = WaypointTrack(start_m, dest_m, speed_h_mps=speed_h_mps,
                                   speed_up_mps=speed_up_mps or params.wpnav_speed_up_mps,
                                   speed_dn_mps=speed_dn_mps or params.wpnav_speed_dn_mps,
                                   accel_mps2=params.wpnav_accel_mps2, initial_speed_mps=initial_speed_mps)
        self.submode = submode
        self.speed_h_mps = speed_h_mps

    def demand(self, ctx: Context) -> Demand:
        ref, vel = self.track.advance(ctx.dt_s)
        return Demand(ref, float(ref[2]), vel, climbing=vel[2] > 0.05, speed_h_limit_mps=self.speed_h_mps,
                      climb_limit_mps=self.track.speed_up_mps, descent_limit_mps=self.track.speed_dn_mps)

    def echo(self) -> Echo:
        return Echo(self.submode, self.track.dest_m.copy(), waypoint=True)

    @property
    def done(self) -> bool:
        return self.track.remaining_m < 1e-6


class Takeoff(Waypoint):
    taking_off = True
    look_ahead = False

    def __init__(self, start_m: FloatArray, target_up_m: float, params: VehicleParams,
                 climb_mps: float) -> None:
        dest = np.array(start_m, dtype=float)
        dest[2] = target_up_m
        super().__init__(start_m, dest, params, speed_h_mps=params.wpnav_speed_mps, submode="TakeOff",
                         speed_up_mps=climb_mps)

    def demand(self, ctx: Context) -> Demand:
        d = super().demand(ctx)
        d.climbing = True
        return d

    def echo(self) -> Echo:
        return Echo("TakeOff", self.track.dest_m.copy(), waypoint=False)

    def complete(self, p_est: FloatArray) -> bool:
        # the reference reached the top and the vehicle is nearly there
        return self.done and abs(float(p_est[2] - self.track.dest_m[2])) < 0.5


class PosVel(Guidance):
    """Position + velocity (+ acceleration) target. ArduPilot advances the position target along
    the velocity between messages (integrate=True) and zeroes velocity and acceleration after
    GUID_TIMEOUT; PX4 flies the setpoint as given."""

    submode = "PosVelAccel"

    def __init__(self, p_m: FloatArray, v_mps: FloatArray, a_mps2: FloatArray, *, now_s: float,
                 timeout_s: float | None, integrate: bool) -> None:
        self.p = np.array(p_m, dtype=float)
        self.v = np.array(v_mps, dtype=float)
        self.a = np.array(a_mps2, dtype=float)
        self.updated_s = now_s
        self.timeout_s = timeout_s
        self.integrate = integrate
        self.timed_out = False

    def demand(self, ctx: Context) -> Demand:
        if self.timeout_s is not None and ctx.now_s - self.updated_s > self.timeout_s and not self.timed_out:
            self.timed_out = True
            self.v[:] = 0.0
            self.a[:] = 0.0
        if self.integrate:
            self.p = self.p + self.v * ctx.dt_s + 0.5 * self.a * ctx.dt_s * ctx.dt_s
            self.v = self.v + self.a * ctx.dt_s
        return Demand(self.p.copy(), float(self.p[2]), self.v.copy(), self.a.copy(),
                      climbing=self.v[2] > 0.05)

    def echo(self) -> Echo:
        return Echo(self.submode, self.p.copy(), self.v.copy(), self.a.copy())


class Velocity(Guidance):
    """Velocity (+ acceleration) target; zeroed after the timeout (ArduPilot GUID_TIMEOUT)."""

    submode = "VelAccel"
    look_ahead = True

    def __init__(self, v_mps: FloatArray, a_mps2: FloatArray, *, now_s: float,
                 timeout_s: float | None, accel_only: bool = False) -> None:
        self.v = np.array(v_mps, dtype=float)
        self.a = np.array(a_mps2, dtype=float)
        self.updated_s = now_s
        self.timeout_s = timeout_s
        self.timed_out = False
        if accel_only:
            self.submode = "Accel"

    def demand(self, ctx: Context) -> Demand:
        if self.timeout_s is not None and ctx.now_s - self.updated_s > self.timeout_s and not self.timed_out:
            self.timed_out = True
            self.v[:] = 0.0
            self.a[:] = 0.0
        self.v = self.v + self.a * ctx.dt_s
        return Demand(None, None, self.v.copy(), self.a.copy(), climbing=self.v[2] > 0.05)

    def echo(self) -> Echo:
        if self.submode == "Accel":
            return Echo(self.submode, accel_mps2=self.a.copy())
        return Echo(self.submode, velocity_mps=self.v.copy(), accel_mps2=self.a.copy())


class Land(Guidance):
    """Descend (fast above land_alt_low, slow below) holding the horizontal position when there is
    a position estimate, else holding zero estimated velocity."""

    landing = True

    def __init__(self, target_m: FloatArray, params: VehicleParams, *, fast_mps: float,
                 slow_mps: float) -> None:
        self.target_m = np.array(target_m, dtype=float)
        self.params = params
        self.fast_mps = fast_mps
        self.slow_mps = slow_mps

    def demand(self, ctx: Context) -> Demand:
        height = float(ctx.p_est[2]) - ctx.home_up_m
        speed = self.fast_mps if height > self.params.land_alt_low_m else self.slow_mps
        v = np.array([0.0, 0.0, -speed])
        return Demand(self.target_m if ctx.position_ok else None, None, v)

    def echo(self) -> Echo:
        return Echo("Land", self.target_m.copy())


class Drift(Guidance):
    """STABILIZE / ALT_HOLD with the sticks centred: level attitude (the wind carries it), and the
    height held (ALT_HOLD) or the climb rate held at zero (mid throttle)."""

    submode = "Drift"

    def __init__(self, hold_up_m: float | None) -> None:
        self.hold_up_m = hold_up_m

    def demand(self, ctx: Context) -> Demand:
        return Demand(None, self.hold_up_m, np.zeros(3), horizontal_control=False)


class ReturnToLaunch(Guidance):
    """RTL: climb to RTL_ALT (or stay higher), fly home at WPNAV speed, land there."""

    look_ahead = True

    def __init__(self, p_est: FloatArray, home_m: FloatArray, params: VehicleParams, *,
                 land_fast_mps: float, land_slow_mps: float) -> None:
        self.params = params
        self.home_m = np.array(home_m, dtype=float)
        self.cruise_up_m = max(float(p_est[2]), float(home_m[2]) + params.rtl_alt_m)
        top = np.array(p_est, dtype=float)
        top[2] = self.cruise_up_m
        self.phase = "climb"
        self.leg: Guidance = Waypoint(p_est, top, params, speed_h_mps=params.wpnav_speed_mps)
        self.land_fast_mps = land_fast_mps
        self.land_slow_mps = land_slow_mps
        self.submode = "RTL"

    @property
    def landing(self) -> bool:  # type: ignore[override]
        return self.phase == "land"

    def demand(self, ctx: Context) -> Demand:
        if self.phase == "climb" and self.leg.done:
            above_home = self.home_m.copy()
            above_home[2] = self.cruise_up_m
            start = np.array(ctx.p_est, dtype=float)
            start[2] = self.cruise_up_m
            self.phase = "return"
            self.leg = Waypoint(start, above_home, self.params, speed_h_mps=self.params.wpnav_speed_mps)
        elif self.phase == "return" and self.leg.done:
            self.phase = "land"
            self.leg = Land(self.home_m, self.params, fast_mps=self.land_fast_mps,
                            slow_mps=self.land_slow_mps)
        return self.leg.demand(ctx)

    def echo(self) -> Echo | None:
        e = self.leg.echo()
        if e is not None and self.phase != "return":
            e.waypoint = False
        return e


def heading_towards(v_enu: FloatArray) -> float:
    """NED heading (radians, 0 north, clockwise) of a horizontal ENU velocity."""
    return math.atan2(float(v_enu[0]), float(v_enu[1]))
