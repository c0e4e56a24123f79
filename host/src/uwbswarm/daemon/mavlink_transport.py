"""The byte pipe under the flight-controller link: any connection pymavlink opens, reopened when it
fails, with datagrams counted for lockstep runs and a MAVLink 2 parser of our own.

pymavlink's connection objects (mavutil.mavlink_connection) do the opening for every URL pymavlink
knows: a serial device ("/dev/ttyACM0", with `baud`), "udpin:", "udpout:", "udp:", "tcp:", "tcpin:".
We read and write through them but parse with our own `MAVLink` object from the MAVLink 2
ardupilotmega dialect, so what we speak does not depend on pymavlink's process-wide dialect choice
(os.environ MAVLINK20 at import time) that another component in the same process may have made.

Counting (the lockstep harness pairs our counts with the simulated vehicle's):
- datagrams_sent: every buffer handed to the connection's write() (one MAVLink message each);
- datagrams_received: on UDP, every datagram read (the simulated vehicle sends one message per
  datagram); on byte streams (serial, TCP), every MAVLink frame the parser completes, good or bad,
  since a stream has no datagrams.
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import time
from collections import deque
from typing import Any
from urllib.parse import parse_qs, urlsplit

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

READ_SIZE = 4096
MAX_READS_PER_POLL = 10_000  # bounds one poll even when a peer floods us
REOPEN_INTERVAL_S = 1.0
SIGNING_EPOCH_UNIX_S = 1_420_070_400  # 2015-01-01, the MAVLink 2 signing timestamp epoch
_DATAGRAM_PREFIXES = ("udpin:", "udpout:", "udp:", "udpbcast:", "mcast:")
_STREAM_SOCKET_PREFIXES = ("tcp:", "tcpin:")


def parse_url(url: str, baud: int) -> tuple[str, int]:
    """(pymavlink device string, baud). Also accepts `serial:///dev/ttyX?baud=N`."""
    if not isinstance(url, str) or not url.strip():
        raise ValueError("flight controller URL is empty")
    url = url.strip()
    if url.startswith("serial:"):
        parts = urlsplit(url)
        device = (parts.netloc + parts.path) if parts.netloc else parts.path
        query = parse_qs(parts.query)
        if "baud" in query:
            try:
                baud = int(query["baud"][0])
            except ValueError:
                raise ValueError(
                    f"flight controller URL {url!r}: baud {query['baud'][0]!r} is not a number"
                ) from None
        if not device:
            raise ValueError(f"flight controller URL {url!r} names no serial device")
        url = device
    if baud <= 0:
        raise ValueError(f"flight controller baud rate must be positive, not {baud}")
    if os.path.isfile(url):
        raise ValueError(f"flight controller URL {url!r} is a regular file, not a device or network address")
    return url, baud


def is_datagram_url(device: str) -> bool:
    return device.startswith(_DATAGRAM_PREFIXES) or (
        ":" in device and not device.startswith(_STREAM_SOCKET_PREFIXES) and not device.startswith("/")
    )


class LinkIOError(Exception):
    """The connection failed (device gone, socket closed)."""


class Transport:
    """Owns the pymavlink connection and our parser; never raises for I/O (errors are queued)."""

    on_send: Any = None  # called with every message sent (the daemon logs them)

    def __init__(self, url: str, *, baud: int, system_id: int, component_id: int, now_s: float) -> None:
        self.device, self.baud = parse_url(url, baud)
        self.datagram = is_datagram_url(self.device)
        self.stream_socket = self.device.startswith(_STREAM_SOCKET_PREFIXES)
        self.system_id = system_id
        self.component_id = component_id
        self.conn: Any = None
        self.parser = mavlink.MAVLink(self, srcSystem=system_id, srcComponent=component_id)
        # Bad CRCs, bad signatures, garbage: returned as BAD_DATA messages instead of raising.
        self.parser.robust_parsing = True
        self.inbox: deque[Any] = deque()
        self.errors: deque[str] = deque()  # I/O problems, reported by the link as events
        self.datagrams_sent = 0
        self.datagrams_received = 0
        self.io_errors = 0
        self.reopen_attempts = 0
        self.dropped_writes = 0
        self.last_open_attempt_s: float | None = now_s
        self.opened = False
        self.reopened = False  # set when a reopen succeeded; the link re-requests streams
        self._open(first=True)

    # --- connection lifetime -------------------------------------------------------------------
    def _open(self, first: bool = False) -> None:
        try:
            kwargs: dict[str, Any] = {
                "baud": self.baud,
                "source_system": self.system_id,
                "source_component": self.component_id,
                "autoreconnect": False,
            }
            if self.stream_socket:
                kwargs["retries"] = 0  # one connect attempt per reopen: pymavlink would sleep between tries
            self.conn = mavutil.mavlink_connection(self.device, **kwargs)
        except ValueError as exc:  # a malformed address: the user's error, not a transient one
            if first:
                raise ValueError(f"flight controller URL {self.device!r}: {exc}") from None
            self._fail(f"cannot open {self.device}: {exc}")
            return
        except Exception as exc:  # device missing, permission, connection refused, ...
            self.conn = None
            self.opened = False
            self._fail(f"cannot open {self.device}: {exc}")
            return
        self.opened = True
        if not first:
            self.reopened = True
        self._reset_parser()

    def _fail(self, message: str) -> None:
        self.io_errors += 1
        self.errors.append(message)

    def _lost(self, message: str) -> None:
        self._fail(message)
        if self.datagram:
            return  # UDP: nothing to reopen, keep sending
        self.close()

    def maintain(self, now_s: float) -> None:
        """Reopen a failed connection, at most once every REOPEN_INTERVAL_S."""
        if self.opened:
            return
        if self.last_open_attempt_s is not None and now_s - self.last_open_attempt_s < REOPEN_INTERVAL_S:
            return
        self.last_open_attempt_s = now_s
        self.reopen_attempts += 1
        self._open()

    def close(self) -> None:
        conn, self.conn, self.opened = self.conn, None, False
        if conn is not None:
            with contextlib.suppress(Exception):  # closing a dead device can fail too; it is gone anyway
                conn.close()

    def fileno(self) -> int | None:
        if self.conn is None:
            return None
        fd = getattr(self.conn, "fd", None)
        return fd if isinstance(fd, int) and fd >= 0 else None

    # --- writing (the parser calls write() for every message it packs) -------------------------
    def write(self, buf: bytes | bytearray) -> None:
        if self.conn is None:
            self.dropped_writes += 1
            return
        try:
            self.conn.write(bytes(buf))
        except Exception as exc:
            self.dropped_writes += 1
            self._lost(f"write to {self.device} failed: {exc}")
            return
        if getattr(self.conn, "portdead", False):  # pymavlink's serial write swallows the error
            self.dropped_writes += 1
            self._lost(f"write to {self.device} failed: device gone")
            return
        self.datagrams_sent += 1

    def send(self, msg: Any) -> None:
        """Pack (and sign) one message and write it."""
        self.parser.send(msg)
        if self.on_send is not None:
            self.on_send(msg)

    # --- reading -------------------------------------------------------------------------------
    def _reset_parser(self) -> None:
        # Drop a partial frame: on UDP each datagram starts afresh, so the tail of a broken one
        # cannot swallow the start of the next.
        self.parser.buf = bytearray()
        self.parser.buf_index = 0
        self.parser.expected_length = mavlink.HEADER_LEN_V1 + 2

    def _readable(self) -> bool:
        fd = self.fileno()
        if fd is None:
            return False
        try:
            readable, _, _ = select.select([fd], [], [], 0)
        except (OSError, ValueError):
            return False
        return bool(readable)

    def read_available(self) -> int:
        """Read everything already received (non-blocking) into the inbox; returns datagrams read."""
        if self.conn is None:
            return 0
        count = 0
        for _ in range(MAX_READS_PER_POLL):
            try:
                data = self.conn.recv(READ_SIZE)
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.ECONNREFUSED):
                    break  # ECONNREFUSED: UDP to a port nobody listens on yet
                self._lost(f"read from {self.device} failed: {exc}")
                break
            except Exception as exc:  # pyserial's SerialException when the device disappears, ...
                self._lost(f"read from {self.device} failed: {exc}")
                break
            if not data:
                if self.stream_socket and self._readable():  # readable but empty: the peer closed
                    self._lost(f"{self.device}: connection closed by the flight controller")
                break
            count += 1
            self._feed(bytes(data) if not isinstance(data, bytes) else data)
        return count

    def _feed(self, data: bytes) -> None:
        if self.datagram:
            self.datagrams_received += 1
        try:
            messages = self.parser.parse_buffer(data) or []
        except Exception as exc:  # robust parsing should not raise; if it does, drop the data
            self._reset_parser()
            self.inbox.append(mavlink.MAVLink_bad_data(bytearray(data), f"parser error: {exc}"))
            if not self.datagram:
                self.datagrams_received += 1
            return
        if self.datagram:
            if self.parser.buf_len() > 0:
                self.inbox.append(
                    mavlink.MAVLink_bad_data(self.parser.buf[self.parser.buf_index :], "truncated frame")
                )
            self._reset_parser()
        else:
            self.datagrams_received += len(messages)
        self.inbox.extend(messages)

    def wait_readable(self, timeout_s: float) -> None:
        fd = self.fileno()
        if fd is None:
            time.sleep(min(timeout_s, 0.05))  # closed: nothing to select on (a real-time wait, by nature)
            return
        try:
            select.select([fd], [], [], max(timeout_s, 0.0))
        except (OSError, ValueError):
            time.sleep(min(timeout_s, 0.05))

    # --- signing -------------------------------------------------------------------------------
    def setup_signing(self, key: bytes, initial_timestamp: int) -> None:
        signing = self.parser.signing
        signing.secret_key = bytes(key)
        signing.sign_outgoing = True
        signing.allow_unsigned_callback = None  # every unsigned or badly signed message is refused
        signing.link_id = 0
        signing.timestamp = initial_timestamp

    def advance_signing_clock(self, timestamp: int) -> None:
        """Signing timestamps must follow real time (10 us units); pymavlink only adds 1 per message."""
        signing = self.parser.signing
        if signing.secret_key is not None and timestamp > signing.timestamp:
            signing.timestamp = timestamp
