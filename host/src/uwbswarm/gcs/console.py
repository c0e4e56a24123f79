"""The operator console around the ground station's daemon: commands in, the swarm's state out.

The realtime runner (uwbswarm.daemon.runner.run) steps the daemon and then hands each step's
events and status to its printer; the console is that printer, and does its own work there,
once per step with the step's time: it takes the operator's lines and the script's due commands,
sends them (Daemon.send_command), follows their acknowledgements in the drones' states
(AckTracker) and shows a row per drone with the warnings (gcs.status), as a table redrawn in
place on a terminal or as logfmt lines. What it says goes through the daemon's events, so it is
in the MCAP log beside what the daemon says.

A command is sent only while the board link is ready (one typed before is refused, in words,
not kept for later), and a script's times count from the moment the link is first ready. No
clock is read here: time is passed in.
"""

from __future__ import annotations

import os
import selectors
from collections.abc import Callable
from typing import Any, Protocol, TextIO

import numpy as np
from numpy.typing import NDArray
from uwbswarm_protocol import CommandKind

from uwbswarm.daemon.commands import CommandError
from uwbswarm.daemon.status import StatusPrinter, logfmt

from .acks import AckTracker
from .language import HELP, CommandSyntaxError, OperatorCommand, describe, parse_command
from .script import Script
from .status import TABLE_HEADER, Alert, DroneRow, drone_rows, live_acks, row_fields, table_row, warnings

UPDATE_EVERY_S = 0.1        # rows, acknowledgements and warnings: 10 Hz is plenty to watch
TABLE_EVERY_S = 1.0         # the table redraws at most this often (as the daemon's own)
DRONE_LINE_EVERY_S = 10.0   # lines mode: a drone's line on change, else this often
SHOW_COMMANDS = 3           # the table lists the last few commands
QUIT_WORDS = ("quit", "exit")


class DaemonLike(Protocol):
    """What the console uses of uwbswarm.daemon.daemon.Daemon."""

    settings: Any
    board: Any
    table: Any
    timebase: Any
    estimate: Any

    def send_command(self, kind: CommandKind, now_s: float, **fields: Any) -> int | None: ...

    def event(self, now_s: float, level: str, text: str) -> None: ...


class Console:
    def __init__(self, daemon: DaemonLike, stream: TextIO, mode: str = "lines", *,
                 script: Script | None = None, read_lines: Callable[[], list[str]] | None = None,
                 tracker: AckTracker | None = None, min_separation_m: float | None = None,
                 echoes_input: bool = False) -> None:
        """read_lines: the operator's new lines, without waiting (LineReader.read_lines);
        echoes_input: the terminal echoes what the operator types below the table."""
        if mode not in ("table", "lines"):
            raise ValueError(f"console mode must be table or lines, got {mode!r}")
        self.daemon = daemon
        self.stream = stream
        self.mode = mode
        self.script = script
        self.read_lines = read_lines
        self.tracker = tracker or AckTracker()
        self.min_separation_m = min_separation_m
        self.echoes_input = echoes_input
        # node -> the ENU target of its plan: the hook the PLAN messages fill (distance to target)
        self.targets: dict[int, NDArray[np.float64]] = {}
        s = daemon.settings
        self.exclude = frozenset(s.anchors_enu_m) | {s.node_id}   # the ground station and the beacons
        self.started_s: float | None = None
        self.stop_requested = False
        self.rows: list[DroneRow] = []
        self.alerts: list[Alert] = []
        self._next_update_s = float("-inf")
        self._next_table_s = float("-inf")
        self._table_lines = 0
        self._drone_lines: dict[int, tuple[tuple[Any, ...], float]] = {}
        self._own = StatusPrinter(stream, "lines") if mode == "lines" else None

    # ------------------------------------------------------------------ the runner's printer

    def event(self, now_s: float, level: str, text: str) -> None:
        self._clear_table()
        self.stream.write(logfmt({"t": f"{now_s:.3f}", "level": level, "msg": text}) + "\n")
        self.stream.flush()

    def status(self, now_s: float, status: dict[str, Any]) -> None:
        """Called once per step, after the daemon's step: the console's own step."""
        if self.started_s is None and self.daemon.board.ready:
            self.started_s = now_s
            what = "" if self.script is None else (
                f"; script of {len(self.script.lines)} commands"
                + ("" if self.script.done else f", the first at {self.script.next_at_s:g} s"))
            self.say(now_s, "info", "board ready: taking commands" + what)
        if self.read_lines is not None:
            lines = self.read_lines()
            if self.echoes_input and self._table_lines:
                self._table_lines += len(lines)   # the terminal's echo moved the cursor down
            for line in lines:
                self.submit(line, now_s)
        if self.started_s is not None and self.script is not None:
            for due in self.script.due(now_s - self.started_s):
                self.send(due.command, now_s, due.text, where=f"script line {due.line_no}: ")
        if now_s >= self._next_update_s:
            self._next_update_s = now_s + UPDATE_EVERY_S
            self.update(now_s)
        self._show(now_s, status)

    # ------------------------------------------------------------------ commands

    def say(self, now_s: float, level: str, text: str) -> None:
        self.daemon.event(now_s, level, text)

    def submit(self, line: str, now_s: float) -> int | None:
        """An operator's line: a command (sent; its seq returned), help, quit, or an error said."""
        text = line.split("#", 1)[0].strip()
        if not text:
            return None
        word = text.split()[0].lower()
        if word in QUIT_WORDS:
            self.stop_requested = True
            self.say(now_s, "info", "operator: quit")
            return None
        if word in ("help", "?"):
            self._clear_table()
            self.stream.write(HELP + "\n")
            self.stream.flush()
            return None
        try:
            command = parse_command(text)
        except CommandSyntaxError as error:
            self.say(now_s, "warning", f"not sent: {error}")
            return None
        return self.send(command, now_s, text)

    def send(self, command: OperatorCommand, now_s: float, text: str | None = None, *,
             where: str = "") -> int | None:
        text = " ".join((text or describe(command)).split())
        if not self.daemon.board.ready:
            # refused rather than kept for later: a command typed minutes ago should not fly then
            self.say(now_s, "warning", f"{where}'{text}' not sent: the ground station's board link is "
                     f"{str(self.daemon.board.state).replace('_', ' ')}")
            return None
        try:
            seq = self.daemon.send_command(command.command_kind, now_s, **command.fields)
        except (CommandError, TypeError) as error:
            # TypeError: a send_command that takes no such fields; "not handled": a body codec
            # without that kind. Both are a daemon older than the command language.
            if isinstance(error, TypeError) or "not handled" in str(error):
                self.say(now_s, "warning", f"{where}'{text}' not sent: {command.kind} is not supported by "
                         f"this daemon yet ({error})")
            else:
                self.say(now_s, "warning", f"{where}'{text}' not sent: {error}")
            return None
        if seq is None:
            return None  # the daemon said why (its board link is down)
        self.update(now_s, observe=False)
        self.tracker.sent(seq, command.kind, now_s, live_acks(self.rows), text)
        return seq

    # ------------------------------------------------------------------ state

    def update(self, now_s: float, *, observe: bool = True) -> None:
        d = self.daemon
        swarm_now = d.timebase.local_to_swarm_s(now_s) if d.timebase.synced else None
        # the targets of the plan the ground station last heard from the leader
        self.targets = dict(getattr(d, "plan_targets", {}) or self.targets)
        self.rows = drone_rows(d.table.peers, d.table.heard_s, swarm_now, d.estimate, exclude=self.exclude,
                               targets=self.targets)
        if not observe:
            return
        acked = {r.node_id: r.acked_seq for r in self.rows if r.acked_seq is not None}
        for notice in self.tracker.observe(now_s, acked, [r.node_id for r in self.rows if r.live]):
            self.say(now_s, notice.level, notice.text)
        alerts = warnings(self.rows, self.tracker, now_s, min_separation_m=self.min_separation_m)
        before = {a.key: a for a in self.alerts}
        after = {a.key for a in alerts}
        for alert in alerts:
            if alert.key not in before and not alert.key.startswith("command:"):  # the tracker said those
                self.say(now_s, "warning", alert)
        for key, alert in before.items():
            if key not in after and not key.startswith("command:"):
                self.say(now_s, "info", f"cleared: {alert}")
        self.alerts = alerts

    # ------------------------------------------------------------------ showing

    def _show(self, now_s: float, status: dict[str, Any]) -> None:
        if self._own is not None:
            self._own.status(now_s, status)
            for row in self.rows:
                key = (row.flags, row.acked_seq, row.silent, row.live, row.hops)
                shown = self._drone_lines.get(row.node_id)
                if shown is None or shown[0] != key or now_s - shown[1] >= DRONE_LINE_EVERY_S:
                    self._drone_lines[row.node_id] = (key, now_s)
                    self.stream.write(logfmt({"t": f"{now_s:.3f}", "level": "info", "msg": "drone",
                                              **row_fields(row)}) + "\n")
                    self.stream.flush()
            return
        if now_s < self._next_table_s:
            return
        self._next_table_s = now_s + TABLE_EVERY_S
        self._clear_table()
        lines = self.table(now_s, status)
        self.stream.write("\n".join(lines) + "\n")
        self.stream.flush()
        self._table_lines = len(lines)

    def table(self, now_s: float, status: dict[str, Any]) -> list[str]:
        live = sum(r.live for r in self.rows)
        synced = "synced" if self.daemon.timebase.synced else "not synced yet"
        lines = [f"uwbswarm gcs  node {status.get('node_id')}  t={now_s:9.1f} s  "
                 f"board {status.get('board')}  swarm clock {synced}  drones {len(self.rows)} ({live} live)",
                 TABLE_HEADER]
        lines += [table_row(r) for r in self.rows] or ["  (no drone heard yet)"]
        for command in self.tracker.commands[-SHOW_COMMANDS:]:
            lines.append("  " + command.summary(now_s, self.tracker.timeout_s))
        lines += [f"  ! {a}" for a in self.alerts]
        lines.append("type a command and Enter (help: the commands; quit: stop)")
        return lines

    def _clear_table(self) -> None:
        if self._table_lines:
            self.stream.write(f"\x1b[{self._table_lines}F\x1b[J")
            self._table_lines = 0


class LineReader:
    """The operator's lines from a file descriptor (stdin: a terminal, a pipe or a file), read
    without waiting: what has arrived, split into lines; nothing after the end of the input."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.closed = False
        self._buffer = b""
        self._selector: selectors.BaseSelector | None = selectors.DefaultSelector()
        try:
            self._selector.register(fd, selectors.EVENT_READ)
        except (PermissionError, OSError, ValueError):
            # a regular file or /dev/null cannot be polled; reading it never waits anyway
            self._selector.close()
            self._selector = None

    def read_lines(self) -> list[str]:
        if self.closed:
            return []
        if self._selector is not None and not self._selector.select(0):
            return []
        try:
            data = os.read(self.fd, 65536)
        except BlockingIOError:
            return []
        if not data:
            self.close()
            lines, self._buffer = [self._buffer] if self._buffer.strip() else [], b""
        else:
            *lines, self._buffer = (self._buffer + data).split(b"\n")
        return [line.decode("utf-8", errors="replace") for line in lines]

    def close(self) -> None:
        self.closed = True
        if self._selector is not None:
            self._selector.close()
            self._selector = None
