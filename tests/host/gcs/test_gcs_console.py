"""The console around a real ground-station Daemon on a fake clock and a fake board: the script's
commands go out over the air at their times once the board is ready, the drones' states
acknowledge them, a drone that falls silent is said to be silent and not waited for; operator
lines with mistakes are refused in words; a daemon without a kind says so; and `uwbswarm gcs`
exits 2 on a bad script or a drone's configuration."""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import pytest
from uwbswarm.daemon.board_link import BoardLink
from uwbswarm.daemon.commands import CommandError
from uwbswarm.daemon.daemon import Daemon, DaemonSettings
from uwbswarm.daemon.runner import run
from uwbswarm.gcs.console import Console, LineReader
from uwbswarm.gcs.language import parse_command
from uwbswarm.gcs.script import parse_script
from uwbswarm.geodesy import GeodeticOrigin
from uwbswarm_protocol import (
    CommandKind,
    DroneState,
    HealthFlags,
    PeerState,
    PeerStates,
    Send,
    TimeSync,
)

ORIGIN = GeodeticOrigin(48.137154, 11.576124, 520.0)
ANCHORS = {0: (0.0, 0.0, 1.5), 1: (40.0, 0.0, 1.2), 2: (0.0, 40.0, 1.2)}
FLYING = HealthFlags.FC_LINK_OK | HealthFlags.ARMED | HealthFlags.AIRBORNE | HealthFlags.POSITION_OK


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.t += s


class SwarmTransport:
    """The ground station's board as the daemon sees it: a time sync and the drones' states every
    0.1 s; each drone takes a command 0.2 s after it goes out, unless it is silent by then."""

    name = "fake swarm"

    def __init__(self, clock: Clock, silent_from_s: dict[int, float]) -> None:
        self.clock = clock
        self.silent_from_s = silent_from_s
        self.deaf: set[int] = set()     # drones that take no command any more (out of range of all)
        self.sent: list[tuple[float, Send]] = []
        self.acked = {3: 0, 4: 0, 5: 0}
        self._next_s = 0.0
        self._round = 0

    def open(self) -> None: ...

    def close(self) -> None: ...

    def send(self, message: Any) -> tuple[int, bytes | None]:
        if isinstance(message, Send):
            self.sent.append((self.clock.t, message))
        return 0, None

    def receive(self) -> list[tuple[bytes | None, Any]]:
        t = self.clock.t
        if t < self._next_s:
            return []
        self._next_s = t + 0.1
        self._round += 1
        for node in self.acked:
            if t < self.silent_from_s.get(node, float("inf")) and node not in self.deaf:
                for at_s, send in self.sent:
                    if at_s + 0.2 <= t:
                        self.acked[node] = send.command_seq
        swarm_us = round(t * 1e6) + 7_000_000
        states = [PeerState(node_id=node, age_ms=0, hops=node == 5,
                            state=DroneState(health=FLYING, battery_pct=75, acked_command_seq=seq))
                  for node, seq in self.acked.items() if t < self.silent_from_s.get(node, float("inf"))]
        return [(None, TimeSync(board_time_us=round(t * 1e6), swarm_time_us=swarm_us,
                                round_number=self._round, timing_node_id=0, synced=1, clock_offset_ppb=0)),
                (None, PeerStates(swarm_time_us=swarm_us, states=states))]


def ground_station(clock: Clock, silent_from_s: dict[int, float]) -> tuple[Daemon, SwarmTransport]:
    transport = SwarmTransport(clock, silent_from_s)
    board = BoardLink(transport, node_id=0, silent_after_s=1e9)
    settings = DaemonSettings(node_id=0, origin=ORIGIN, anchors_enu_m=ANCHORS, role="ground_station")
    return Daemon(settings, board), transport


def test_script_commands_go_out_at_their_times_and_are_acknowledged() -> None:
    clock = Clock()
    daemon, transport = ground_station(clock, silent_from_s={4: 3.0})   # drone 4 falls silent at 3 s
    out = io.StringIO()
    typed = ["land", "hold", "takof 30"]

    def read_lines() -> list[str]:
        # one line at the start (too early), the others one a step once the board is ready
        if typed and (clock.t == 0.0 or daemon.board.ready):
            return [typed.pop(0)]
        return []

    console = Console(daemon, out, "lines", read_lines=read_lines,
                      script=parse_script("at 0 takeoff 30\nat 1.5 hold\nat 4 land\nat 6 rtl\n"))
    console.tracker.timeout_s = 1.0
    daemon.board.poll(0.0)
    ready_at = {"s": None}

    def stop() -> bool:
        if ready_at["s"] is None and clock.t >= 0.5:
            daemon.board.state = "ready"   # the board's hello took half a second
            ready_at["s"] = clock.t
        return clock.t >= 8.0

    run(daemon, clock=clock, sleep=clock.sleep, should_stop=stop, printer=console)  # type: ignore[arg-type]
    text = out.getvalue()
    said = [t for _, _, t in daemon.events.items]
    sent = [(round(t - console.started_s, 2), m.kind, m.command_seq) for t, m in transport.sent]
    assert console.started_s is not None and console.started_s >= 0.5
    # nothing before the board was ready; the script timed from then
    assert "'land' not sent: the ground station's board link is waiting hello" in said   # typed too early
    assert sent[0] == (0.0, CommandKind.HOLD, 1)     # the operator's line as the board became ready
    assert sent[1] == (0.0, CommandKind.TAKEOFF, 2)
    assert [s[1:] for s in sent[2:]] == [(CommandKind.HOLD, 3), (CommandKind.LAND, 4),
                                         (CommandKind.RETURN_AND_LAND, 5)]
    assert 1.5 <= sent[2][0] < 1.52 and 4.0 <= sent[3][0] < 4.02
    assert "not sent: 'takof' is not a command (did you mean 'takeoff'?)" in " ".join(said)
    assert any(s.startswith("command 2 (takeoff 30): acknowledged by all 3 live drones") for s in said), said
    assert any(s.startswith("command 3 (hold): acknowledged by all 3 live drones") for s in said), said
    # drone 4 fell silent 1.5 s before the land: said when silent long enough, then not waited for
    assert any(s.startswith("drone 4 silent for") for s in said), said
    land, rtl = console.tracker.commands[-2:]
    assert land.seq == 4 and land.expected == {3, 4, 5} and land.dropped == {4} and land.missing == []
    assert any(s.startswith("command 4 (land): acknowledged by all 2 live drones")
               and s.endswith("dropped out: drone 4") for s in said), said
    # by the rtl it had been silent for 3 s: not expected at all
    assert rtl.seq == 5 and rtl.expected == {3, 5} and rtl.missing == []
    # what the operator sees: logfmt lines of events, the ground station and each drone
    assert 'msg="sent command 2: takeoff"' in text
    assert "msg=drone drone=5" in text and "hops=1" in text
    rows = {r.node_id: r for r in console.rows}
    assert rows[3].acked_seq == 5 and rows[3].live and rows[4].silent and rows[4].acked_seq == 3


def test_unacknowledged_commands_are_warned_about_once() -> None:
    clock = Clock()
    daemon, transport = ground_station(clock, silent_from_s={})
    out = io.StringIO()
    console = Console(daemon, out, "lines")
    console.tracker.timeout_s = 1.0
    daemon.board.poll(0.0)
    daemon.board.state = "ready"
    for k in range(80):
        clock.t = 0.05 * k
        daemon.step(clock.t)
        if k == 10:
            assert console.submit("hold", clock.t) == 1
        if k == 30:
            transport.deaf = {5}     # drone 5 still heard, but the next command does not reach it
            assert console.submit("land", clock.t) == 2
        console.status(clock.t, daemon.status(clock.t))
    said = [t for _, _, t in daemon.events.items]
    overdue = [s for s in said if "NOT acknowledged" in s]
    assert overdue == ["command 2 (land): NOT acknowledged after 1.0 s by drone 5 (2 of 3 have it)"], said
    assert [a.key for a in console.alerts] == ["command:2"]
    assert console.tracker.commands[0].missing == []


class OldDaemon:
    """A daemon whose codec knows only the first commands (as before FORM/MOVE/ROTATE)."""

    def __init__(self, error: Exception) -> None:
        from types import SimpleNamespace

        self.settings = SimpleNamespace(node_id=0, anchors_enu_m={0: (0, 0, 0)})
        self.board = SimpleNamespace(ready=True, state="ready")
        self.table = SimpleNamespace(peers={}, heard_s={})
        self.timebase = SimpleNamespace(synced=False)
        self.estimate = None
        self.error = error
        self.events: list[tuple[str, str]] = []

    def send_command(self, kind: CommandKind, now_s: float, **fields: Any) -> int | None:
        if kind in (CommandKind.FORM, CommandKind.MOVE, CommandKind.ROTATE):
            raise self.error
        if kind is CommandKind.TAKEOFF and fields["altitude_m"] > 100:
            raise CommandError("takeoff altitude_m 200 m is above the limit")
        return 1

    def event(self, now_s: float, level: str, text: str) -> None:
        self.events.append((level, text))


@pytest.mark.parametrize("error", [CommandError("command form is not handled by this daemon"),
                                   TypeError("send_command() got an unexpected keyword argument 'shape'")])
def test_a_kind_the_daemon_does_not_know_is_said_not_crashed_on(error: Exception) -> None:
    daemon = OldDaemon(error)
    console = Console(daemon, io.StringIO(), "table")  # type: ignore[arg-type]
    assert console.submit("form polygon spacing 15 alt 30 centre 50 50", 1.0) is None
    level, text = daemon.events[-1]
    assert level == "warning"
    assert text.startswith("'form polygon spacing 15 alt 30 centre 50 50' not sent: form is not supported by "
                           "this daemon yet ("), text
    assert console.submit("takeoff 200", 1.0) is None
    assert daemon.events[-1] == ("warning",
                                 "'takeoff 200' not sent: takeoff altitude_m 200 m is above the limit")
    assert console.submit("takeoff 30", 1.0) == 1 and console.tracker.commands[-1].text == "takeoff 30"
    assert console.tracker.commands[-1].expected == frozenset()


def test_table_help_and_quit() -> None:
    daemon = OldDaemon(TypeError("x"))
    out = io.StringIO()
    console = Console(daemon, out, "table")  # type: ignore[arg-type]
    console.status(0.0, {"node_id": 0, "board": "ready"})
    first = out.getvalue()
    assert "uwbswarm gcs  node 0" in first and "(no drone heard yet)" in first and "drone   link" in first
    console.submit("help", 0.1)
    assert "\x1b[" in out.getvalue() and "form <shape> spacing <m> alt <m>" in out.getvalue()
    console.submit("  # a comment alone", 0.2)
    assert not console.stop_requested
    console.submit("quit", 0.3)
    assert console.stop_requested


def test_line_reader_takes_what_has_arrived_without_waiting() -> None:
    read_fd, write_fd = os.pipe()
    try:
        reader = LineReader(read_fd)
        assert reader.read_lines() == []                 # nothing yet: no wait
        os.write(write_fd, b"takeoff 30\nho")
        assert reader.read_lines() == ["takeoff 30"]
        os.write(write_fd, b"ld\n")
        assert reader.read_lines() == ["hold"]
        os.write(write_fd, b"land")
        os.close(write_fd)
        write_fd = -1
        assert reader.read_lines() == []      # "land" has come, its line has not ended
        assert reader.read_lines() == ["land"] and reader.closed   # the input ended: the last line
        assert reader.read_lines() == []
    finally:
        if write_fd >= 0:
            os.close(write_fd)
        os.close(read_fd)


def test_line_reader_on_a_regular_file(tmp_path: Path) -> None:
    path = tmp_path / "commands.txt"
    path.write_text("takeoff 30\nland\n", encoding="utf-8")
    with path.open("rb") as f:
        reader = LineReader(f.fileno())
        assert reader.read_lines() == ["takeoff 30", "land"]
        assert reader.read_lines() == [] and reader.closed


# ------------------------------------------------------------------ the command


def _config(tmp_path: Path, role: str = "ground_station") -> Path:
    path = tmp_path / "gs.toml"
    path.write_text(f"""
[drone]
node_id = 0
role = "{role}"
[board]
uri = "serial:///dev/null-uwbswarm-test"
{'[flight_controller]' + chr(10) + 'url = "udpout:127.0.0.1:14550"' if role == 'drone' else ''}
[swarm]
origin = {{ latitude_deg = 48.137154, longitude_deg = 11.576124, altitude_m = 520.0 }}
anchors = [{{ node_id = {0 if role == 'ground_station' else 1}, enu_m = [0.0, 0.0, 1.5] }}]
[log]
dir = "logs"
""", encoding="utf-8")
    return path


def _main(argv: list[str]) -> int:
    from uwbswarm.cli import main

    try:
        return main(argv)
    except SystemExit as exit_:
        return int(exit_.code or 0)


def test_uwbswarm_gcs_exits_2_on_a_bad_script(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    script = tmp_path / "ops.gcs"
    script.write_text("at 0 takeoff 30\nat 5 fom polygon spacing 15\nat 9 land now\n", encoding="utf-8")
    status = _main(["gcs", "--config", str(_config(tmp_path)), "--script", str(script)])
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.splitlines() == [
        f"{script}:2: 'fom' is not a command (did you mean 'form'?); commands: takeoff, form, move, rotate, "
        "hold, rtl, land",
        f"{script}:3: land: unexpected 'now' (usage: land)"]
    assert not (tmp_path / "logs").exists()   # nothing opened


def test_uwbswarm_gcs_exits_2_on_a_missing_script_or_a_drone_config(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.gcs"
    assert _main(["gcs", "--config", str(_config(tmp_path)), "--script", str(missing)]) == 2
    assert str(missing) in capsys.readouterr().err
    assert _main(["gcs", "--config", str(_config(tmp_path, role="drone"))]) == 2
    assert "drone.role: the console runs on the ground station" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[drone]\nnode_id = 99\n", encoding="utf-8")
    assert _main(["gcs", "--config", str(bad)]) == 2
    assert "drone.node_id: 99 is above the maximum 31" in capsys.readouterr().err


def test_the_parsed_fields_are_what_send_command_takes() -> None:
    """The language's fields against the body codec (the daemon's): each kind it knows encodes
    and decodes back to the same values."""
    from uwbswarm.daemon.commands import decode_command, encode_body

    for line in ("takeoff 30", "form polygon spacing 15 alt 30 centre 50 -50 heading 45", "move 100 0 -2",
                 "rotate -30", "hold", "rtl", "land"):
        command = parse_command(line)
        try:
            body = encode_body(command.command_kind, **command.fields)
        except CommandError as error:
            if "not handled" in str(error):
                continue   # a codec without this kind yet
            raise
        decoded = decode_command(command.command_kind, 1, 0, body)
        for name, value in command.fields.items():
            got = getattr(decoded, name)
            assert got == pytest.approx(value) if not isinstance(value, str) else got == value, (line, name)
