"""Who has the operator's command: acknowledgements read from the drones' broadcast states.

Every drone's state carries `acked_command_seq`, the sequence number of the last command it
received (and acts on). A drone acknowledges command `seq` when that number reaches `seq`: a
later command counts too, since it supersedes this one (the drone acts on the last).

"Reaches" is read with care, because the numbers are the ground station's own and start again:
the daemon counts 1..65535 then 1 (Daemon.send_command), and a restarted console starts at 1 while
the drones still show what they acknowledged before. So a drone acknowledges `seq` only with a
number in the range this console has sent, from `seq` to its newest, counted forward around the
wrap, and different from the number it showed when `seq` was sent (it cannot have received
`seq` before it went out).

The drones expected to answer are those live when the command was sent; a drone that drops out
(silent) is not waited for while it stays silent, and one that comes back is waited for again.
Time (the console's monotonic clock) is passed in.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

SEQ_MODULUS = 65535   # Daemon.send_command: (seq % 65535) + 1, so 1..65535
ACK_TIMEOUT_S = 3.0   # a command relayed over 3 hops is acknowledged within a few rounds (< 0.5 s)
KEEP_COMMANDS = 20


class Notice(NamedTuple):
    level: str   # "info": acknowledged by all; "warning": not acknowledged after the timeout
    text: str


def _forward(a: int, b: int) -> int:
    """Steps from a to b counting forward around the wrap (both in 1..SEQ_MODULUS)."""
    return (b - a) % SEQ_MODULUS


@dataclass
class SentCommand:
    seq: int
    kind: str
    text: str
    sent_s: float
    expected: frozenset[int]                          # drones live when it was sent
    baseline: dict[int, int]                          # each drone's acked seq when it was sent
    acked_s: dict[int, float] = field(default_factory=dict)   # drone -> when first seen acknowledged
    dropped: frozenset[int] = frozenset()             # expected drones silent at the last look
    said: str = ""                                    # "", "complete", "overdue": the notice already given

    @property
    def missing(self) -> list[int]:
        """Expected drones, live, that have not acknowledged."""
        return sorted(self.expected - set(self.acked_s) - self.dropped)

    def complete(self) -> bool:
        return not self.missing

    def overdue(self, now_s: float, timeout_s: float) -> bool:
        return bool(self.missing) and now_s - self.sent_s >= timeout_s

    def summary(self, now_s: float, timeout_s: float) -> str:
        """One line in plain words: what the command is and who has it."""
        head = f"command {self.seq} ({self.text})"
        have = len(self.expected & set(self.acked_s))
        live = len(self.expected - self.dropped)
        tail = f", dropped out: {_nodes(self.dropped)}" if self.dropped else ""
        if not self.expected and not self.acked_s:
            return f"{head}: no drone was heard when it was sent"
        if self.complete():
            slowest = max((t - self.sent_s for n, t in self.acked_s.items() if n in self.expected),
                          default=0.0)
            return f"{head}: acknowledged by all {live} live drones in {slowest:.1f} s{tail}"
        age_s = now_s - self.sent_s
        if age_s >= timeout_s:
            return (f"{head}: NOT acknowledged after {age_s:.1f} s by {_nodes(self.missing)} "
                    f"({have} of {live} have it){tail}")
        return f"{head}: {have} of {live} acknowledged, waiting for {_nodes(self.missing)}{tail}"


def _nodes(nodes: Iterable[int]) -> str:
    ids = sorted(nodes)
    return ("drone " if len(ids) == 1 else "drones ") + ", ".join(str(n) for n in ids)


class AckTracker:
    def __init__(self, timeout_s: float = ACK_TIMEOUT_S, keep: int = KEEP_COMMANDS) -> None:
        self.timeout_s = timeout_s
        self.keep = keep
        self.commands: list[SentCommand] = []   # oldest first

    @property
    def newest_seq(self) -> int | None:
        return self.commands[-1].seq if self.commands else None

    def sent(self, seq: int, kind: str, now_s: float, live_acked: Mapping[int, int],
             text: str = "") -> SentCommand:
        """Record a command just sent; live_acked: drone -> its acked seq, for the drones live now."""
        command = SentCommand(seq, kind, text or kind, now_s, frozenset(live_acked), dict(live_acked))
        self.commands.append(command)
        del self.commands[:-self.keep]
        return command

    def acknowledges(self, command: SentCommand, node: int, acked_seq: int) -> bool:
        newest = self.newest_seq
        if newest is None or not 1 <= acked_seq <= SEQ_MODULUS:
            return False
        if node in command.baseline and acked_seq == command.baseline[node]:
            return False
        return _forward(command.seq, acked_seq) <= _forward(command.seq, newest)

    def observe(self, now_s: float, acked: Mapping[int, int], live: Iterable[int]) -> list[Notice]:
        """Take the drones' acked seqs (drone -> acked_command_seq, from their latest states) and
        which drones are live now; returns notices in plain words, each said once: a command
        acknowledged by every live drone, or not after the timeout."""
        live_set = frozenset(live)
        notices: list[Notice] = []
        for command in self.commands:
            for node, acked_seq in acked.items():
                if node not in command.acked_s and self.acknowledges(command, node, acked_seq):
                    command.acked_s[node] = now_s
            command.dropped = command.expected - live_set
            if command.complete():
                if command.said != "complete":
                    late = " (late)" if command.said == "overdue" else ""
                    command.said = "complete"
                    notices.append(Notice("info", command.summary(now_s, self.timeout_s) + late))
            elif command.overdue(now_s, self.timeout_s) and command.said != "overdue":
                command.said = "overdue"
                # said as of the timeout (the table shows the age growing)
                as_of_s = command.sent_s + self.timeout_s
                notices.append(Notice("warning", command.summary(as_of_s, self.timeout_s)))
        return notices

    def unacknowledged(self, now_s: float) -> list[SentCommand]:
        """Commands past the timeout that a live expected drone still has not acknowledged."""
        return [c for c in self.commands if c.overdue(now_s, self.timeout_s)]

    def waiting(self, now_s: float) -> list[SentCommand]:
        """Commands within the timeout that some live expected drone has not acknowledged yet."""
        return [c for c in self.commands if c.missing and not c.overdue(now_s, self.timeout_s)]
