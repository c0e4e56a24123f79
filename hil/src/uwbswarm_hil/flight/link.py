"""One simulated vehicle's MAVLink 2 endpoint on a loopback UDP port.

It binds 127.0.0.1:port and answers the address of the last datagram that carried an accepted
message, so it stays silent until its companion speaks first (like a flight controller's UDP
port behind a router, and like pymavlink's udpin). Datagrams are counted both ways so a lockstep
harness can wait for exactly what the other side sent (`receive_until`) instead of trusting UDP
delivery timing. Reading never blocks except in `receive_until`.

Signing (MAVLink 2, reference section 3.5) uses pymavlink's own MAVLinkSigning state on the
parser: with a key every message must carry a valid signature, except the few message types an
autopilot accepts unsigned (`allow_unsigned_ids`); unsigned and badly signed messages are dropped
and counted apart. Outgoing messages are signed with timestamps derived from the owner's
`signing_unix_time_s` and the virtual clock, in the 10 us units since 2015-01-01 that the
specification and pymavlink's setup_signing(initial_timestamp=...) use.
"""

from __future__ import annotations

import select
import socket
from collections.abc import Collection

from pymavlink.dialects.v20 import ardupilotmega as mavlink

SIGNING_EPOCH_UNIX_S = 1420070400  # 2015-01-01T00:00:00Z, the signing timestamp's zero
RECEIVE_BUFFER_BYTES = 1 << 20


class _Discard:
    """pymavlink's MAVLink object wants a file; we send the packed bytes ourselves."""

    def write(self, _data: bytes) -> None:
        return None


class MavlinkEndpoint:
    def __init__(self, *, name: str, port: int, system_id: int, component_id: int,
                 signing_key: bytes | None, signing_unix_time_s: float, clock_zero_s: float,
                 allow_unsigned_ids: Collection[int] = (), host: str = "127.0.0.1") -> None:
        self.name = name
        if signing_key is not None and (not isinstance(signing_key, bytes) or len(signing_key) != 32):
            raise ValueError(f"{name}: a MAVLink signing key is 32 bytes, got "
                             f"{len(signing_key) if isinstance(signing_key, bytes) else type(signing_key)}")
        if not 0 <= port <= 65535:
            raise ValueError(f"{name}: UDP port {port} is outside 0..65535")
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
            self._sock.bind((host, port))
        except OSError as exc:
            self._sock.close()
            raise OSError(f"{name}: cannot bind UDP {host}:{port}: {exc.strerror or exc}") from exc
        self._sock.setblocking(False)
        self.port: int = self._sock.getsockname()[1]
        self.mav = mavlink.MAVLink(_Discard(), srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True  # bad bytes become BAD_DATA messages instead of exceptions
        self._signing_unix_time_s = signing_unix_time_s
        self._clock_zero_s = clock_zero_s
        self.signing = signing_key is not None
        if signing_key is not None:
            allowed = frozenset(allow_unsigned_ids)
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 0
            self.mav.signing.timestamp = self._signing_timestamp(clock_zero_s)
            self.mav.signing.allow_unsigned_callback = lambda _mav, msg_id: msg_id in allowed
        self._pending: list[tuple[bytes, tuple[str, int]]] = []
        self.peer: tuple[str, int] | None = None
        self.datagrams_sent = 0
        self.datagrams_received = 0
        self.messages_received = 0
        self.rejected_unsigned = 0
        self.rejected_bad_signature = 0
        self.parse_errors = 0
        self.datagrams_lost = 0
        self.down = False   # the link is cut: nothing goes out, what comes in is lost
        self._closed = False

    def _signing_timestamp(self, now_s: float) -> int:
        unix_s = self._signing_unix_time_s + (now_s - self._clock_zero_s)
        return max(0, int((unix_s - SIGNING_EPOCH_UNIX_S) * 100_000))

    def poll(self) -> None:
        """Move every datagram already waiting in the socket to the pending list."""
        while True:
            try:
                data, addr = self._sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:  # an ICMP error from an earlier send; nothing to read
                continue
            self.datagrams_received += 1
            self._pending.append((data, addr))

    def receive_until(self, count: int, timeout_s: float = 2.0) -> None:
        """Block until `count` datagrams have been received in total. timeout_s bounds the wait for
        each next datagram (an I/O timeout, not simulated time)."""
        self.poll()
        while self.datagrams_received < count:
            ready, _, _ = select.select([self._sock], [], [], timeout_s)
            if not ready:
                raise TimeoutError(f"{self.name}: waited {timeout_s} s for datagram "
                                   f"{self.datagrams_received + 1} of {count}, none arrived")
            self.poll()

    def take_messages(self) -> list[mavlink.MAVLink_message]:
        """Parse the pending datagrams in arrival order; returns the accepted messages."""
        out: list[mavlink.MAVLink_message] = []
        pending, self._pending = self._pending, []
        if self.down:
            self.datagrams_lost += len(pending)
            return out
        for data, addr in pending:
            accepted = 0
            chunk: bytes = data
            while True:
                msg = self.mav.parse_char(chunk)
                chunk = b""
                if msg is None:
                    break
                if isinstance(msg, mavlink.MAVLink_bad_data):
                    if "signature" in str(msg.reason).lower():
                        raw = bytes(msg.data)
                        signed = len(raw) > 2 and raw[0] == mavlink.PROTOCOL_MARKER_V2 and raw[2] & 0x01
                        if signed:
                            self.rejected_bad_signature += 1
                        else:
                            self.rejected_unsigned += 1
                    elif len(msg.data) > 0:
                        self.parse_errors += 1
                    continue
                accepted += 1
                out.append(msg)
            if accepted:
                self.peer = addr
                self.messages_received += accepted
        return out

    def send(self, msg: mavlink.MAVLink_message, now_s: float) -> bool:
        """Send one message as one datagram to the peer; False (nothing sent) before there is one."""
        if self.peer is None or self._closed or self.down:
            return False
        if self.signing:
            self.mav.signing.timestamp = max(self.mav.signing.timestamp, self._signing_timestamp(now_s))
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        try:
            self._sock.sendto(buf, self.peer)
        except OSError:
            return False  # the companion's socket is gone; a real UDP link just loses the packet
        self.datagrams_sent += 1
        return True

    def discard_pending(self) -> None:
        self._pending.clear()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._sock.close()
