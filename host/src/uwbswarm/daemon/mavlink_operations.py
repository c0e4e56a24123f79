"""Operations on the flight controller as non-blocking state machines: set a mode, take off, land,
set the EKF origin. Each is advanced by the link's poll(now_s), confirms what it asked for from what
the flight controller reports (HEARTBEAT, COMMAND_ACK, telemetry), retries a bounded number of
times, and ends "done" or "failed" with a reason in plain words. Nothing is assumed to have worked.

What ArduPilot does that shapes them (reference "Observed on ArduPilot Copter SITL" and 3.3):
- NAV_TAKEOFF answers MAV_RESULT_FAILED until the EKF uses GPS (~41 s after boot on SITL) although
  arming is accepted from ~23 s: takeoff waits for EKF readiness and never retries blindly.
- GUIDED set right after boot reverted to STABILIZE when RC input appeared: a mode counts as set
  only once HEARTBEATs have shown it for `mode_settle_s`, and a revert during an operation is
  requested again (a bounded number of times: a pilot who keeps switching away wins).
- Arming failures come back as MAV_RESULT_FAILED plus a STATUSTEXT "PreArm: ..."/"Arm: ...": the
  reason we give quotes that text. ArduPilot disarms by itself after DISARM_DELAY on the ground,
  so a takeoff that finds the vehicle disarmed again arms again.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .mavlink_modes import CONTROL_MODE, FAILSAFE_MODES, LAND_MODE, normalize_mode

if TYPE_CHECKING:
    from .flight_controller import FlightControllerLink

OperationState = Literal["pending", "done", "failed"]

RESULT_NAMES = {
    number: entry.name.removeprefix("MAV_RESULT_")
    for number, entry in mavlink.enums["MAV_RESULT"].items()
    if not entry.name.endswith("_ENUM_END")
}


def result_name(result: int) -> str:
    return RESULT_NAMES.get(result, f"result {result}")


@dataclass(frozen=True)
class FcTimings:
    """Timeouts and retry bounds of the operations (defaults suit a real ArduPilot Copter)."""

    command_timeout_s: float = 2.0  # no COMMAND_ACK within this: send again
    command_retry_interval_s: float = 2.0  # after a refusal, wait this long before asking again
    mode_attempts: int = 4
    mode_confirm_timeout_s: float = 3.0  # a HEARTBEAT must show the mode within this of the request
    mode_settle_s: float = 1.0  # ...and keep showing it this long (>= 2 heartbeats at 1 Hz)
    mode_rerequests: int = 3  # re-requests after a confirmed mode reverted, per operation
    mode_timeout_s: float = 30.0  # set_mode gives up after this, however it went
    ekf_wait_timeout_s: float = 180.0
    arm_attempts: int = 5
    arm_confirm_timeout_s: float = 3.0
    takeoff_attempts: int = 3
    climb_start_timeout_s: float = 10.0
    climb_min_m: float = 0.5  # this much higher than at the ack = climbing
    climb_rate_min_mps: float = 0.3  # slower than this on average = stuck
    land_timeout_s: float = 180.0
    origin_attempts: int = 5
    origin_retry_s: float = 2.0
    origin_timeout_s: float = 30.0
    offboard_stream_min_s: float = 1.5  # PX4 wants > ~1 s of setpoints before Offboard
    offboard_stream_gap_s: float = 0.5  # PX4's proof of life is 2 Hz
    offboard_wait_s: float = 5.0
    stream_ack_timeout_s: float = 1.0
    stream_attempts: int = 3
    echo_timeout_s: float = 1.0


class Operation:
    """Handle on one operation: .state is "pending", "done" or "failed"; .reason says why in plain
    words (while pending: what it is waiting for)."""

    def __init__(self, kind: str, description: str, started_s: float) -> None:
        self.kind = kind
        self.description = description
        self.started_s = started_s
        self.state: OperationState = "pending"
        self.reason = "starting"
        self.finished_s: float | None = None
        self.attempts = 0  # commands sent on its behalf

    @property
    def pending(self) -> bool:
        return self.state == "pending"

    def __repr__(self) -> str:
        return f"Operation({self.description!r}, {self.state}, {self.reason!r})"


class Machine:
    """Base of the state machines: holds the public Operation and finishes it with an event."""

    def __init__(self, link: FlightControllerLink, op: Operation) -> None:
        self.link = link
        self.op = op
        self.timings = link.timings

    def tick(self, now_s: float) -> None:
        raise NotImplementedError

    def on_heartbeat(self, now_s: float) -> None:
        """Called for every HEARTBEAT of the flight controller, after telemetry was updated."""

    def wait(self, reason: str) -> None:
        self.op.reason = reason

    def finish(self, now_s: float, ok: bool, reason: str) -> None:
        if not self.op.pending:
            return
        self.op.state = "done" if ok else "failed"
        self.op.reason = reason
        self.op.finished_s = now_s
        self.link._emit(
            "operation_done" if ok else "operation_failed",
            now_s,
            f"{self.op.description}: {reason}",
            level="info" if ok else "error",
            operation=self.op.kind,
            description=self.op.description,
            reason=reason,
        )

    def texts_since(self, index: int) -> str:
        texts = self.link._statustexts_after(index)
        return f" (flight controller said: {' | '.join(texts[-3:])})" if texts else ""


class ModeStep:
    """Get the flight controller into a mode, confirmed by HEARTBEATs for mode_settle_s.

    result after tick(): None (working), "done", or a failure reason."""

    def __init__(self, machine: Machine, mode: str, attempts: int) -> None:
        self.machine = machine
        self.mode = mode
        self.attempts_left = attempts
        self.phase = "start"  # start, requesting, confirming, settling, done
        self.sent_s: float | None = None
        self.settle_start_s: float | None = None
        self.heartbeats_settled = 0
        self.ack_index = 0
        self.text_index = 0
        self.retry_at_s: float | None = None
        self.stream_wait_start_s: float | None = None
        self.last_problem = ""
        self.reverted: str | None = None

    def on_heartbeat(self, now_s: float) -> None:
        mode = self.machine.link.telemetry.mode
        if self.phase == "confirming" and mode == self.mode:
            self.phase, self.settle_start_s, self.heartbeats_settled = "settling", now_s, 0
        elif self.phase == "settling":
            if mode == self.mode:
                self.heartbeats_settled += 1
            else:
                self.reverted = mode

    def tick(self, now_s: float) -> str | None:
        link = self.machine.link
        timings = self.machine.timings
        tel = link.telemetry
        if self.phase == "done":
            return "done"
        if self.phase == "start":
            if link.link_ok(now_s) and tel.mode == self.mode:
                # Already there: still watch it for mode_settle_s before calling it done.
                self.phase, self.settle_start_s, self.heartbeats_settled = "settling", now_s, 0
            else:
                self.phase = "requesting"
        if self.phase == "settling":
            if self.reverted is not None:
                self.last_problem = f"{self.mode} reverted to {self.reverted}"
                link._emit(
                    "mode_reverted",
                    now_s,
                    f"mode {self.mode} reverted to {self.reverted}",
                    level="warning",
                    wanted=self.mode,
                    mode=self.reverted,
                )
                self.reverted = None
                self.phase = "requesting"
                self.retry_at_s = None
            else:
                assert self.settle_start_s is not None
                if now_s - self.settle_start_s >= timings.mode_settle_s and self.heartbeats_settled >= 1:
                    self.phase = "done"
                    return "done"
                self.machine.wait(f"{self.mode} shown by HEARTBEAT; checking that it stays")
                return None
        if self.phase == "confirming":
            assert self.sent_s is not None
            ack = link._ack_after(mavlink.MAV_CMD_DO_SET_MODE, self.ack_index)
            if ack is not None:
                result, self.ack_index = ack
                if result not in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS):
                    self.last_problem = (
                        f"{self.mode} refused: {result_name(result)}"
                        + self.machine.texts_since(self.text_index)
                    )
                    self.phase = "requesting"
                    self.retry_at_s = now_s + timings.command_retry_interval_s
            if self.phase == "confirming":
                if now_s - self.sent_s < timings.mode_confirm_timeout_s:
                    self.machine.wait(f"{self.mode} requested, waiting for a HEARTBEAT showing it")
                    return None
                self.last_problem = (
                    f"no HEARTBEAT showed {self.mode} within {timings.mode_confirm_timeout_s:.1f} s of the "
                    f"request (mode {tel.mode})" + self.machine.texts_since(self.text_index)
                )
                self.phase = "requesting"
        # requesting
        if self.attempts_left <= 0:
            return f"could not set {self.mode} after {self.machine.op.attempts} requests: {self.last_problem}"
        if self.retry_at_s is not None and now_s < self.retry_at_s:
            self.machine.wait(self.last_problem + "; will ask again")
            return None
        if not link.link_ok(now_s):
            self.machine.wait(f"{self.mode}: waiting for the flight controller's heartbeat")
            return None
        if self.mode == "OFFBOARD" and link.autopilot == "px4" and not link.offboard_stream_ready(now_s):
            # PX4 refuses Offboard (and fails over out of it) without a setpoint stream running first.
            if self.stream_wait_start_s is None:
                self.stream_wait_start_s = now_s
            if now_s - self.stream_wait_start_s > timings.offboard_wait_s:
                return (
                    "OFFBOARD needs setpoints streaming at >= "
                    f"{1 / timings.offboard_stream_gap_s:.0f} Hz for {timings.offboard_stream_min_s:.1f} s "
                    f"first (PX4's proof of life); none for {timings.offboard_wait_s:.0f} s: "
                    "call send_setpoint() continuously before set_mode"
                )
            self.machine.wait("waiting for the setpoint stream PX4 needs before OFFBOARD (proof of life)")
            return None
        self.stream_wait_start_s = None
        self.retry_at_s = None
        self.attempts_left -= 1
        self.machine.op.attempts += 1
        self.ack_index = link._ack_index
        self.text_index = link._statustext_index
        link._send_set_mode(self.mode)
        self.sent_s = now_s
        self.phase = "confirming"
        self.machine.wait(f"{self.mode} requested, waiting for a HEARTBEAT showing it")
        return None


class SetModeMachine(Machine):
    def __init__(self, link: FlightControllerLink, op: Operation, mode: str) -> None:
        super().__init__(link, op)
        self.mode = normalize_mode(link.autopilot, mode)
        self.step = ModeStep(self, self.mode, self.timings.mode_attempts)

    def on_heartbeat(self, now_s: float) -> None:
        self.step.on_heartbeat(now_s)

    def tick(self, now_s: float) -> None:
        if now_s - self.op.started_s > self.timings.mode_timeout_s:
            self.finish(
                now_s,
                False,
                f"{self.mode} not confirmed within {self.timings.mode_timeout_s:.0f} s: "
                + (self.step.last_problem or self.op.reason),
            )
            return
        result = self.step.tick(now_s)
        if result == "done":
            self.finish(now_s, True, f"flight controller in {self.mode} (confirmed by HEARTBEAT)")
        elif result is not None:
            self.finish(now_s, False, result)


class TakeoffMachine(Machine):
    """EKF ready -> control mode (ArduPilot GUIDED) -> armed -> NAV_TAKEOFF accepted -> climbed.

    PX4 takes off in its own AUTO.TAKEOFF (NAV_TAKEOFF switches to it): no mode step; the daemon
    switches to OFFBOARD afterwards, with its setpoint stream running."""

    def __init__(self, link: FlightControllerLink, op: Operation, alt_rel_m: float) -> None:
        super().__init__(link, op)
        self.alt_rel_m = alt_rel_m
        self.phase = "ekf"
        self.ekf_wait_start_s: float | None = None
        self.mode = CONTROL_MODE[link.autopilot] if link.autopilot == "ardupilot" else None
        self.mode_step: ModeStep | None = None
        self.mode_budget = self.timings.mode_attempts + self.timings.mode_rerequests
        self.arm_sent_s: float | None = None
        self.arm_accepted = False
        self.arm_ack_index = self.arm_text_index = 0
        self.arm_attempts_left = self.timings.arm_attempts
        self.takeoff_sent_s: float | None = None
        self.takeoff_ack_index = self.takeoff_text_index = 0
        self.takeoff_attempts_left = self.timings.takeoff_attempts
        self.retry_at_s: float | None = None
        self.last_problem = ""
        self.climb_start_s: float | None = None
        self.climb_start_alt_m: float | None = None
        self.climbing = False

    def on_heartbeat(self, now_s: float) -> None:
        if self.mode_step is not None:
            self.mode_step.on_heartbeat(now_s)

    def _failsafe_mode(self) -> bool:
        return self.link.telemetry.mode in FAILSAFE_MODES[self.link.autopilot]

    def tick(self, now_s: float) -> None:
        tel = self.link.telemetry
        if self.phase == "ekf":
            if self.ekf_wait_start_s is None:
                self.ekf_wait_start_s = now_s
            if tel.armed and tel.landed_state in ("IN_AIR", "TAKEOFF") and (tel.alt_rel_m or 0.0) > 1.0:
                self.finish(
                    now_s, False, f"already flying at {tel.alt_rel_m:.1f} m above home; not taking off"
                )
                return
            if not tel.ekf_ready:
                waited = now_s - self.ekf_wait_start_s
                if waited > self.timings.ekf_wait_timeout_s:
                    self.finish(
                        now_s, False, f"EKF not ready after {waited:.0f} s: {tel.ekf_not_ready_reason}"
                    )
                else:
                    self.wait(f"waiting for the EKF ({tel.ekf_not_ready_reason})")
                return
            self.phase = "mode" if self.mode is not None else "arm"
        if self.phase in ("arm", "takeoff") and not tel.ekf_ready:
            # The EKF lost its position: sending NAV_TAKEOFF now is only refused. Wait again.
            self.link._emit(
                "operation_progress",
                now_s,
                f"{self.op.description}: EKF no longer ready, waiting",
                level="warning",
                operation=self.op.kind,
            )
            self.phase, self.ekf_wait_start_s = "ekf", now_s
            self.arm_sent_s = self.takeoff_sent_s = self.retry_at_s = None
            return
        if self.phase in ("arm", "takeoff", "climb") and self.mode is not None and tel.mode != self.mode:
            if self._failsafe_mode() or self.phase == "climb":
                self.finish(
                    now_s,
                    False,
                    f"takeoff interrupted: the flight controller switched to {tel.mode}"
                    + (" (failsafe or pilot)" if self._failsafe_mode() else ""),
                )
                return
            self.link._emit(
                "mode_reverted",
                now_s,
                f"mode {self.mode} reverted to {tel.mode} during takeoff",
                level="warning",
                wanted=self.mode,
                mode=tel.mode,
            )
            self.phase = "mode"
            self.arm_sent_s = self.takeoff_sent_s = self.retry_at_s = None
        if self.phase == "mode":
            assert self.mode is not None
            if self.mode_step is None or self.mode_step.phase == "done":
                if self.mode_budget <= 0:
                    self.finish(
                        now_s,
                        False,
                        f"{self.mode} would not stay set (reverted {self.timings.mode_rerequests} times)",
                    )
                    return
                self.mode_step = ModeStep(self, self.mode, self.mode_budget)
            result = self.mode_step.tick(now_s)
            self.mode_budget = self.mode_step.attempts_left
            if result is None:
                return
            if result != "done":
                self.finish(now_s, False, result)
                return
            self.phase = "arm"
        if self.phase == "arm":
            if tel.armed:
                self.phase = "takeoff"
            else:
                self._arm(now_s)
                return
        if self.phase == "takeoff":
            if not tel.armed:  # auto-disarmed (DISARM_DELAY) or refused: arm again
                self.phase, self.takeoff_sent_s = "arm", None
                self.wait("disarmed again before takeoff; arming")
                return
            self._takeoff(now_s)
            return
        if self.phase == "climb":
            self._climb(now_s)

    def _arm(self, now_s: float) -> None:
        link, timings = self.link, self.timings
        if self.arm_sent_s is not None:
            ack = link._ack_after(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, self.arm_ack_index)
            if ack is not None:
                result, self.arm_ack_index = ack
                if result not in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS):
                    self.last_problem = f"arming refused: {result_name(result)}" + self.texts_since(
                        self.arm_text_index
                    )
                    self.arm_sent_s, self.retry_at_s = None, now_s + timings.command_retry_interval_s
                elif result == mavlink.MAV_RESULT_ACCEPTED:
                    self.arm_accepted = True
            if self.arm_sent_s is not None:
                if now_s - self.arm_sent_s < timings.arm_confirm_timeout_s:
                    self.wait(
                        "arm accepted, waiting for a HEARTBEAT showing armed"
                        if self.arm_accepted
                        else "arm sent, waiting for COMMAND_ACK"
                    )
                    return
                self.last_problem = (
                    "arm accepted but no HEARTBEAT showed armed"
                    if self.arm_accepted
                    else f"no answer to arm within {timings.arm_confirm_timeout_s:.1f} s"
                )
                self.arm_sent_s = None
        if self.arm_attempts_left <= 0:
            self.finish(now_s, False, f"not armed after {timings.arm_attempts} attempts: {self.last_problem}")
            return
        if self.retry_at_s is not None and now_s < self.retry_at_s:
            self.wait(self.last_problem + "; will try again")
            return
        if not link.link_ok(now_s):
            self.wait("arming: waiting for the flight controller's heartbeat")
            return
        self.arm_attempts_left -= 1
        self.op.attempts += 1
        self.retry_at_s, self.arm_accepted = None, False
        self.arm_ack_index, self.arm_text_index = link._ack_index, link._statustext_index
        link._send_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
        self.arm_sent_s = now_s
        self.wait("arm sent, waiting for COMMAND_ACK")

    def _takeoff_params(self) -> tuple[float, ...]:
        tel = self.link.telemetry
        if self.link.autopilot == "px4":
            # PX4 takes NAV_TAKEOFF's param7 as the AMSL takeoff altitude, NaN latitude/longitude
            # meaning "here" (MEMORY of PX4's commander/navigator handling; not verified here).
            home = tel.home_alt_amsl_m if tel.home_alt_amsl_m is not None else 0.0
            nan = float("nan")
            return (nan, 0.0, 0.0, nan, nan, nan, home + self.alt_rel_m)
        # ArduPilot: param7 = altitude above home (a COMMAND_LONG is taken as GLOBAL_RELATIVE_ALT).
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self.alt_rel_m)

    def _takeoff(self, now_s: float) -> None:
        link, tel, timings = self.link, self.link.telemetry, self.timings
        label = f"NAV_TAKEOFF to {self.alt_rel_m:.1f} m"
        if self.takeoff_sent_s is not None:
            ack = link._ack_after(mavlink.MAV_CMD_NAV_TAKEOFF, self.takeoff_ack_index)
            if ack is not None:
                result, self.takeoff_ack_index = ack
                if result == mavlink.MAV_RESULT_ACCEPTED:
                    self.phase = "climb"
                    self.climb_start_s = now_s
                    self.climb_start_alt_m = tel.alt_rel_m if tel.alt_rel_m is not None else 0.0
                    self.wait("NAV_TAKEOFF accepted, waiting for the climb")
                    return
                if result == mavlink.MAV_RESULT_IN_PROGRESS:
                    self.takeoff_sent_s = now_s
                else:
                    self.last_problem = f"{label} refused: {result_name(result)}" + self.texts_since(
                        self.takeoff_text_index
                    )
                    self.takeoff_sent_s, self.retry_at_s = None, now_s + timings.command_retry_interval_s
                    if not tel.ekf_ready:
                        self.takeoff_attempts_left += 1  # the EKF explains it: not a retry of ours
            if self.takeoff_sent_s is not None:
                if now_s - self.takeoff_sent_s < timings.command_timeout_s:
                    self.wait(f"{label} sent, waiting for COMMAND_ACK")
                    return
                self.last_problem = f"no COMMAND_ACK to {label} within {timings.command_timeout_s:.1f} s"
                self.takeoff_sent_s = None
        if self.takeoff_attempts_left <= 0:
            self.finish(
                now_s,
                False,
                f"{label} not accepted after {timings.takeoff_attempts} attempts: {self.last_problem}",
            )
            return
        if self.retry_at_s is not None and now_s < self.retry_at_s:
            self.wait(self.last_problem + "; will try again")
            return
        if not link.link_ok(now_s):
            self.wait(f"{label}: waiting for the flight controller's heartbeat")
            return
        self.takeoff_attempts_left -= 1
        self.op.attempts += 1
        self.retry_at_s = None
        self.takeoff_ack_index, self.takeoff_text_index = link._ack_index, link._statustext_index
        link._send_command(mavlink.MAV_CMD_NAV_TAKEOFF, self._takeoff_params())
        self.takeoff_sent_s = now_s
        self.wait(f"{label} sent, waiting for COMMAND_ACK")

    def _climb(self, now_s: float) -> None:
        tel = self.link.telemetry
        assert self.climb_start_s is not None and self.climb_start_alt_m is not None
        alt = tel.alt_rel_m
        elapsed = now_s - self.climb_start_s
        target_reached = max(0.5, 0.05 * self.alt_rel_m)
        if alt is not None and alt >= self.alt_rel_m - target_reached:
            self.finish(now_s, True, f"at {alt:.1f} m above home (asked {self.alt_rel_m:.1f} m)")
            return
        if not tel.armed:
            self.finish(now_s, False, f"disarmed during the climb at {alt or 0.0:.1f} m")
            return
        if alt is not None and alt >= self.climb_start_alt_m + self.timings.climb_min_m:
            if not self.climbing:
                self.climbing = True
                self.link._emit(
                    "operation_progress", now_s, f"{self.op.description}: climbing", operation=self.op.kind
                )
        elif not self.climbing and elapsed > self.timings.climb_start_timeout_s:
            self.finish(
                now_s,
                False,
                f"NAV_TAKEOFF accepted but no climb within "
                f"{self.timings.climb_start_timeout_s:.0f} s (altitude {alt or 0.0:.1f} m)",
            )
            return
        limit_s = self.timings.climb_start_timeout_s + self.alt_rel_m / self.timings.climb_rate_min_mps
        if elapsed > limit_s:
            self.finish(
                now_s,
                False,
                f"climb stalled at {alt or 0.0:.1f} m after {elapsed:.0f} s (asked {self.alt_rel_m:.1f} m)",
            )
            return
        self.wait(f"climbing: {alt or 0.0:.1f} of {self.alt_rel_m:.1f} m")


class LandMachine(Machine):
    """LAND mode (confirmed), then on the ground (EXTENDED_SYS_STATE ON_GROUND or disarmed)."""

    def __init__(self, link: FlightControllerLink, op: Operation) -> None:
        super().__init__(link, op)
        self.mode = LAND_MODE[link.autopilot]
        self.mode_step: ModeStep | None = None
        self.mode_budget = self.timings.mode_attempts + self.timings.mode_rerequests

    def on_heartbeat(self, now_s: float) -> None:
        if self.mode_step is not None:
            self.mode_step.on_heartbeat(now_s)

    def tick(self, now_s: float) -> None:
        tel = self.link.telemetry
        on_ground = tel.landed_state == "ON_GROUND" or (tel.landed_state == "UNDEFINED" and not tel.armed)
        if tel.heard_s is not None and not tel.armed and on_ground:
            self.finish(now_s, True, "on the ground, disarmed")
            return
        if now_s - self.op.started_s > self.timings.land_timeout_s:
            self.finish(
                now_s,
                False,
                f"not on the ground after {self.timings.land_timeout_s:.0f} s "
                f"(altitude {tel.alt_rel_m or 0.0:.1f} m, mode {tel.mode})",
            )
            return
        if self.mode_step is None or (self.mode_step.phase == "done" and tel.mode != self.mode):
            if self.mode_step is not None:
                self.link._emit(
                    "mode_reverted",
                    now_s,
                    f"mode {self.mode} reverted to {tel.mode} while landing",
                    level="warning",
                    wanted=self.mode,
                    mode=tel.mode,
                )
            if self.mode_budget <= 0:
                self.finish(now_s, False, f"{self.mode} would not stay set; the vehicle is in {tel.mode}")
                return
            self.mode_step = ModeStep(self, self.mode, self.mode_budget)
        if self.mode_step.phase != "done":
            result = self.mode_step.tick(now_s)
            self.mode_budget = self.mode_step.attempts_left
            if result is not None and result != "done":
                self.finish(now_s, False, result)
            return
        if tel.landed_state == "ON_GROUND":
            self.finish(now_s, True, "on the ground")
            return
        self.wait(f"landing: {tel.alt_rel_m or 0.0:.1f} m above home")


class EkfOriginMachine(Machine):
    """SET_GPS_GLOBAL_ORIGIN, confirmed by a GPS_GLOBAL_ORIGIN that matches (asked for with
    MAV_CMD_REQUEST_MESSAGE), resent every origin_retry_s a bounded number of times."""

    TOLERANCE_E7 = 2  # the FC stores what we sent; 2e-7 deg (~2 cm) absorbs float round trips
    TOLERANCE_ALT_M = 0.01

    def __init__(
        self, link: FlightControllerLink, op: Operation, lat_e7: int, lon_e7: int, alt_amsl_m: float
    ):
        super().__init__(link, op)
        self.lat_e7, self.lon_e7, self.alt_amsl_m = lat_e7, lon_e7, alt_amsl_m
        self.attempts_left = self.timings.origin_attempts
        self.sent_s: float | None = None
        self.origin_index = 0
        self.last_seen: tuple[int, int, float] | None = None

    def _matches(self, origin: tuple[int, int, float]) -> bool:
        lat, lon, alt = origin
        return (
            abs(lat - self.lat_e7) <= self.TOLERANCE_E7
            and abs(lon - self.lon_e7) <= self.TOLERANCE_E7
            and abs(alt - self.alt_amsl_m) <= self.TOLERANCE_ALT_M
        )

    def tick(self, now_s: float) -> None:
        link = self.link
        if now_s - self.op.started_s > self.timings.origin_timeout_s:
            self.finish(
                now_s,
                False,
                f"EKF origin not confirmed within {self.timings.origin_timeout_s:.0f} s: " + self.op.reason,
            )
            return
        if self.sent_s is not None:
            seen = link._origin_after(self.origin_index)
            if seen is not None:
                self.last_seen, self.origin_index = seen
                if self._matches(self.last_seen):
                    self.finish(now_s, True, "EKF origin set (confirmed by GPS_GLOBAL_ORIGIN)")
                    return
            if now_s - self.sent_s < self.timings.origin_retry_s:
                return
            self.sent_s = None
        if self.attempts_left <= 0:
            if self.last_seen is None:
                why = "no GPS_GLOBAL_ORIGIN came back"
            else:
                lat, lon, alt = self.last_seen
                why = (
                    f"the flight controller reports origin {lat * 1e-7:.7f}, {lon * 1e-7:.7f}, "
                    f"{alt:.2f} m, not ours "
                    "(ArduPilot keeps the first origin its EKF got)"
                )
            self.finish(
                now_s, False, f"EKF origin not confirmed after {self.timings.origin_attempts} attempts: {why}"
            )
            return
        if not link.link_ok(now_s):
            self.wait("waiting for the flight controller's heartbeat")
            return
        self.attempts_left -= 1
        self.op.attempts += 1
        self.origin_index = link._origin_index
        link._send_origin(self.lat_e7, self.lon_e7, self.alt_amsl_m)
        self.sent_s = now_s
        self.wait("SET_GPS_GLOBAL_ORIGIN sent, waiting for GPS_GLOBAL_ORIGIN")
