"""Serial and TCP flight-controller links: a device that disappears is reopened every second and
poll() never raises; a TCP peer that closes is reconnected."""

from __future__ import annotations

import os
import socket
import tty
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from uwbswarm.daemon.flight_controller import FlightControllerLink


class _PtyVehicle:
    """The flight-controller end of a pseudo-terminal: writes MAVLink into the master side."""

    def __init__(self, link_path: Path) -> None:
        self.master, slave = os.openpty()
        tty.setraw(self.master)
        self.pts = os.ttyname(slave)
        os.close(slave)
        if link_path.is_symlink():
            link_path.unlink()
        link_path.symlink_to(self.pts)
        self.mav = mavlink.MAVLink(self, srcSystem=1, srcComponent=1)
        self.mav.robust_parsing = True

    def write(self, buf: bytes) -> None:
        os.write(self.master, bytes(buf))

    def heartbeat(self) -> None:
        self.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 0, 4)

    def read_messages(self) -> list:
        os.set_blocking(self.master, False)
        out = []
        while True:
            try:
                data = os.read(self.master, 4096)
            except (BlockingIOError, OSError):
                return out
            out.extend(m for m in self.mav.parse_buffer(data) or [] if m.get_type() != "BAD_DATA")

    def close(self) -> None:
        os.close(self.master)


def test_serial_device_that_disappears_is_reopened_every_second(tmp_path: Path) -> None:
    device = tmp_path / "ttyFC"
    fc = _PtyVehicle(device)
    link = FlightControllerLink(str(device), system_id=1, baud=115200, now_s=0.0)
    events = []
    t = 0.0

    def run(seconds: float, heartbeats: _PtyVehicle | None = None) -> None:
        nonlocal t
        end = t + seconds
        while t < end - 1e-9:
            t = round(t + 0.1, 6)
            if heartbeats is not None and round(t * 10) % 10 == 0:
                heartbeats.heartbeat()
            events.extend(link.poll(t))

    run(2.0, fc)
    assert link.link_ok(t) and [e.kind for e in events].count("link_up") == 1
    ours = fc.read_messages()
    assert any(m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 191 for m in ours)

    fc.close()  # the device goes away (USB unplugged)
    device.unlink()
    run(0.1)
    assert not link.connected
    assert any(e.kind == "link_error" and "failed" in e.message for e in events)
    attempts_before = link.counters.reopen_attempts
    run(3.0)  # polled 30 times: reopened (and failed) once per second, never raising
    assert link.counters.reopen_attempts - attempts_before == 3
    assert "link_lost" in [e.kind for e in events]

    fc2 = _PtyVehicle(device)  # plugged in again
    run(1.5, fc2)
    assert link.connected
    assert any(e.kind == "link_error" and "reopened" in e.message for e in events)
    assert "link_regained" in [e.kind for e in events]
    assert link.link_ok(t)
    link.close()
    fc2.close()


def test_missing_serial_device_at_start_is_not_an_exception(tmp_path: Path) -> None:
    link = FlightControllerLink(str(tmp_path / "ttyNONE"), system_id=1, now_s=0.0)
    events = link.poll(0.1) + link.poll(1.2)
    assert not link.connected
    assert [e.kind for e in events].count("link_error") == 2
    assert "ttyNONE" in events[0].message
    link.close()


def test_tcp_link_reconnects_after_the_peer_closes() -> None:
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind(("127.0.0.1", 0))
    server.listen(2)
    port = server.getsockname()[1]
    link = FlightControllerLink(f"tcp:127.0.0.1:{port}", system_id=1, now_s=0.0)
    conn, _ = server.accept()

    class _Sock:
        def __init__(self, s: socket.socket) -> None:
            self.s = s

        def write(self, buf: bytes) -> None:
            self.s.sendall(bytes(buf))

    mav = mavlink.MAVLink(_Sock(conn), srcSystem=1, srcComponent=1)
    mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 4, 4)
    link.receive_until(1, timeout_s=2.0)  # stream transports count MAVLink frames
    events = link.poll(0.1)
    assert "link_up" in [e.kind for e in events] and link.telemetry.mode == "GUIDED"
    conn.close()  # the flight controller's TCP end goes away
    link.receive_until(0)
    events = link.poll(0.2)
    assert not link.connected and any(e.kind == "link_error" for e in events)  # reset or EOF
    events = link.poll(1.3)  # reopened one second later
    assert link.connected and any("reopened" in e.message for e in events)
    conn2, _ = server.accept()
    conn2.close()
    server.close()
    link.close()
