"""PX4 multicopter, as far as a companion computer can tell (the second personality).

Sources: reference section 3.2 (PX4 offboard.md, commander_params.c), 3.1 (supported setpoint
frames) and 3.5 (unsigned allow-list); custom_mode per px4_custom_mode.h (see modes.py).
- Offboard: setpoints are proof of life in any mode but only flown in OFFBOARD. Switching to
  (or arming in) OFFBOARD needs the stream to have run for more than px4_offboard_stream_s at
  px4_proof_of_life_hz or better; in OFFBOARD a gap longer than COM_OF_LOSS_T runs the
  Offboard-loss action (COM_OBL_RC_ACT: hold, land or position). Invalid or unsupported
  setpoints are ignored (not a stop, unlike ArduPilot). Setpoints are flown as given: PX4 does
  not advance a position target by its velocity between messages.
- Takeoff: MAV_CMD_NAV_TAKEOFF, param7 an AMSL altitude (NaN: MIS_TAKEOFF_ALT above home),
  climbs in AUTO.TAKEOFF at MPC_TKO_SPEED and then holds in AUTO.LOITER.
- Disarms COM_DISARM_LAND after landing, COM_DISARM_PRFLT (disarm_delay_s) if it never took off.
- No EKF_STATUS_REPORT (an ArduPilot message) and no GLOBAL_POSITION_INT without a position.
Where PX4's exact answer is not documented in the reference (result codes of refused commands,
the wording of texts, which echo PX4 streams in Offboard), ours is marked as such.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from . import setpoints
from .guidance import Drift, Guidance, Hold, Land, PosVel, ReturnToLaunch, Takeoff, Velocity
from .modes import px4_custom_mode, px4_mode_from_custom, px4_mode_name

if TYPE_CHECKING:
    from .copter import SimulatedCopter

R = mavlink
SUPPORTED_MODES = ("MANUAL", "STABILIZED", "ALTCTL", "POSCTL", "AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.LAND",
                   "AUTO.RTL", "OFFBOARD")
NEEDS_POSITION = ("POSCTL", "AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.RTL", "OFFBOARD")
LOSS_ACTION_MODES = {"hold": "AUTO.LOITER", "land": "AUTO.LAND", "position": "POSCTL"}
FORCE_ARM_MAGIC = 21196
ACCEPTED = int(R.MAV_RESULT_ACCEPTED)
REJECTED = int(R.MAV_RESULT_TEMPORARILY_REJECTED)   # ours: PX4's answer to "not now"
DENIED = int(R.MAV_RESULT_DENIED)
UNSUPPORTED = int(R.MAV_RESULT_UNSUPPORTED)
CRITICAL = int(R.MAV_SEVERITY_CRITICAL)
WARNING = int(R.MAV_SEVERITY_WARNING)
POS_ONLY_MASK = 3576
POS_VEL_MASK = 3520


class Px4Behaviour:
    autopilot = int(R.MAV_AUTOPILOT_PX4)
    unsupported_streams: tuple[int, ...] = (R.MAVLINK_MSG_ID_EKF_STATUS_REPORT,)
    sends_unknown_global_position = False
    flight_sw_version = 0x010F0000   # 1.15.0

    def __init__(self, core: SimulatedCopter) -> None:
        self.core = core
        boot = core.params.px4_boot_mode
        px4_custom_mode(boot)   # raises a ValueError naming the mode if it is not PX4's
        if boot not in SUPPORTED_MODES or boot == "OFFBOARD":
            raise ValueError(f"px4_boot_mode {boot!r} is not one the simulator boots in "
                             f"({', '.join(m for m in SUPPORTED_MODES if m != 'OFFBOARD')})")
        self.mode = boot
        core.guidance = Drift(None)
        self.failsafe = False
        self._flown = False
        self._last_sp_s: float | None = None
        self._stream_since_s: float | None = None
        self._sp_guidance: Guidance | None = None
        self._sp_mask = POS_ONLY_MASK

    @property
    def custom_mode(self) -> int:
        return px4_custom_mode(self.mode)

    def disarm_delay_s(self) -> float:
        prm = self.core.params
        return prm.px4_disarm_land_s if self._flown else prm.disarm_delay_s

    def offboard_available(self, now_s: float) -> bool:
        prm = self.core.params
        if self._last_sp_s is None or self._stream_since_s is None:
            return False
        return (now_s - self._last_sp_s <= 1.0 / prm.px4_proof_of_life_hz
                and now_s - self._stream_since_s >= prm.px4_offboard_stream_s)

    # ------------------------------------------------------------------ per step
    def tick(self, t_s: float, dt_s: float) -> None:
        core, prm = self.core, self.core.params
        g = core.guidance
        if isinstance(g, Takeoff) and g.complete(core.estimate_enu_m):
            self.mode = "AUTO.LOITER"
            core.guidance = Hold(g.track.dest_m, "Hold")
        if self.mode == "OFFBOARD" and (self._last_sp_s is None
                                        or t_s - self._last_sp_s > prm.px4_offboard_loss_timeout_s):
            target = LOSS_ACTION_MODES[prm.px4_offboard_loss_action]
            if target in NEEDS_POSITION and not core._position_ok_at(t_s):
                target = "AUTO.LAND"
            self.failsafe = True
            self._enter(target)
            core.statustext(CRITICAL, f"Failsafe: offboard signal lost, switching to {target}")   # ours
        if core.armed and not core.land_complete:
            self._flown = True

    def after_messages(self) -> None:
        core = self.core
        # Offboard on the ground flies as soon as its setpoint asks to go up
        if self.mode == "OFFBOARD" and core.armed and core.land_complete and self._wants_up():
            core.start_flying()

    def _wants_up(self) -> bool:
        g = self.core.guidance
        ground = self.core.body.ground_up_m
        if isinstance(g, (PosVel, Hold)):
            target = g.p if isinstance(g, PosVel) else g.target_m
            return float(target[2]) > ground + 0.3
        if isinstance(g, Velocity):
            return float(g.v[2]) > 0.1
        return False

    def on_landed(self) -> None:
        self.failsafe = False

    def on_auto_disarm(self) -> None:
        self._flown = False

    # ------------------------------------------------------------------ modes
    def _enter(self, name: str) -> None:
        core, prm = self.core, self.core.params
        p = core.estimate_enu_m
        self.mode = name
        core.yaw_target_rad = None
        core.yaw_rate_target_radps = None
        if name in ("MANUAL", "STABILIZED"):
            core.guidance = Drift(None)
        elif name == "ALTCTL":
            core.guidance = Drift(float(p[2]))
        elif name in ("POSCTL", "AUTO.LOITER"):
            core.guidance = Hold(core.stopping_point(), "Hold")
        elif name == "AUTO.LAND":
            core.guidance = Land(core.stopping_point(), prm, fast_mps=prm.wpnav_speed_dn_mps,
                                 slow_mps=prm.px4_land_speed_mps)
        elif name == "AUTO.RTL":
            core.guidance = ReturnToLaunch(p, core.home_enu_m, prm, land_fast_mps=prm.wpnav_speed_dn_mps,
                                           land_slow_mps=prm.px4_land_speed_mps)
        elif name == "OFFBOARD":
            sp = self._sp_guidance
            core.guidance = sp if sp is not None else Hold(core.stopping_point())
        elif name == "AUTO.TAKEOFF":
            self._start_takeoff(core.home_amsl_m() + prm.px4_takeoff_alt_m)

    def set_mode(self, name: str | None) -> int:
        core = self.core
        if name is None or name not in SUPPORTED_MODES:
            core.statustext(CRITICAL, f"Mode {name or 'unknown'} not available")   # ours
            return DENIED if name is None else REJECTED
        if name == self.mode:
            return ACCEPTED
        if name == "OFFBOARD" and not self.offboard_available(core.now_s):
            core.statustext(CRITICAL, "Switching to Offboard is currently not available")
            return REJECTED
        if name in NEEDS_POSITION and not core.position_ok:
            core.statustext(CRITICAL, f"Switching to {name} is currently not available")
            return REJECTED
        if name == "AUTO.TAKEOFF" and not (core.armed and core.land_complete):
            return REJECTED
        self.failsafe = False
        self._enter(name)
        return ACCEPTED

    def handle_set_mode(self, msg: Any) -> None:
        if int(msg.base_mode) & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result = self.set_mode(px4_mode_from_custom(int(msg.custom_mode)))
        else:
            result = UNSUPPORTED
        # PX4 turns SET_MODE into a DO_SET_MODE vehicle command and acknowledges that
        self.core.ack(R.MAV_CMD_DO_SET_MODE, result, msg)

    # ------------------------------------------------------------------ commands
    def prearm_failure(self) -> str | None:
        core = self.core
        if not core.ekf_initialised:
            return "Arming denied: system not ready"   # ours
        if self.mode == "OFFBOARD" and not self.offboard_available(core.now_s):
            return "Arming denied: offboard signal lost"   # ours
        if self.mode in NEEDS_POSITION and not core.position_ok:
            return "Arming denied: no position estimate"   # ours
        return None

    def handle_command(self, command: int, p: list[float], frame: int | None, msg: Any) -> int:
        core = self.core
        if command == R.MAV_CMD_COMPONENT_ARM_DISARM:
            forced = round(p[1]) == FORCE_ARM_MAGIC
            if p[0] == 1.0:
                if core.armed:
                    return ACCEPTED
                reason = self.prearm_failure()
                if reason is not None and not forced:
                    core.statustext(CRITICAL, reason)
                    return REJECTED
                core.arm()
                self._flown = False
                return ACCEPTED
            if p[0] == 0.0:
                if not core.armed:
                    return ACCEPTED
                if not core.land_complete and not forced:
                    return REJECTED
                core.disarm()
                return ACCEPTED
            return DENIED
        if command == R.MAV_CMD_NAV_TAKEOFF:
            if not core.armed or not core.land_complete or not core.position_ok:
                return REJECTED
            alt = float(p[6])
            target = alt if math.isfinite(alt) else core.home_amsl_m() + core.params.px4_takeoff_alt_m
            if target <= core.home_amsl_m():
                return DENIED
            self.mode = "AUTO.TAKEOFF"
            self._start_takeoff(target)
            return ACCEPTED
        if command == R.MAV_CMD_NAV_LAND:
            return self.set_mode("AUTO.LAND")
        if command == R.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.set_mode("AUTO.RTL")
        if command == R.MAV_CMD_DO_SET_MODE:
            if int(p[0]) & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return self.set_mode(px4_mode_name(int(p[1]), int(p[2])))
            return UNSUPPORTED
        return UNSUPPORTED

    def _start_takeoff(self, target_amsl_m: float) -> None:
        core, prm = self.core, self.core.params
        core.start_flying()
        up = float(core.home_enu_m[2]) + target_amsl_m - core.home_amsl_m()
        core.guidance = Takeoff(core.estimate_enu_m, up, prm, prm.px4_takeoff_speed_mps)

    # ------------------------------------------------------------------ setpoints
    def handle_setpoint(self, msg: Any, is_global: bool) -> None:
        core = self.core
        sp = setpoints.decode(core, msg, is_global,
                              global_frames=(R.MAV_FRAME_GLOBAL_INT, R.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                             R.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT),
                              local_frames=(R.MAV_FRAME_LOCAL_NED, R.MAV_FRAME_BODY_NED))
        if sp.error is not None:
            core.setpoints_dropped += 1
            return
        now = core.now_s
        gap = 1.0 / core.params.px4_proof_of_life_hz
        if self._last_sp_s is None or now - self._last_sp_s > gap:
            self._stream_since_s = now
        self._last_sp_s = now
        zero = np.zeros(3)
        if sp.kind == "posvel":
            assert sp.p is not None and sp.v is not None
            g: Guidance = PosVel(sp.p, sp.v, zero if sp.a is None else sp.a, now_s=now, timeout_s=None,
                                 integrate=False)
            self._sp_mask = POS_VEL_MASK
        elif sp.kind == "pos":
            assert sp.p is not None
            g = Hold(sp.p, "Offboard")
            self._sp_mask = POS_ONLY_MASK
        elif sp.kind == "vel":
            assert sp.v is not None
            g = Velocity(sp.v, zero if sp.a is None else sp.a, now_s=now, timeout_s=None)
            self._sp_mask = int(sp.type_mask)
        else:
            assert sp.a is not None
            g = Velocity(core.estimate_velocity_enu_mps, sp.a, now_s=now, timeout_s=None, accel_only=True)
            self._sp_mask = int(sp.type_mask)
        self._sp_guidance = g
        if self.mode == "OFFBOARD":
            core.guidance = g
            core.yaw_target_rad = sp.yaw_rad
            core.yaw_rate_target_radps = sp.yaw_rate_radps

    def odometry_frames_ok(self, frame_id: int, child_frame_id: int) -> bool:
        pose_frames = (R.MAV_FRAME_LOCAL_NED, R.MAV_FRAME_LOCAL_FRD, R.MAV_FRAME_MOCAP_NED,
                       R.MAV_FRAME_VISION_NED)
        return frame_id in pose_frames and child_frame_id in (*pose_frames, R.MAV_FRAME_BODY_FRD)

    # ------------------------------------------------------------------ messages out
    def heartbeat(self) -> Any:
        core = self.core
        base = R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.mode.startswith("AUTO"):
            base |= (R.MAV_MODE_FLAG_AUTO_ENABLED | R.MAV_MODE_FLAG_GUIDED_ENABLED
                     | R.MAV_MODE_FLAG_STABILIZE_ENABLED)
        elif self.mode == "OFFBOARD":
            base |= R.MAV_MODE_FLAG_GUIDED_ENABLED | R.MAV_MODE_FLAG_STABILIZE_ENABLED
        else:
            base |= R.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | R.MAV_MODE_FLAG_STABILIZE_ENABLED
        if core.armed:
            base |= R.MAV_MODE_FLAG_SAFETY_ARMED
        status = R.MAV_STATE_CRITICAL if self.failsafe else (
            R.MAV_STATE_STANDBY if core.land_complete else R.MAV_STATE_ACTIVE)
        return R.MAVLink_heartbeat_message(R.MAV_TYPE_QUADROTOR, self.autopilot, base, self.custom_mode,
                                           status, 3)

    def _echo_target(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        echo = self.core.guidance.echo()
        if echo is None or self.mode in ("MANUAL", "STABILIZED", "ALTCTL"):
            return None, None
        return echo.position_m, echo.velocity_mps

    def position_target_global_int(self) -> Any:
        core = self.core
        pos, vel = self._echo_target()
        if pos is None:
            return None
        lat, lon, alt = core.enu_to_global(pos)
        v = (0.0, 0.0, 0.0) if vel is None else (float(vel[1]), float(vel[0]), -float(vel[2]))
        mask = POS_VEL_MASK if vel is not None else POS_ONLY_MASK
        return R.MAVLink_position_target_global_int_message(core.time_boot_ms(), R.MAV_FRAME_GLOBAL_INT, mask,
                                                            lat, lon, float(alt), *v, 0, 0, 0, 0, 0)

    def position_target_local_ned(self) -> Any:
        core = self.core
        pos, vel = self._echo_target()
        if pos is None:
            return None
        ned = core.enu_to_origin_ned(pos)
        if ned is None:
            return None
        v = (0.0, 0.0, 0.0) if vel is None else tuple(map(float, core.enu_vec_to_origin_ned(vel)))
        mask = POS_VEL_MASK if vel is not None else POS_ONLY_MASK
        return R.MAVLink_position_target_local_ned_message(core.time_boot_ms(), R.MAV_FRAME_LOCAL_NED, mask,
                                                           *map(float, ned), *v, 0, 0, 0, 0, 0)
