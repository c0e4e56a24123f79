"""ArduPilot Copter, as far as a companion computer can tell.

Sources: reference section 3.3 (ArduCopter GCS_Mavlink.cpp, mode.cpp, mode_guided.cpp), the
behaviour observed on SITL (same reference, last section), and ArduCopter's sources where named.
- Modes by SET_MODE (acknowledged as COMMAND_ACK for message id 11, as ArduPilot does) or
  MAV_CMD_DO_SET_MODE; while disarmed every mode is accepted (Copter::set_mode ignores the
  checks then); armed, GUIDED/LOITER/POSHOLD/BRAKE/RTL need a position estimate.
- The RC mode channel: once RC input appears (rc_input_s) the mode switch position (STABILIZE)
  is applied, reverting a GUIDED set right after boot, as observed on SITL.
- SET_POSITION_TARGET_* only in GUIDED, dropped silently otherwise; an invalid one makes GUIDED
  stop (ModeGuided::init: velocity control with zero velocity, so no waypoint is echoed).
- NAV_TAKEOFF rules of reference 3.3, then GUIDED holds at the takeoff point (sub-mode Pos).
- LAND disarms on touchdown; on the ground otherwise it disarms after DISARM_DELAY.
- EKF failsafe: a position-needing mode in the air without a position for ekf_failsafe_s -> LAND.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from . import setpoints
from .guidance import Drift, Hold, Land, PosVel, ReturnToLaunch, Takeoff, Velocity, Waypoint
from .modes import COPTER_MODE_NUMBERS, COPTER_MODES

if TYPE_CHECKING:
    from .copter import SimulatedCopter

R = mavlink
SUPPORTED_MODES = ("STABILIZE", "ALT_HOLD", "GUIDED", "LOITER", "RTL", "LAND", "POSHOLD", "BRAKE")
NEEDS_POSITION = ("GUIDED", "LOITER", "RTL", "POSHOLD", "BRAKE")
ARMABLE = ("STABILIZE", "ALT_HOLD", "GUIDED", "LOITER", "POSHOLD")
USER_TAKEOFF = ("GUIDED", "LOITER", "POSHOLD", "ALT_HOLD")   # Mode::has_user_takeoff
GUIDED_ENABLED_MODES = ("AUTO", "RTL", "LOITER", "AVOID_ADSB", "FOLLOW", "GUIDED", "CIRCLE", "POSHOLD",
                        "BRAKE", "SMART_RTL")   # GCS_MAVLINK_Copter::base_mode
FORCE_ARM_MAGIC = 21196
LOCAL_ECHO_MASKS = {"TakeOff": 3576, "WP": 3576, "Pos": 3576, "PosVelAccel": 3072, "VelAccel": 3079,
                    "Accel": 3135}   # send_position_target_local_ned, per guided sub-mode
GLOBAL_ECHO_MASK = 0xFDF8            # position-only ignore bits | 0xF000, observed on SITL
SEVERITY_CRITICAL = int(R.MAV_SEVERITY_CRITICAL)
SEVERITY_INFO = int(R.MAV_SEVERITY_INFO)
MAV_RESULT_ACCEPTED = int(R.MAV_RESULT_ACCEPTED)
MAV_RESULT_FAILED = int(R.MAV_RESULT_FAILED)
MAV_RESULT_DENIED = int(R.MAV_RESULT_DENIED)
MAV_RESULT_UNSUPPORTED = int(R.MAV_RESULT_UNSUPPORTED)


class ArduPilotBehaviour:
    autopilot = int(R.MAV_AUTOPILOT_ARDUPILOTMEGA)
    unsupported_streams: tuple[int, ...] = (R.MAVLINK_MSG_ID_ESTIMATOR_STATUS,)  # PX4's, not ArduPilot's
    sends_unknown_global_position = True
    flight_sw_version = 0x04070000   # 4.7.0 (the SITL version observed)

    def __init__(self, core: SimulatedCopter) -> None:
        self.core = core
        self.mode = "STABILIZE"
        self._rc_applied = False
        self._position_lost_s: float | None = None
        self.failsafe = False
        self.wp_speed_mps = core.params.wpnav_speed_mps

    @property
    def custom_mode(self) -> int:
        return COPTER_MODE_NUMBERS[self.mode]

    def disarm_delay_s(self) -> float:
        return self.core.params.disarm_delay_s

    # ------------------------------------------------------------------ per step
    def tick(self, t_s: float, dt_s: float) -> None:
        core, prm = self.core, self.core.params
        if prm.rc_mode_revert and not self._rc_applied and t_s - core.boot_s >= prm.rc_input_s:
            self._rc_applied = True
            if self.mode != "STABILIZE":
                self._enter("STABILIZE")
        g = core.guidance
        if isinstance(g, Takeoff) and g.complete(core.estimate_enu_m):
            # takeoff done: hold there (GUIDED sub-mode Pos; LOITER etc. loiter there)
            core.guidance = Hold(g.track.dest_m, "Pos" if self.mode == "GUIDED" else "Loiter")
        airborne = core.armed and not core.land_complete
        if airborne and self.mode in NEEDS_POSITION and not core._position_ok_at(t_s):
            if self._position_lost_s is None:
                self._position_lost_s = t_s
            elif t_s - self._position_lost_s >= prm.ekf_failsafe_s:
                self._position_lost_s = None
                self.failsafe = True
                self._enter("LAND")
                core.statustext(SEVERITY_CRITICAL, "EKF Failsafe: changed to LAND mode")
        else:
            self._position_lost_s = None

    def after_messages(self) -> None:
        return None

    def on_landed(self) -> None:
        if self.mode in ("LAND", "RTL"):
            self.core.disarm()   # ModeLand disarms once landed
        self.failsafe = False

    def on_auto_disarm(self) -> None:
        return None

    # ------------------------------------------------------------------ modes
    def _enter(self, name: str) -> None:
        core, prm = self.core, self.core.params
        p = core.estimate_enu_m
        self.mode = name
        core.yaw_target_rad = None
        core.yaw_rate_target_radps = None
        if name == "STABILIZE":
            core.guidance = Drift(None)
        elif name == "ALT_HOLD":
            core.guidance = Drift(float(p[2]))
        elif name == "GUIDED":
            core.guidance = Velocity(np.zeros(3), np.zeros(3), now_s=core.now_s, timeout_s=None)
        elif name in ("LOITER", "POSHOLD"):
            core.guidance = Hold(core.stopping_point(), "Loiter")
        elif name == "BRAKE":
            core.guidance = Hold(core.stopping_point(), "Brake")
        elif name == "LAND":
            core.guidance = Land(core.stopping_point(), prm, fast_mps=prm.wpnav_speed_dn_mps,
                                 slow_mps=prm.land_speed_mps)
        elif name == "RTL":
            core.guidance = ReturnToLaunch(p, core.home_enu_m, prm, land_fast_mps=prm.wpnav_speed_dn_mps,
                                           land_slow_mps=prm.land_speed_mps)

    def set_mode(self, number: int) -> int:
        core = self.core
        name = COPTER_MODES.get(number)
        if name is None:
            core.statustext(SEVERITY_CRITICAL, f"Mode change to {number} failed: unknown mode")
            return MAV_RESULT_FAILED
        if name not in SUPPORTED_MODES:
            core.statustext(SEVERITY_CRITICAL, f"Mode change to {name} failed: not simulated")
            return MAV_RESULT_FAILED
        if name == self.mode:
            return MAV_RESULT_ACCEPTED
        if core.armed and name in NEEDS_POSITION and not core.position_ok:
            core.statustext(SEVERITY_CRITICAL, f"Mode change to {name} failed: requires position")
            return MAV_RESULT_FAILED
        self._enter(name)
        return MAV_RESULT_ACCEPTED

    def handle_set_mode(self, msg: Any) -> None:
        if int(msg.base_mode) & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result = self.set_mode(int(msg.custom_mode))
        else:
            result = MAV_RESULT_UNSUPPORTED
        self.core.ack(R.MAVLINK_MSG_ID_SET_MODE, result, msg)

    # ------------------------------------------------------------------ commands
    def prearm_failure(self) -> str | None:
        """Why arming would fail now (the STATUSTEXT), or None."""
        core = self.core
        if not core.ekf_initialised:
            return "PreArm: AHRS not healthy"
        if self.mode not in ARMABLE:
            return "Arm: Mode not armable"
        if self.mode in NEEDS_POSITION and not core.position_ok:
            return "PreArm: Need Position Estimate"
        return None

    def handle_command(self, command: int, p: list[float], frame: int | None, msg: Any) -> int:
        core = self.core
        if command == R.MAV_CMD_COMPONENT_ARM_DISARM:
            forced = round(p[1]) == FORCE_ARM_MAGIC
            if p[0] == 1.0:
                if core.armed:
                    return MAV_RESULT_ACCEPTED
                reason = self.prearm_failure()
                if reason is not None and not (forced and reason.startswith("PreArm")):
                    core.statustext(SEVERITY_CRITICAL, reason)
                    return MAV_RESULT_FAILED
                core.arm()
                return MAV_RESULT_ACCEPTED
            if p[0] == 0.0:
                if not core.armed:
                    return MAV_RESULT_ACCEPTED
                if not core.land_complete and not forced:
                    return MAV_RESULT_FAILED   # Copter refuses to disarm in flight unless forced
                core.disarm()
                return MAV_RESULT_ACCEPTED
            return MAV_RESULT_DENIED
        if command == R.MAV_CMD_NAV_TAKEOFF:
            if frame is not None and frame != R.MAV_FRAME_GLOBAL_RELATIVE_ALT:
                return MAV_RESULT_DENIED
            return self._takeoff(float(p[6]), must_navigate=p[2] == 0.0)
        if command == R.MAV_CMD_NAV_LAND:
            return self.set_mode(COPTER_MODE_NUMBERS["LAND"])
        if command == R.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.set_mode(COPTER_MODE_NUMBERS["RTL"])
        if command == R.MAV_CMD_DO_SET_MODE:
            if int(p[0]) & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return self.set_mode(int(p[1]))
            return MAV_RESULT_UNSUPPORTED
        if command == R.MAV_CMD_DO_CHANGE_SPEED:
            speed = float(p[1])
            if speed > 0:
                self.wp_speed_mps = speed
                if isinstance(core.guidance, Waypoint):
                    core.guidance.track.set_speed(speed)
                    core.guidance.speed_h_mps = speed
            return MAV_RESULT_ACCEPTED
        if command == R.MAV_CMD_DO_REPOSITION:
            if frame is None:
                return int(R.MAV_RESULT_COMMAND_INT_ONLY)
            return self._reposition(p, frame)
        return MAV_RESULT_UNSUPPORTED

    def _takeoff(self, alt_rel_m: float, must_navigate: bool) -> int:
        core, prm = self.core, self.core.params
        # Mode::do_user_takeoff: armed, landed, a mode with user takeoff, a target above us
        if not core.armed or not core.land_complete:
            return MAV_RESULT_FAILED
        if self.mode not in USER_TAKEOFF or (self.mode == "ALT_HOLD" and must_navigate):
            return MAV_RESULT_FAILED
        p = core.estimate_enu_m
        if not math.isfinite(alt_rel_m) or alt_rel_m <= float(p[2] - core.home_enu_m[2]):
            return MAV_RESULT_FAILED
        if not core.position_ok:
            return MAV_RESULT_FAILED   # observed: refused until the EKF uses GPS
        core.start_flying()
        core.guidance = Takeoff(p, float(core.home_enu_m[2]) + alt_rel_m, prm, prm.wpnav_speed_up_mps)
        return MAV_RESULT_ACCEPTED

    def _reposition(self, p: list[float], frame: int) -> int:
        core = self.core
        change_mode = int(p[1]) & R.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        if self.mode != "GUIDED" and not change_mode:
            return MAV_RESULT_DENIED
        lat, lon, alt = int(p[4]), int(p[5]), float(p[6])
        if abs(lat) > 900_000_000 or abs(lon) > 1_800_000_000 or not math.isfinite(alt):
            return MAV_RESULT_DENIED
        if frame in setpoints.AMSL_FRAMES:
            amsl = alt
        elif frame in setpoints.RELATIVE_FRAMES:
            amsl = core.home_amsl_m() + alt
        elif frame in setpoints.TERRAIN_FRAMES:
            amsl = core.ground_amsl_m() + alt
        else:
            return MAV_RESULT_DENIED
        if self.mode != "GUIDED" and self.set_mode(COPTER_MODE_NUMBERS["GUIDED"]) != MAV_RESULT_ACCEPTED:
            return MAV_RESULT_FAILED
        self._fly_to(core.global_to_enu(lat, lon, amsl), "WP")
        return MAV_RESULT_ACCEPTED

    # ------------------------------------------------------------------ setpoints
    def _fly_to(self, dest_m: np.ndarray, submode: str) -> None:
        core = self.core
        g = core.guidance
        if isinstance(g, Waypoint) and not isinstance(g, Takeoff) and g.submode == submode \
                and float(np.linalg.norm(g.track.dest_m - dest_m)) < 0.01:
            return   # the same destination again: keep flying the same track
        p, v = core.estimate_enu_m, core.estimate_velocity_enu_mps
        delta = dest_m - p
        dist = float(np.linalg.norm(delta))
        along = float(v @ delta) / dist if dist > 1e-6 else 0.0
        core.guidance = Waypoint(p, dest_m, core.params, speed_h_mps=self.wp_speed_mps,
                                 initial_speed_mps=along, submode=submode)

    def _stop(self) -> None:
        core = self.core
        core.guidance = Velocity(np.zeros(3), np.zeros(3), now_s=core.now_s, timeout_s=None)

    def handle_setpoint(self, msg: Any, is_global: bool) -> None:
        core = self.core
        if self.mode != "GUIDED":
            core.setpoints_dropped += 1   # ArduPilot ignores position targets outside GUIDED
            return
        sp = setpoints.decode(core, msg, is_global,
                              global_frames=setpoints.AMSL_FRAMES + setpoints.RELATIVE_FRAMES
                              + setpoints.TERRAIN_FRAMES,
                              local_frames=(R.MAV_FRAME_LOCAL_NED, R.MAV_FRAME_LOCAL_OFFSET_NED,
                                            R.MAV_FRAME_BODY_NED, R.MAV_FRAME_BODY_OFFSET_NED))
        if sp.error is None and sp.kind == "posvel" and sp.terrain:
            sp.error = "position + velocity with a terrain altitude"
        if sp.error is not None:
            self._stop()   # mode_guided.init(true): stop and hold
            return
        core.yaw_target_rad = sp.yaw_rad
        core.yaw_rate_target_radps = sp.yaw_rate_radps
        prm = core.params
        zero = np.zeros(3)
        if sp.kind == "posvel":
            assert sp.p is not None and sp.v is not None
            core.guidance = PosVel(sp.p, sp.v, zero if sp.a is None else sp.a, now_s=core.now_s,
                                   timeout_s=prm.guid_timeout_s, integrate=True)
        elif sp.kind == "vel":
            assert sp.v is not None
            core.guidance = Velocity(sp.v, zero if sp.a is None else sp.a, now_s=core.now_s,
                                     timeout_s=prm.guid_timeout_s)
        elif sp.kind == "accel":
            assert sp.a is not None
            core.guidance = Velocity(core.estimate_velocity_enu_mps, sp.a, now_s=core.now_s,
                                     timeout_s=prm.guid_timeout_s, accel_only=True)
        else:
            assert sp.p is not None
            self._fly_to(sp.p, "WP" if is_global else "Pos")

    def odometry_frames_ok(self, frame_id: int, child_frame_id: int) -> bool:
        # GCS_MAVLINK::handle_odometry: only local FRD pose with a body FRD twist
        return frame_id == R.MAV_FRAME_LOCAL_FRD and child_frame_id == R.MAV_FRAME_BODY_FRD

    # ------------------------------------------------------------------ messages out
    def heartbeat(self) -> Any:
        core = self.core
        base = R.MAV_MODE_FLAG_STABILIZE_ENABLED | R.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED \
            | R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.mode in GUIDED_ENABLED_MODES:
            base |= R.MAV_MODE_FLAG_GUIDED_ENABLED
        if core.armed:
            base |= R.MAV_MODE_FLAG_SAFETY_ARMED
        if self.failsafe:
            status = R.MAV_STATE_CRITICAL
        elif core.land_complete:
            status = R.MAV_STATE_STANDBY
        else:
            status = R.MAV_STATE_ACTIVE
        return R.MAVLink_heartbeat_message(R.MAV_TYPE_QUADROTOR, self.autopilot, base, self.custom_mode,
                                           status, 3)

    def position_target_global_int(self) -> Any:
        core = self.core
        echo = core.guidance.echo()
        has_wp = echo is not None and echo.position_m is not None and (
            (self.mode == "GUIDED" and echo.submode in ("WP", "Pos"))
            or (self.mode == "RTL" and echo.waypoint))
        if not has_wp:
            return None
        assert echo is not None and echo.position_m is not None
        lat, lon, alt = core.enu_to_global(echo.position_m)
        return R.MAVLink_position_target_global_int_message(core.time_boot_ms(), R.MAV_FRAME_GLOBAL,
                                                            GLOBAL_ECHO_MASK, lat, lon, float(alt),
                                                            0, 0, 0, 0, 0, 0, 0, 0)

    def position_target_local_ned(self) -> Any:
        core = self.core
        echo = core.guidance.echo()
        if self.mode != "GUIDED" or echo is None or echo.submode not in LOCAL_ECHO_MASKS:
            return None
        pos = (0.0, 0.0, 0.0)
        if echo.position_m is not None:
            ned = core.enu_to_origin_ned(echo.position_m)
            if ned is None:
                return None
            pos = tuple(map(float, ned))
        vel = (0.0, 0.0, 0.0) if echo.velocity_mps is None else \
            tuple(map(float, core.enu_vec_to_origin_ned(echo.velocity_mps)))
        acc = (0.0, 0.0, 0.0) if echo.accel_mps2 is None else \
            tuple(map(float, core.enu_vec_to_origin_ned(echo.accel_mps2)))
        return R.MAVLink_position_target_local_ned_message(core.time_boot_ms(), R.MAV_FRAME_LOCAL_NED,
                                                           LOCAL_ECHO_MASKS[echo.submode], *pos, *vel, *acc,
                                                           0.0, 0.0)
