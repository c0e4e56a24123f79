"""A bare ground-station end for the simulated vehicles: a pymavlink udpout connection, forced to
MAVLink 2 with the ardupilotmega dialect, with its datagrams counted both ways so tests (and a
lockstep harness) can wait for exactly what the vehicle sent. Tests drive vehicles through it as
a companion computer would; it is not the daemon's flight-controller link.
"""

from __future__ import annotations

import select
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .link import SIGNING_EPOCH_UNIX_S


class GroundClient:
    def __init__(self, port: int, *, system_id: int = 255, component_id: int = 190,
                 signing_key: bytes | None = None, signing_unix_time_s: float = 1.8e9,
                 host: str = "127.0.0.1") -> None:
        # no dialect= here: that would switch pymavlink's process-wide dialect (v1 or v2 by the
        # MAVLINK20 variable) under whoever else uses mavutil in this process
        self.conn = mavutil.mavlink_connection(f"udpout:{host}:{port}", source_system=system_id,
                                               source_component=component_id)
        # MAVLink 2 and ardupilotmega whatever the environment says: our own parser/packer
        self.conn.mav = mavlink.MAVLink(self.conn, srcSystem=system_id, srcComponent=component_id)
        self.conn.mav.robust_parsing = True
        self.mav: mavlink.MAVLink = self.conn.mav
        self._signing_unix_time_s = signing_unix_time_s
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True,
                                    initial_timestamp=self._timestamp(0.0))
        self.datagrams_sent = 0
        self.datagrams_received = 0
        self.messages: list[tuple[float, Any]] = []   # (time of the read, message)
        self.bad: list[Any] = []

    def _timestamp(self, now_s: float) -> int:
        return int((self._signing_unix_time_s + now_s - SIGNING_EPOCH_UNIX_S) * 100_000)

    def send(self, msg: Any, now_s: float | None = None) -> None:
        if now_s is not None and self.mav.signing.secret_key is not None:
            self.mav.signing.timestamp = max(self.mav.signing.timestamp, self._timestamp(now_s))
        self.mav.send(msg)
        self.datagrams_sent += 1

    def send_raw(self, data: bytes) -> None:
        self.conn.write(data)
        self.datagrams_sent += 1

    def _read_one(self, now_s: float) -> None:
        data = self.conn.recv()
        if not data:
            return
        self.datagrams_received += 1
        chunk: bytes = data
        while True:
            msg = self.mav.parse_char(chunk)
            chunk = b""
            if msg is None:
                break
            if isinstance(msg, mavlink.MAVLink_bad_data):
                self.bad.append(msg)
            else:
                self.messages.append((now_s, msg))

    def receive_until(self, count: int, now_s: float, timeout_s: float = 2.0) -> None:
        """Read until `count` datagrams have arrived in total (the vehicle's datagrams_sent)."""
        while self.datagrams_received < count:
            ready, _, _ = select.select([self.conn.port], [], [], timeout_s)
            if not ready:
                raise TimeoutError(f"ground client: {self.datagrams_received} of {count} datagrams after "
                                   f"{timeout_s} s")
            self._read_one(now_s)

    def of_type(self, kind: str, since_s: float = float("-inf")) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in self.messages if m.get_type() == kind and t >= since_s]

    def last(self, kind: str) -> Any:
        found = [m for _, m in self.messages if m.get_type() == kind]
        return found[-1] if found else None

    def command_long(self, target_system: int, command: int, *params: float,
                     now_s: float | None = None) -> None:
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(target_system, 1, command, 0, *p), now_s)

    def close(self) -> None:
        self.conn.close()


class Lockstep:
    """One vehicle and one client on a shared virtual clock, as the closed-loop harness runs them:
    at each tick the client sends (the `each` callback), the vehicle receives exactly that and
    steps, then the client reads exactly what the vehicle sent."""

    def __init__(self, vehicle: Any, client: GroundClient, *, dt_s: float = 0.05, t0_s: float = 0.0) -> None:
        self.vehicle = vehicle
        self.client = client
        self.dt_s = dt_s
        self.k = 0
        self.t0_s = t0_s

    @property
    def t(self) -> float:
        return self.t0_s + self.k * self.dt_s

    def tick(self) -> None:
        t = self.t
        self.vehicle.receive_until(self.client.datagrams_sent)
        self.vehicle.step(t)
        self.client.receive_until(self.vehicle.datagrams_sent, t)
        self.k += 1

    def run_until(self, t_end_s: float, each: Any = None) -> None:
        """Ticks up to and including t_end_s; each(t) runs before every tick."""
        while self.t <= t_end_s + 1e-9:
            if each is not None:
                each(self.t)
            self.tick()
