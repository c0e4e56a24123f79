"""Operator scripts: commands at given times, for rehearsals and unattended runs.

    # the demo, from the moment the ground station's board is ready
    at 0    takeoff 30
    at 20   form polygon spacing 15 alt 30 centre 50 50
    at 60   move 100 0
    at 90   land

One command per line, `at <seconds> <command>`, seconds from the start of the script and never
decreasing (a line out of order is more likely a typo than a wish); `#` starts a comment. A
script is checked whole before anything flies: every bad line is listed, with its number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .language import CommandSyntaxError, OperatorCommand, parse_command


class ScriptError(ValueError):
    """A script that does not parse; `problems` has one `NAME:LINE: text` per bad line."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("\n".join(problems))
        self.problems = problems


@dataclass(frozen=True)
class ScriptLine:
    at_s: float
    command: OperatorCommand
    line_no: int
    text: str


class Script:
    """The lines of a script and how far it has got; `due(elapsed_s)` hands out each line once,
    when its time has come (time is passed in)."""

    def __init__(self, lines: list[ScriptLine]) -> None:
        self.lines = tuple(lines)
        self._next = 0

    @property
    def done(self) -> bool:
        return self._next >= len(self.lines)

    @property
    def next_at_s(self) -> float | None:
        return None if self.done else self.lines[self._next].at_s

    def due(self, elapsed_s: float) -> list[ScriptLine]:
        start = self._next
        while self._next < len(self.lines) and self.lines[self._next].at_s <= elapsed_s:
            self._next += 1
        return list(self.lines[start:self._next])


def parse_script(text: str, name: str = "script") -> Script:
    problems: list[str] = []
    lines: list[ScriptLine] = []
    last_s = 0.0
    for line_no, raw in enumerate(text.splitlines(), start=1):
        words = raw.split("#", 1)[0].split()
        if not words:
            continue
        where = f"{name}:{line_no}"
        if words[0].lower() != "at":
            problems.append(f"{where}: '{words[0]}': a line starts with 'at <seconds>' (at 5 takeoff 30)")
            continue
        if len(words) < 2:
            problems.append(f"{where}: 'at' without the time in seconds (at 5 takeoff 30)")
            continue
        try:
            at_s = float(words[1])
        except ValueError:
            at_s = math.nan
        if not math.isfinite(at_s) or at_s < 0:
            problems.append(f"{where}: '{words[1]}' is not a time in seconds from the start (0 or more)")
            continue
        if at_s < last_s:
            problems.append(f"{where}: at {words[1]} is before the line above it (at {last_s:g}); "
                            "lines go in time order")
            continue
        command_text = " ".join(words[2:])
        if not command_text:
            problems.append(f"{where}: at {words[1]}: no command after the time")
            continue
        try:
            command = parse_command(command_text)
        except CommandSyntaxError as error:
            problems.append(f"{where}: {error}")
            continue
        last_s = at_s
        lines.append(ScriptLine(at_s, command, line_no, command_text))
    if problems:
        raise ScriptError(problems)
    return Script(lines)
