"""A small scripted flight controller for the FlightControllerLink tests: raw pymavlink (MAVLink 2,
ardupilotmega) on a loopback UDP socket, answering like ArduPilot Copter where the tests need it.
Tests change its state and its command handlers directly to script a situation.

Like the simulated vehicles of hil/, it answers to the address of the last datagram it received and
counts datagrams, so `Lockstep` steps link and vehicle without depending on UDP timing."""

from __future__ import annotations

import math
import select
import socket
import time
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from uwbswarm.daemon.flight_controller import FlightControllerLink
from uwbswarm.daemon.mavlink_modes import encode_custom_mode

HOME_LAT_E7 = 473_977_420
HOME_LON_E7 = 85_455_940
HOME_ALT_AMSL_M = 488.0
EKF_GOOD = 0x33F  # what the observed SITL reported once it accepted NAV_TAKEOFF
EKF_NO_GPS = 0xA7  # attitude, velocities, constant-position mode: no position yet


class FakeVehicle:
    def __init__(
        self,
        *,
        system_id: int = 1,
        autopilot: str = "ardupilot",
        signing_key: bytes | None = None,
        signing_unix_time_s: float = 1.8e9,
    ) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.system_id = system_id
        self.autopilot = autopilot
        self.mav = mavlink.MAVLink(self, srcSystem=system_id, srcComponent=1)
        self.mav.robust_parsing = True
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = int((signing_unix_time_s - 1_420_070_400) * 100_000)
        self.peer: tuple[str, int] | None = None
        self.datagrams_sent = 0
        self.datagrams_received = 0
        self.inbox: list[Any] = []
        self.received: list[tuple[float, Any]] = []  # (t, message) of everything decoded from the link
        self.bad: list[Any] = []
        # state
        self.mode = "STABILIZE" if autopilot == "ardupilot" else "POSCTL"
        self.armed = False
        self.armable = True
        self.prearm_text = "PreArm: Need Position Estimate"
        self.heartbeat_on = True
        self.telemetry_on = True
        self.echo_on = True
        self.echo_offset_e7 = 0  # scripted disagreement between our setpoint and the FC's target
        self.ekf_flags = EKF_GOOD
        self.has_position = True
        self.lat_e7, self.lon_e7 = HOME_LAT_E7, HOME_LON_E7
        self.alt_rel_m = 0.0
        self.climb_target_m: float | None = None
        self.landed_state = mavlink.MAV_LANDED_STATE_ON_GROUND
        self.origin: tuple[int, int, int] | None = None  # lat_e7, lon_e7, alt_mm
        self.target: Any = None  # last SET_POSITION_TARGET_GLOBAL_INT accepted in GUIDED
        self.next_heartbeat_s = 0.0
        self.now_s = 0.0
        self.signing_clock: Callable[[float], int] | None = None  # scripted signing timestamps
        self.handlers: dict[int, Callable[[Any, float], int | None]] = {
            mavlink.MAV_CMD_DO_SET_MODE: self._set_mode,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._arm,
            mavlink.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: lambda m, t: mavlink.MAV_RESULT_ACCEPTED,
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._request_message,
        }

    # --- transport -----------------------------------------------------------------------------
    def write(self, buf: bytes) -> None:
        if self.peer is not None:
            self.sock.sendto(bytes(buf), self.peer)
            self.datagrams_sent += 1

    def send_raw(self, data: bytes) -> None:
        assert self.peer is not None
        self.sock.sendto(data, self.peer)
        self.datagrams_sent += 1

    def _read(self) -> None:
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except BlockingIOError:
                return
            self.peer = addr
            self.datagrams_received += 1
            for msg in self.mav.parse_buffer(data) or []:
                if msg.get_type() == "BAD_DATA":
                    self.bad.append(msg)
                else:
                    self.inbox.append(msg)

    def receive_until(self, count: int, timeout_s: float = 2.0) -> None:
        deadline = time.monotonic() + timeout_s
        while True:
            self._read()
            if self.datagrams_received >= count:
                return
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f"fake vehicle: {self.datagrams_received} of {count} datagrams")
            select.select([self.sock], [], [], remaining)

    def close(self) -> None:
        self.sock.close()

    # --- queries for assertions ----------------------------------------------------------------
    def messages(self, kind: str) -> list[Any]:
        return [m for _, m in self.received if m.get_type() == kind]

    def commands(self, command: int) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in self.received if m.get_type() == "COMMAND_LONG" and m.command == command]

    # --- behaviour -----------------------------------------------------------------------------
    def custom_mode(self) -> int:
        return encode_custom_mode(self.autopilot, self.mode)  # type: ignore[arg-type]

    def ack(self, command: int, result: int) -> None:
        self.mav.command_ack_send(command, result, 0, 0, self.system_id, 191)

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_CRITICAL) -> None:
        self.mav.statustext_send(severity, text.encode())

    def _set_mode(self, msg: Any, now_s: float) -> int:
        if self.autopilot == "ardupilot":
            self.mode = {v: k for k, v in _ardupilot_modes().items()}[int(msg.param2)]
        else:
            self.mode = _px4_name(int(msg.param2), int(msg.param3))
        return mavlink.MAV_RESULT_ACCEPTED

    def _arm(self, msg: Any, now_s: float) -> int:
        if msg.param1 == 1 and not self.armable:
            self.statustext(self.prearm_text)
            return mavlink.MAV_RESULT_FAILED
        self.armed = msg.param1 == 1
        return mavlink.MAV_RESULT_ACCEPTED

    def ekf_ready(self) -> bool:
        return self.ekf_flags == EKF_GOOD and self.has_position

    def _takeoff(self, msg: Any, now_s: float) -> int:
        if not (self.armed and self.ekf_ready() and self.mode in ("GUIDED", "AUTO.LOITER", "POSCTL")):
            return mavlink.MAV_RESULT_FAILED
        self.climb_target_m = (
            float(msg.param7) if self.autopilot == "ardupilot" else (float(msg.param7) - HOME_ALT_AMSL_M)
        )
        self.landed_state = mavlink.MAV_LANDED_STATE_TAKEOFF
        if self.autopilot == "px4":
            self.mode = "AUTO.TAKEOFF"  # PX4 flies NAV_TAKEOFF in its own mode
        return mavlink.MAV_RESULT_ACCEPTED

    def _request_message(self, msg: Any, now_s: float) -> int:
        if int(msg.param1) == mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
            if self.origin is None:
                return mavlink.MAV_RESULT_FAILED
            self.mav.gps_global_origin_send(*self.origin, 0)
        return mavlink.MAV_RESULT_ACCEPTED

    def step(self, now_s: float) -> None:
        dt = now_s - self.now_s
        self.now_s = now_s
        if self.signing_clock is not None:  # (pymavlink raises ours to every timestamp it receives)
            self.mav.signing.timestamp = self.signing_clock(now_s)
        inbox, self.inbox = self.inbox, []
        for msg in inbox:
            self.received.append((now_s, msg))
            kind = msg.get_type()
            if kind == "COMMAND_LONG":
                handler = self.handlers.get(int(msg.command))
                result = handler(msg, now_s) if handler else mavlink.MAV_RESULT_UNSUPPORTED
                if result is not None:
                    self.ack(int(msg.command), result)
            elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
                if self.mode in ("GUIDED", "OFFBOARD"):
                    self.target = msg
            elif kind == "SET_GPS_GLOBAL_ORIGIN" and self.origin is None:  # ArduPilot keeps the first
                self.origin = (int(msg.latitude), int(msg.longitude), int(msg.altitude))
        # physics, crude: climb/descend at 2 m/s
        if self.climb_target_m is not None and self.armed:
            self.alt_rel_m = min(self.climb_target_m, self.alt_rel_m + 2.0 * dt)
            if self.alt_rel_m >= self.climb_target_m - 0.1:
                self.landed_state = mavlink.MAV_LANDED_STATE_IN_AIR
                if self.mode == "AUTO.TAKEOFF":
                    self.mode = "AUTO.LOITER"
        if self.mode in ("LAND", "AUTO.LAND") and self.alt_rel_m > 0:
            self.climb_target_m = None
            self.landed_state = mavlink.MAV_LANDED_STATE_LANDING
            self.alt_rel_m = max(0.0, self.alt_rel_m - 2.0 * dt)
            if self.alt_rel_m == 0.0:
                self.landed_state = mavlink.MAV_LANDED_STATE_ON_GROUND
                self.armed = False
        if self.heartbeat_on and now_s >= self.next_heartbeat_s:
            self.next_heartbeat_s = now_s + 1.0
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
                mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
            )
            autopilot = (
                mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
                if self.autopilot == "ardupilot"
                else mavlink.MAV_AUTOPILOT_PX4
            )
            self.mav.heartbeat_send(
                mavlink.MAV_TYPE_QUADROTOR, autopilot, base, self.custom_mode(), mavlink.MAV_STATE_ACTIVE
            )
        if self.telemetry_on:
            self.send_telemetry(now_s)
        if self.echo_on and self.target is not None and self.mode in ("GUIDED", "OFFBOARD"):
            self.send_echo(now_s)

    def send_telemetry(self, now_s: float) -> None:
        ms = int(now_s * 1000)
        if self.has_position:
            lat, lon = self.lat_e7, self.lon_e7
            alt = round((HOME_ALT_AMSL_M + self.alt_rel_m) * 1000)
        else:
            lat = lon = 0
            alt = 0
        self.mav.global_position_int_send(ms, lat, lon, alt, round(self.alt_rel_m * 1000), 0, 0, 0, 9000)
        self.mav.attitude_send(ms, 0.01, -0.02, math.radians(90.0), 0.0, 0.0, 0.0)
        if self.autopilot == "ardupilot":
            self.mav.ekf_status_report_send(self.ekf_flags, 0.1, 0.1, 0.1, 0.1, 0.1)
        else:
            self.mav.estimator_status_send(ms * 1000, self.ekf_flags & 0x3FF, 0, 0, 0, 0, 0, 0, 0, 0)
        self.mav.extended_sys_state_send(0, self.landed_state)

    def send_echo(self, now_s: float) -> None:
        t = self.target
        ms = int(now_s * 1000)
        if t.type_mask & 0b111000 == 0b111000:  # position only: global echo, AMSL, like ArduPilot
            self.mav.position_target_global_int_send(
                ms,
                mavlink.MAV_FRAME_GLOBAL,
                0xFDF8,
                t.lat_int + self.echo_offset_e7,
                t.lon_int,
                t.alt + HOME_ALT_AMSL_M,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
            )
        elif self.origin is not None:  # position + velocity: local echo from the EKF origin
            lat0, lon0, alt0_mm = self.origin
            north = math.radians((t.lat_int - lat0) * 1e-7) * 6_378_137.0
            east = math.radians((t.lon_int - lon0) * 1e-7) * 6_378_137.0 * math.cos(math.radians(lat0 * 1e-7))
            down = alt0_mm / 1000.0 - (t.alt + HOME_ALT_AMSL_M)
            self.mav.position_target_local_ned_send(
                ms, mavlink.MAV_FRAME_LOCAL_NED, 0x0C00, north, east, down, t.vx, t.vy, t.vz, 0, 0, 0, 0, 0
            )


def _ardupilot_modes() -> dict[str, int]:
    from uwbswarm.daemon.mavlink_modes import ARDUPILOT_COPTER_MODES

    return ARDUPILOT_COPTER_MODES


def _px4_name(main: int, sub: int) -> str:
    from uwbswarm.daemon.mavlink_modes import PX4_MODES

    for name, value in PX4_MODES.items():
        if value == (main, sub):
            return name
    raise KeyError((main, sub))


class Lockstep:
    """Steps a link and a fake vehicle on a virtual clock, as the closed-loop harness does."""

    def __init__(
        self, link: FlightControllerLink, vehicle: FakeVehicle, t0_s: float = 0.0, dt_s: float = 0.1
    ):
        self.link = link
        self.vehicle = vehicle
        self.t_s = t0_s
        self.dt_s = dt_s
        self.ticks = 0
        self.t0_s = t0_s
        self.events: list[Any] = []

    def step(self) -> list[Any]:
        self.ticks += 1
        self.t_s = self.t0_s + self.ticks * self.dt_s
        events = self.link.poll(self.t_s)
        self.events.extend(events)
        self.vehicle.receive_until(self.link.datagrams_sent)
        self.vehicle.step(self.t_s)
        self.link.receive_until(self.vehicle.datagrams_sent)
        return events

    def run(self, duration_s: float, until: Callable[[], bool] | None = None) -> bool:
        end = self.t_s + duration_s
        while self.t_s < end - 1e-9:
            self.step()
            if until is not None and until():
                return True
        return until is None

    def kinds(self) -> list[str]:
        return [e.kind for e in self.events]


def make_link(vehicle: FakeVehicle, **kwargs: Any) -> FlightControllerLink:
    kwargs.setdefault("system_id", vehicle.system_id)
    kwargs.setdefault("autopilot", vehicle.autopilot)
    return FlightControllerLink(f"udpout:127.0.0.1:{vehicle.port}", now_s=0.0, **kwargs)
