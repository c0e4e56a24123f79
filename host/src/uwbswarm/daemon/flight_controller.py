"""The daemon's MAVLink 2 link to its drone's flight controller (ArduPilot Copter or PX4).

One `FlightControllerLink` per drone. It is driven by `poll(now_s)` (the daemon's clock; this module
never reads the wall clock for its logic) which reads what arrived without blocking, sends our
heartbeat at 1 Hz, keeps the telemetry streams requested, advances the operations (set_mode,
takeoff, land, set_ekf_origin) and returns what happened as `FcEvent`s. It never raises for I/O
errors or for anything the flight controller (or anyone else on the link) sends: those become
events and counters.

Identity (reference 3.6): we are component 191 (MAV_COMP_ID_ONBOARD_COMPUTER) on the drone's system
id, heartbeat type MAV_TYPE_ONBOARD_CONTROLLER, autopilot MAV_AUTOPILOT_INVALID. Only messages from
(system_id, component 1) count as the flight controller's; the rest are counted and ignored.

Streams are asked for with MAV_CMD_SET_MESSAGE_INTERVAL (511), one at a time because a COMMAND_ACK
names the command but not the message it was about; refused or unanswered requests are retried a
bounded number of times, and all are asked again when the link comes back.

Signing (reference 3.5): with a 32-byte key every message we send is signed and every unsigned or
wrongly signed message is refused and counted. The signing timestamp (10 us units since
2015-01-01) starts from `signing_unix_time_s` and follows now_s, since pymavlink would only add one
per message and a receiver refuses a new stream more than a minute behind its own clock.
"""

from __future__ import annotations

import hashlib
import math
import numbers
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .mavlink_modes import CONTROL_MODE, Autopilot, autopilot_of_heartbeat, normalize_mode, set_mode_params
from .mavlink_operations import (
    EkfOriginMachine,
    FcTimings,
    LandMachine,
    Machine,
    Operation,
    SetModeMachine,
    TakeoffMachine,
    result_name,
)
from .mavlink_setpoints import (
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    EchoCheck,
    SetpointHistory,
    SetpointRecord,
    SetpointStatus,
    check_global_echo,
    check_local_echo,
    quaternion_from_euler,
    rotate_ned_to_body,
    type_mask_for,
)
from .mavlink_telemetry import Telemetry, TelemetryRejectedError, apply_message, refresh_ekf_ready
from .mavlink_transport import SIGNING_EPOCH_UNIX_S, Transport

__all__ = [
    "FcEvent",
    "FcTimings",
    "FlightControllerLink",
    "LinkCounters",
    "Operation",
    "SetpointStatus",
    "Telemetry",
    "passphrase_to_key",
]

OUR_COMPONENT = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
FC_COMPONENT = mavlink.MAV_COMP_ID_AUTOPILOT1  # 1
HEARTBEAT_INTERVAL_S = 1.0
STREAM_WATCH_S = 5.0  # a requested stream silent this long (link up) gets requested again
STREAM_WATCH_MIN_INTERVAL_S = 10.0

EventKind = Literal[
    "link_up",
    "link_lost",
    "link_regained",
    "link_error",
    "autopilot_mismatch",
    "mode_changed",
    "mode_reverted",
    "armed",
    "disarmed",
    "landed_state",
    "ekf_ready",
    "ekf_not_ready",
    "ekf_origin",
    "command_ack",
    "statustext",
    "stream_refused",
    "streams_requested",
    "operation_progress",
    "operation_done",
    "operation_failed",
]
EventLevel = Literal["debug", "info", "warning", "error"]


@dataclass(frozen=True)
class FcEvent:
    kind: EventKind
    t_s: float
    message: str  # plain words, for the terminal and the /events log
    level: EventLevel = "info"
    fields: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class LinkCounters:
    datagrams_sent: int
    datagrams_received: int
    messages_from_fc: int  # good messages from (system_id, 1)
    messages_foreign: int  # good messages from any other system/component (ignored)
    bad_crc: int
    bad_signature: int  # signed, but not with our key (or replayed / stale timestamp)
    unsigned_rejected: int  # unsigned while we sign
    malformed: int  # bad prefix, length, truncated frame, unknown incompatibility flags
    unknown_message: int  # message ids the ardupilotmega dialect does not know
    invalid_fields: int  # known messages with values we cannot use (NaN, out of range)
    io_errors: int
    reopen_attempts: int
    dropped_writes: int  # messages we could not hand to the connection (device down)


def passphrase_to_key(passphrase: str | bytes) -> bytes:
    """The 32-byte signing key of a passphrase the way MAVProxy makes it: SHA-256 of the passphrase
    (ArduPilot/MAVProxy:MAVProxy/modules/mavproxy_signing.py, passphrase_to_key), so a key set up
    with MAVProxy's `signing setup <passphrase>` matches."""
    data = passphrase.encode("utf-8") if isinstance(passphrase, str) else bytes(passphrase)
    if not data:
        raise ValueError("signing passphrase is empty")
    return hashlib.sha256(data).digest()


def _stream_plan(autopilot: Autopilot, rate_hz: float) -> list[tuple[int, str, float]]:
    """(message id, name, rate Hz) asked for with SET_MESSAGE_INTERVAL."""
    ekf = (
        ("EKF_STATUS_REPORT", mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT)
        if autopilot == "ardupilot"
        else ("ESTIMATOR_STATUS", mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS)
    )
    plan = [
        (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, "GLOBAL_POSITION_INT", rate_hz),
        (mavlink.MAVLINK_MSG_ID_ATTITUDE, "ATTITUDE", rate_hz),
        (mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, "GPS_RAW_INT", min(rate_hz, 5.0)),
        (mavlink.MAVLINK_MSG_ID_SYS_STATUS, "SYS_STATUS", 1.0),
        (mavlink.MAVLINK_MSG_ID_BATTERY_STATUS, "BATTERY_STATUS", 1.0),
        (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, "EXTENDED_SYS_STATE", 2.0),
        (ekf[1], ekf[0], 2.0),
        (mavlink.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT, "POSITION_TARGET_GLOBAL_INT", rate_hz),
        (mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, "POSITION_TARGET_LOCAL_NED", rate_hz),
    ]
    return plan


class _StreamRequester:
    """Asks for each stream in turn, waiting for its COMMAND_ACK (bounded retries)."""

    WATCHED = ("GLOBAL_POSITION_INT", "ATTITUDE", "SYS_STATUS")

    def __init__(self, link: FlightControllerLink, plan: list[tuple[int, str, float]]) -> None:
        self.link = link
        self.plan = plan
        self.index = len(plan) + 1  # idle until restart()
        self.sent_s: float | None = None
        self.attempts = 0
        self.ack_index = 0
        self.accepted: set[str] = set()
        self.refused: dict[str, str] = {}
        self.last_restart_s: float | None = None

    def restart(self, now_s: float) -> None:
        self.index, self.sent_s, self.attempts = 0, None, 0
        self.accepted.clear()
        self.refused.clear()
        self.last_restart_s = now_s

    @property
    def busy(self) -> bool:
        return self.index <= len(self.plan)

    def tick(self, now_s: float) -> None:
        link = self.link
        timings = link.timings
        if not self.busy or not link.link_ok(now_s):
            self._watch(now_s)
            return
        if self.index == len(self.plan):
            # Last: ask once for the EKF origin, which ArduPilot sends only when asked or changed.
            link._send_command(
                mavlink.MAV_CMD_REQUEST_MESSAGE, (float(mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN),)
            )
            self.index += 1
            link._emit(
                "streams_requested",
                now_s,
                f"telemetry streams: {len(self.accepted)} accepted, {len(self.refused)} refused"
                + (f" ({', '.join(sorted(self.refused))})" if self.refused else ""),
                level="info" if not self.refused else "warning",
                accepted=sorted(self.accepted),
                refused=dict(self.refused),
            )
            return
        msg_id, name, rate_hz = self.plan[self.index]
        if self.sent_s is not None:
            ack = link._ack_after(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, self.ack_index)
            if ack is not None:
                result, self.ack_index = ack
                if result == mavlink.MAV_RESULT_ACCEPTED:
                    self.accepted.add(name)
                    self._next()
                    return
                if result in (mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_UNSUPPORTED) or (
                    self.attempts >= timings.stream_attempts
                ):
                    self._refuse(now_s, name, result_name(result))
                    return
                self.sent_s = None  # temporarily rejected / failed: ask again
            elif now_s - self.sent_s >= timings.stream_ack_timeout_s:
                if self.attempts >= timings.stream_attempts:
                    self._refuse(now_s, name, f"no COMMAND_ACK after {self.attempts} requests")
                    return
                self.sent_s = None
            else:
                return
        self.attempts += 1
        self.ack_index = link._ack_index
        interval_us = 1e6 / rate_hz
        link._send_command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (float(msg_id), interval_us))
        self.sent_s = now_s

    def _next(self) -> None:
        self.index += 1
        self.sent_s, self.attempts = None, 0

    def _refuse(self, now_s: float, name: str, why: str) -> None:
        self.refused[name] = why
        self.link._emit(
            "stream_refused",
            now_s,
            f"flight controller did not start {name}: {why}",
            level="warning",
            message_name=name,
            reason=why,
        )
        self._next()

    def _watch(self, now_s: float) -> None:
        """A stream that went silent while the link is up (FC rebooted quickly, stream reset by a
        GCS): ask for all again, at most every STREAM_WATCH_MIN_INTERVAL_S."""
        link = self.link
        if self.busy or not link.link_ok(now_s) or self.last_restart_s is None:
            return
        if now_s - self.last_restart_s < STREAM_WATCH_MIN_INTERVAL_S:
            return
        for name in self.WATCHED:
            if name not in self.accepted:
                continue
            seen = link._last_seen.get(name)
            if seen is None or now_s - seen > STREAM_WATCH_S:
                self.restart(now_s)
                return


class FlightControllerLink:
    """MAVLink 2 link to one flight controller. See the module docstring.

    url: anything pymavlink's mavlink_connection opens ("udpout:127.0.0.1:14550", "udpin:0.0.0.0:14550",
    "tcp:host:5760", "/dev/ttyAMA0" with `baud`), or "serial:///dev/ttyAMA0?baud=921600".
    A malformed URL or signing setup raises ValueError; a device that cannot be opened is not an
    error here: poll() reports it and tries again every second."""

    def __init__(
        self,
        url: str,
        *,
        system_id: int,
        autopilot: Literal["ardupilot", "px4"] = "ardupilot",
        baud: int = 921600,
        signing_key: bytes | None = None,
        signing_unix_time_s: float | None = None,
        now_s: float,
        telemetry_rate_hz: float = 10.0,
        heartbeat_timeout_s: float = 3.0,
        timings: FcTimings | None = None,
    ) -> None:
        if not isinstance(system_id, int) or not 1 <= system_id <= 250:
            raise ValueError(f"flight controller system_id must be an integer 1..250, not {system_id!r}")
        if autopilot not in ("ardupilot", "px4"):
            raise ValueError(f"autopilot must be 'ardupilot' or 'px4', not {autopilot!r}")
        if not (math.isfinite(telemetry_rate_hz) and 0.5 <= telemetry_rate_hz <= 50.0):
            raise ValueError(f"telemetry_rate_hz must be within 0.5..50 Hz, not {telemetry_rate_hz!r}")
        if not (math.isfinite(heartbeat_timeout_s) and heartbeat_timeout_s > HEARTBEAT_INTERVAL_S):
            raise ValueError(
                f"heartbeat_timeout_s must exceed {HEARTBEAT_INTERVAL_S} s, not {heartbeat_timeout_s!r}"
            )
        if signing_key is not None:
            if not isinstance(signing_key, bytes | bytearray) or len(signing_key) != 32:
                raise ValueError("MAVLink signing key must be 32 bytes (see passphrase_to_key)")
            if signing_unix_time_s is None or not math.isfinite(signing_unix_time_s):
                raise ValueError(
                    "MAVLink signing needs signing_unix_time_s (seconds since 1970) for its timestamps"
                )
            if signing_unix_time_s < SIGNING_EPOCH_UNIX_S:
                raise ValueError("signing_unix_time_s is before 2015-01-01, the signing epoch")
        self.url = url
        self.system_id = system_id
        self.autopilot: Autopilot = autopilot
        self.telemetry_rate_hz = telemetry_rate_hz
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.timings = timings or FcTimings()
        self.telemetry = Telemetry()
        self._t0_s = now_s
        self._transport = Transport(
            url, baud=baud, system_id=system_id, component_id=OUR_COMPONENT, now_s=now_s
        )
        self._signing = signing_key is not None
        self._signing_t0_s = now_s
        self._signing_ts0 = 0
        if signing_key is not None:
            assert signing_unix_time_s is not None
            self._signing_ts0 = int((signing_unix_time_s - SIGNING_EPOCH_UNIX_S) * 100_000)
            self._transport.setup_signing(bytes(signing_key), self._signing_ts0)
        self._events: list[FcEvent] = []
        self.on_message: Callable[[str, float, Any], None] | None = None
        self._hook_now_s = now_s
        self._next_heartbeat_s: float | None = None
        self._link_was_ok = False
        self._ever_heard = False
        self._lost_s: float | None = None
        self._autopilot_warned = False
        self._streams = _StreamRequester(self, _stream_plan(autopilot, telemetry_rate_hz))
        self._last_seen: dict[str, float] = {}
        # COMMAND_ACKs: latest per command with a running index, so a machine only takes acks that
        # came after its own request.
        self._ack_index = 0
        self._acks: dict[int, tuple[int, int]] = {}  # command -> (result, index)
        self._statustext_index = 0
        self._statustexts: deque[tuple[int, str]] = deque(maxlen=20)
        self._origin_index = 0
        self._flight_machine: Machine | None = None
        self._origin_machine: EkfOriginMachine | None = None
        self._setpoints = SetpointHistory()
        self._echo: EchoCheck | None = None
        self._counts = dict.fromkeys(
            (
                "from_fc",
                "foreign",
                "bad_crc",
                "bad_signature",
                "unsigned_rejected",
                "malformed",
                "unknown",
                "invalid",
            ),
            0,
        )
        self._prev_mode: str | None = None
        self._prev_armed: bool | None = None
        self._prev_landed: str | None = None
        self._prev_ekf_ready: bool | None = None
        self._prev_origin: tuple[int, int, float] | None = None

    # --- counts --------------------------------------------------------------------------------
    @property
    def datagrams_sent(self) -> int:
        return self._transport.datagrams_sent

    @property
    def datagrams_received(self) -> int:
        return self._transport.datagrams_received

    @property
    def counters(self) -> LinkCounters:
        t, c = self._transport, self._counts
        return LinkCounters(
            datagrams_sent=t.datagrams_sent,
            datagrams_received=t.datagrams_received,
            messages_from_fc=c["from_fc"],
            messages_foreign=c["foreign"],
            bad_crc=c["bad_crc"],
            bad_signature=c["bad_signature"],
            unsigned_rejected=c["unsigned_rejected"],
            malformed=c["malformed"],
            unknown_message=c["unknown"],
            invalid_fields=c["invalid"],
            io_errors=t.io_errors,
            reopen_attempts=t.reopen_attempts,
            dropped_writes=t.dropped_writes,
        )

    @property
    def connected(self) -> bool:
        """The connection (device/socket) is open; says nothing about the FC answering."""
        return self._transport.opened

    # --- the loop ------------------------------------------------------------------------------
    def poll(self, now_s: float) -> list[FcEvent]:
        """Process what has arrived, send what is due; returns the events since the last poll."""
        self._hook_now_s = now_s
        transport = self._transport
        was_open = transport.opened
        transport.maintain(now_s)
        if transport.reopened:
            transport.reopened = False
            self._emit("link_error", now_s, f"{transport.device} reopened", level="info")
        transport.read_available()
        while transport.errors:
            self._emit(
                "link_error", now_s, transport.errors.popleft(), level="warning" if was_open else "debug"
            )
        while transport.inbox:
            self._handle(transport.inbox.popleft(), now_s)
        self._after_messages(now_s)
        if self._signing:
            self._transport.advance_signing_clock(
                self._signing_ts0 + int((now_s - self._signing_t0_s) * 100_000)
            )
        if self._next_heartbeat_s is None or now_s >= self._next_heartbeat_s:
            self._send_heartbeat()
            self._next_heartbeat_s = now_s + HEARTBEAT_INTERVAL_S
        self._streams.tick(now_s)
        for machine in (self._flight_machine, self._origin_machine):
            if machine is not None and machine.op.pending:
                try:
                    machine.tick(now_s)
                except Exception as exc:  # a bug in an operation must not take the link down
                    machine.finish(now_s, False, f"internal error: {exc!r}")
        while transport.errors:
            self._emit("link_error", now_s, transport.errors.popleft(), level="warning")
        events, self._events = self._events, []
        return events

    def set_message_hook(self, hook: Callable[[str, float, Any], None] | None) -> None:
        """hook("rx" | "tx", now_s, message) for every message from the flight controller that
        passed the checks and every message sent (stamped with the last poll's time)."""
        self.on_message = hook
        self._transport.on_send = None if hook is None else (lambda msg: hook("tx", self._hook_now_s, msg))

    def receive_until(self, count: int, timeout_s: float = 2.0) -> None:
        """Block until `count` datagrams have been received in total (lockstep harness); the
        messages are processed by the next poll(). TimeoutError naming this link otherwise.

        The timeout is real time by nature (it bounds a blocking wait on the socket); nothing of
        the link's logic depends on it."""
        deadline = time.monotonic() + timeout_s
        while True:
            self._transport.read_available()
            if self._transport.datagrams_received >= count:
                return
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(
                    f"flight-controller link of system {self.system_id} ({self.url}): "
                    f"{self._transport.datagrams_received} datagrams received, waited for {count} "
                    f"for {timeout_s:.1f} s"
                )
            self._transport.wait_readable(remaining)

    def link_ok(self, now_s: float) -> bool:
        heard = self.telemetry.heard_s
        return heard is not None and now_s - heard <= self.heartbeat_timeout_s

    def close(self) -> None:
        for machine in (self._flight_machine, self._origin_machine):
            if machine is not None and machine.op.pending:
                machine.op.state, machine.op.reason = "failed", "link closed"
        self._transport.close()

    # --- operations ----------------------------------------------------------------------------
    def _start_flight(self, machine: Machine, now_s: float) -> Operation:
        old = self._flight_machine
        if old is not None and old.op.pending:
            old.finish(now_s, False, f"cancelled: replaced by {machine.op.description}")
        self._flight_machine = machine
        machine.tick(now_s)
        return machine.op

    def set_mode(self, mode: str, now_s: float) -> Operation:
        """Request a mode and confirm it from HEARTBEAT (ValueError for a mode name this autopilot
        does not have). For PX4 "OFFBOARD" it first waits for the setpoint stream (see
        offboard_stream_ready)."""
        name = normalize_mode(self.autopilot, mode)
        op = Operation("set_mode", f"set mode {name}", now_s)
        return self._start_flight(SetModeMachine(self, op, name), now_s)

    def takeoff(self, alt_rel_m: float, now_s: float) -> Operation:
        if not (math.isfinite(alt_rel_m) and 0.5 <= alt_rel_m <= 500.0):
            raise ValueError(f"takeoff altitude must be 0.5..500 m above home, not {alt_rel_m!r}")
        op = Operation("takeoff", f"takeoff to {alt_rel_m:.1f} m", now_s)
        return self._start_flight(TakeoffMachine(self, op, float(alt_rel_m)), now_s)

    def land(self, now_s: float) -> Operation:
        op = Operation("land", "land", now_s)
        return self._start_flight(LandMachine(self, op), now_s)

    def set_ekf_origin(self, lat_e7: int, lon_e7: int, alt_amsl_m: float, now_s: float) -> Operation:
        _check_lat_lon(lat_e7, lon_e7)
        if not math.isfinite(alt_amsl_m):
            raise ValueError("EKF origin altitude must be a finite number of metres")
        old = self._origin_machine
        op = Operation("set_ekf_origin", f"set EKF origin {lat_e7 * 1e-7:.7f}, {lon_e7 * 1e-7:.7f}", now_s)
        if old is not None and old.op.pending:
            old.finish(now_s, False, "cancelled: replaced by a new origin")
        self._origin_machine = EkfOriginMachine(self, op, int(lat_e7), int(lon_e7), float(alt_amsl_m))
        self._origin_machine.tick(now_s)
        return op

    # --- setpoints and external navigation -----------------------------------------------------
    def send_setpoint(
        self,
        now_s: float,
        lat_e7: int,
        lon_e7: int,
        alt_rel_m: float,
        vel_ned_mps: Sequence[float] | None,
        yaw_rad: float | None = None,
    ) -> None:
        """SET_POSITION_TARGET_GLOBAL_INT in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: position and
        velocity (type_mask 3520) or position only (3576, to hold); yaw cleared from the mask when
        given. ValueError for values that must never reach a flight controller (NaN, out of range)."""
        _check_lat_lon(lat_e7, lon_e7)
        if not math.isfinite(alt_rel_m):
            raise ValueError("setpoint altitude must be finite")
        vel: tuple[float, float, float] | None = None
        if vel_ned_mps is not None:
            if len(vel_ned_mps) != 3 or not all(math.isfinite(v) for v in vel_ned_mps):
                raise ValueError(f"setpoint velocity must be 3 finite numbers, not {vel_ned_mps!r}")
            if max(abs(v) for v in vel_ned_mps) > 100.0:
                raise ValueError(f"setpoint velocity {vel_ned_mps!r} m/s is beyond any copter")
            vel = (float(vel_ned_mps[0]), float(vel_ned_mps[1]), float(vel_ned_mps[2]))
        if yaw_rad is not None and not math.isfinite(yaw_rad):
            raise ValueError("setpoint yaw must be finite")
        mask = type_mask_for(vel is not None, yaw_rad is not None)
        vx, vy, vz = vel if vel is not None else (0.0, 0.0, 0.0)
        msg = mavlink.MAVLink_set_position_target_global_int_message(
            self._time_boot_ms(now_s),
            self.system_id,
            FC_COMPONENT,
            FRAME_GLOBAL_RELATIVE_ALT_INT,
            mask,
            int(lat_e7),
            int(lon_e7),
            float(alt_rel_m),
            vx,
            vy,
            vz,
            0.0,
            0.0,
            0.0,
            float(yaw_rad) if yaw_rad is not None else 0.0,
            0.0,
        )
        self._transport.send(msg)
        self._setpoints.add(
            SetpointRecord(now_s, int(lat_e7), int(lon_e7), float(alt_rel_m), vel, mask),
            self.timings.offboard_stream_gap_s,
        )

    @property
    def last_setpoint(self) -> SetpointRecord | None:
        return self._setpoints.last

    def offboard_stream_ready(self, now_s: float) -> bool:
        """True once setpoints have streamed without a gap > offboard_stream_gap_s for
        offboard_stream_min_s: what PX4 needs before it accepts (and stays in) Offboard."""
        duration = self._setpoints.stream_duration_s(now_s, self.timings.offboard_stream_gap_s)
        return duration >= self.timings.offboard_stream_min_s

    def setpoint_status(self, now_s: float) -> SetpointStatus:
        """Whether the flight controller follows our setpoints, judged from its echo."""
        last = self._setpoints.last
        if last is None:
            return SetpointStatus(False, "no setpoint sent yet")
        if not self.link_ok(now_s):
            return SetpointStatus(False, "no heartbeat from the flight controller")
        wanted = CONTROL_MODE[self.autopilot]
        mode = self.telemetry.mode
        if mode != wanted:
            why = (
                "ArduPilot ignores position targets outside GUIDED"
                if self.autopilot == "ardupilot"
                else ("PX4 follows setpoints only in OFFBOARD")
            )
            return SetpointStatus(False, f"flight controller is in {mode}, not {wanted}: {why}")
        echo = self._echo
        first = self._setpoints.first_s
        if echo is None or first is None or echo.t_s < first:
            return SetpointStatus(False, "no POSITION_TARGET echo received since the first setpoint")
        age = now_s - echo.t_s
        timeout = max(self.timings.echo_timeout_s, 5.0 / self.telemetry_rate_hz)
        if age > timeout:
            return SetpointStatus(
                False,
                f"no POSITION_TARGET echo for {age:.1f} s",
                age,
                echo.horizontal_error_m,
                echo.vertical_error_m,
            )
        return SetpointStatus(
            bool(echo.matched), echo.reason, age, echo.horizontal_error_m, echo.vertical_error_m
        )

    def send_external_nav(
        self,
        now_s: float,
        position_ned_m: Sequence[float],
        velocity_ned_mps: Sequence[float] | None,
        quality_pct: int,
        reset_counter: int,
        *,
        heading_deg: float | None = None,
    ) -> None:
        """Our position (north-east-down metres from the EKF origin set with set_ekf_origin) as
        external navigation, at whatever rate the daemon calls this (ArduPilot wants >= 4 Hz).

        ArduPilot takes ODOMETRY only with frame_id MAV_FRAME_LOCAL_FRD and child_frame_id
        MAV_FRAME_BODY_FRD, positions north-east-down, the velocity in the body frame it rotates
        with the message's quaternion, pose covariance NaN = unknown (then its VISO_POS_M_NSE
        applies) (ArduPilot/ardupilot:libraries/GCS_MAVLink/GCS_Common.cpp, handle_odometry). We
        have no attitude of our own: the quaternion is the heading given, else the FC's own
        ATTITUDE (so set EK3_SRC1_YAW to the compass, not ExtNav). Without a velocity ArduPilot gets
        VISION_POSITION_ESTIMATE instead, so no NaN velocity reaches its EKF. PX4 gets ODOMETRY in
        MAV_FRAME_LOCAL_NED with NED velocity (NaN when unknown, which PX4 checks for)."""
        if len(position_ned_m) != 3 or not all(math.isfinite(p) for p in position_ned_m):
            raise ValueError(f"external-nav position must be 3 finite numbers, not {position_ned_m!r}")
        if velocity_ned_mps is not None and (
            len(velocity_ned_mps) != 3 or not all(math.isfinite(v) for v in velocity_ned_mps)
        ):
            raise ValueError(
                f"external-nav velocity must be 3 finite numbers or None, not {velocity_ned_mps!r}"
            )
        if not -1 <= int(quality_pct) <= 100:
            raise ValueError(f"external-nav quality must be -1..100 %, not {quality_pct!r}")
        tel = self.telemetry
        if heading_deg is not None:
            if not math.isfinite(heading_deg):
                raise ValueError("external-nav heading must be finite")
            roll, pitch, yaw = 0.0, 0.0, math.radians(heading_deg)
        elif tel.yaw_rad is not None:
            roll, pitch, yaw = tel.roll_rad or 0.0, tel.pitch_rad or 0.0, tel.yaw_rad
        else:
            roll = pitch = yaw = 0.0
        q = quaternion_from_euler(roll, pitch, yaw)
        x, y, z = (float(p) for p in position_ned_m)
        time_usec = self._time_usec(now_s)
        nan = float("nan")
        unknown_cov = [nan] + [0.0] * 20
        counter = int(reset_counter) % 256
        if self.autopilot == "ardupilot" and velocity_ned_mps is None:
            msg: Any = mavlink.MAVLink_vision_position_estimate_message(
                time_usec, x, y, z, roll, pitch, yaw, unknown_cov, counter
            )
        else:
            if self.autopilot == "ardupilot":
                # ArduPilot takes ODOMETRY only as LOCAL_FRD with the velocity in BODY_FRD
                assert velocity_ned_mps is not None
                frame, child = mavlink.MAV_FRAME_LOCAL_FRD, mavlink.MAV_FRAME_BODY_FRD
                v = rotate_ned_to_body(q, [float(c) for c in velocity_ned_mps])
            else:
                frame = child = mavlink.MAV_FRAME_LOCAL_NED
                v = [float(c) for c in velocity_ned_mps] if velocity_ned_mps is not None else [nan, nan, nan]
            msg = mavlink.MAVLink_odometry_message(
                time_usec, frame, child, x, y, z, list(q), v[0], v[1], v[2], nan, nan, nan,
                unknown_cov, unknown_cov, counter, mavlink.MAV_ESTIMATOR_TYPE_VISION, int(quality_pct))
        self._transport.send(msg)

    # --- internals used by the operation machines ----------------------------------------------
    def _emit(
        self, kind: EventKind, now_s: float, message: str, level: EventLevel = "info", **fields: Any
    ) -> None:
        self._events.append(FcEvent(kind, now_s, message, level, fields))

    def _time_boot_ms(self, now_s: float) -> int:
        return int(max(now_s - self._t0_s, 0.0) * 1000) & 0xFFFFFFFF

    def _time_usec(self, now_s: float) -> int:
        return int(max(now_s - self._t0_s, 0.0) * 1e6) + 1

    def _send_heartbeat(self) -> None:
        self._transport.send(
            mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                mavlink.MAV_AUTOPILOT_INVALID,
                0,
                0,
                mavlink.MAV_STATE_ACTIVE,
                3,
            )
        )

    def _send_command(self, command: int, params: Sequence[float]) -> None:
        p = [*params, *[0.0] * (7 - len(params))]
        self._transport.send(
            mavlink.MAVLink_command_long_message(self.system_id, FC_COMPONENT, command, 0, *p)
        )

    def _send_set_mode(self, mode: str) -> None:
        self._send_command(mavlink.MAV_CMD_DO_SET_MODE, set_mode_params(self.autopilot, mode))

    def _send_origin(self, lat_e7: int, lon_e7: int, alt_amsl_m: float) -> None:
        self._transport.send(
            mavlink.MAVLink_set_gps_global_origin_message(
                self.system_id, lat_e7, lon_e7, round(alt_amsl_m * 1000.0), 0
            )
        )
        # ArduPilot answers SET_GPS_GLOBAL_ORIGIN with nothing; ask for the origin it now has.
        self._send_command(
            mavlink.MAV_CMD_REQUEST_MESSAGE, (float(mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN),)
        )

    def _ack_after(self, command: int, index: int) -> tuple[int, int] | None:
        ack = self._acks.get(command)
        if ack is None or ack[1] <= index:
            return None
        return ack

    def _statustexts_after(self, index: int) -> list[str]:
        return [text for i, text in self._statustexts if i > index]

    def _origin_after(self, index: int) -> tuple[tuple[int, int, float], int] | None:
        if self.telemetry.ekf_origin is None or self._origin_index <= index:
            return None
        return self.telemetry.ekf_origin, self._origin_index

    # --- message handling ----------------------------------------------------------------------
    def _handle(self, msg: Any, now_s: float) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self._count_bad(msg)
            return
        if kind.startswith("UNKNOWN_"):
            self._counts["unknown"] += 1
            return
        if (msg.get_srcSystem(), msg.get_srcComponent()) != (self.system_id, FC_COMPONENT):
            self._counts["foreign"] += 1
            return
        if self.on_message is not None:
            self.on_message("rx", now_s, msg)
        try:
            self._handle_fc(msg, kind, now_s)
        except TelemetryRejectedError:
            self._counts["invalid"] += 1
        except (AttributeError, TypeError, ValueError, OverflowError):  # a field missing or of a wrong type
            self._counts["invalid"] += 1

    def _count_bad(self, msg: Any) -> None:
        reason = str(getattr(msg, "reason", ""))
        data = bytes(getattr(msg, "data", b""))
        if "signature" in reason.lower():
            signed = (
                len(data) > 2
                and data[0] == mavlink.PROTOCOL_MARKER_V2
                and data[2] & mavlink.MAVLINK_IFLAG_SIGNED
            )
            self._counts["bad_signature" if signed else "unsigned_rejected"] += 1
        elif "crc" in reason.lower():
            self._counts["bad_crc"] += 1
        else:
            self._counts["malformed"] += 1

    def _handle_fc(self, msg: Any, kind: str, now_s: float) -> None:
        tel = self.telemetry
        if kind == "HEARTBEAT" and msg.type in (mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER):
            self._counts["foreign"] += 1  # a GCS or companion speaking as component 1: not the FC
            return
        used = apply_message(tel, msg, now_s, self.autopilot)
        self._counts["from_fc"] += 1
        if used is not None:
            self._last_seen[used] = now_s
        if kind == "HEARTBEAT":
            self._on_heartbeat(msg, now_s)
        elif kind == "COMMAND_ACK":
            self._on_ack(msg, now_s)
        elif kind == "STATUSTEXT":
            self._statustext_index += 1
            self._statustexts.append((self._statustext_index, tel.statustext or ""))
            severity = int(msg.severity)
            level: EventLevel = "error" if severity <= 3 else "warning" if severity == 4 else "info"
            self._emit(
                "statustext",
                now_s,
                f"flight controller: {tel.statustext}",
                level=level,
                severity=severity,
                text=tel.statustext,
            )
        elif kind == "GPS_GLOBAL_ORIGIN":
            self._origin_index += 1
        elif kind == "POSITION_TARGET_GLOBAL_INT":
            self._echo = check_global_echo(self._setpoints, now_s, msg, tel.home_alt_amsl_m)
        elif kind == "POSITION_TARGET_LOCAL_NED":
            check = check_local_echo(self._setpoints, now_s, msg, tel.ekf_origin, tel.home_alt_amsl_m)
            if check.matched is not None or self._echo is None or now_s - self._echo.t_s > 1.0:
                self._echo = check

    def _on_heartbeat(self, msg: Any, now_s: float) -> None:
        tel = self.telemetry
        reported = autopilot_of_heartbeat(int(msg.autopilot))
        tel.autopilot = reported or f"autopilot {msg.autopilot}"
        if reported is not None and reported != self.autopilot and not self._autopilot_warned:
            self._autopilot_warned = True
            self._emit(
                "autopilot_mismatch",
                now_s,
                f"configured for {self.autopilot} but the flight controller says it is {reported}: "
                f'modes will be wrong; set autopilot = "{reported}"',
                level="error",
            )
        if not self._ever_heard:
            self._ever_heard = True
            self._emit(
                "link_up", now_s, f"flight controller heard (system {self.system_id}, {tel.autopilot})"
            )
            self._streams.restart(now_s)
        elif not self._link_was_ok:
            lost_for = now_s - self._lost_s if self._lost_s is not None else 0.0
            self._emit(
                "link_regained",
                now_s,
                f"flight controller heard again after {lost_for:.1f} s",
                lost_s=lost_for,
            )
            self._streams.restart(now_s)
        self._link_was_ok = True
        if tel.mode != self._prev_mode:
            if self._prev_mode is not None:
                self._emit(
                    "mode_changed",
                    now_s,
                    f"mode {self._prev_mode} -> {tel.mode}",
                    mode=tel.mode,
                    previous=self._prev_mode,
                )
            else:
                self._emit("mode_changed", now_s, f"mode {tel.mode}", mode=tel.mode, previous=None)
            self._prev_mode = tel.mode
        if tel.armed != self._prev_armed:
            if self._prev_armed is not None or tel.armed:
                self._emit(
                    "armed" if tel.armed else "disarmed",
                    now_s,
                    "armed" if tel.armed else "disarmed",
                    level="warning" if tel.armed else "info",
                )
            self._prev_armed = tel.armed
        for machine in (self._flight_machine, self._origin_machine):
            if machine is not None and machine.op.pending:
                machine.on_heartbeat(now_s)

    def _on_ack(self, msg: Any, now_s: float) -> None:
        target_system = getattr(msg, "target_system", 0)
        target_component = getattr(msg, "target_component", 0)
        if target_system not in (0, self.system_id) or target_component not in (0, OUR_COMPONENT):
            return  # an answer to someone else's command (a GCS on the same link)
        command, result = int(msg.command), int(msg.result)
        self._ack_index += 1
        self._acks[command] = (result, self._ack_index)
        ok = result in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS)
        name = mavlink.enums["MAV_CMD"][command].name if command in mavlink.enums["MAV_CMD"] else str(command)
        self._emit(
            "command_ack",
            now_s,
            f"{name}: {result_name(result)}",
            level="debug" if ok else "warning",
            command=command,
            result=result,
        )

    def _after_messages(self, now_s: float) -> None:
        tel = self.telemetry
        refresh_ekf_ready(tel, now_s, estimator_status=self.autopilot == "px4")
        if tel.ekf_ready != self._prev_ekf_ready:
            if tel.ekf_ready:
                self._emit("ekf_ready", now_s, "EKF ready for position flight")
            elif self._prev_ekf_ready:
                self._emit("ekf_not_ready", now_s, tel.ekf_not_ready_reason, level="warning")
            self._prev_ekf_ready = tel.ekf_ready
        if tel.landed_state != self._prev_landed:
            if self._prev_landed is not None:
                self._emit("landed_state", now_s, f"landed state {tel.landed_state}", state=tel.landed_state)
            self._prev_landed = tel.landed_state
        if tel.ekf_origin != self._prev_origin and tel.ekf_origin is not None:
            lat, lon, alt = tel.ekf_origin
            self._emit(
                "ekf_origin",
                now_s,
                f"EKF origin {lat * 1e-7:.7f}, {lon * 1e-7:.7f}, {alt:.2f} m",
                lat_e7=lat,
                lon_e7=lon,
                alt_amsl_m=alt,
            )
            self._prev_origin = tel.ekf_origin
        if self._link_was_ok and not self.link_ok(now_s):
            self._link_was_ok = False
            self._lost_s = tel.heard_s
            silent = now_s - tel.heard_s if tel.heard_s is not None else 0.0
            # A flight controller that reboots starts its signing stream afresh: let it in as a new
            # stream (still within a minute of our clock) instead of refusing its "old" timestamps.
            self._transport.parser.signing.stream_timestamps.clear()
            self._emit(
                "link_lost",
                now_s,
                f"no heartbeat from the flight controller for {silent:.1f} s",
                level="error",
                silent_s=silent,
            )


def _check_lat_lon(lat_e7: int, lon_e7: int) -> None:
    if not isinstance(lat_e7, numbers.Integral) or not isinstance(lon_e7, numbers.Integral):
        raise ValueError(f"lat_e7/lon_e7 must be integers (degrees x 1e7), not {lat_e7!r}, {lon_e7!r}")
    if not (-900_000_000 <= lat_e7 <= 900_000_000 and -1_800_000_000 <= lon_e7 <= 1_800_000_000):
        raise ValueError(f"lat_e7/lon_e7 {lat_e7}, {lon_e7} out of range")
    if lat_e7 == 0 and lon_e7 == 0:
        raise ValueError("lat_e7/lon_e7 0,0 is what a flight controller without position sends; refusing it")
