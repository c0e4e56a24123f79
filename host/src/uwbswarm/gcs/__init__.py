"""The operator console (`uwbswarm gcs`): one operator, the whole swarm.

language: the command language (a line -> (kind, fields)); script: timed command files;
acks: who has acknowledged which command; status: a row per drone and the warnings;
console: all of it around the ground station's daemon, stepped by the realtime runner.
Everything but console.LineReader is pure: time is passed in.
"""

from __future__ import annotations

from .acks import AckTracker, Notice, SentCommand
from .language import COMMAND_KINDS, SHAPES, CommandSyntaxError, OperatorCommand, describe, parse_command
from .script import Script, ScriptError, ScriptLine, parse_script
from .status import Alert, DroneRow, drone_rows, flag_words, live_acks, warnings

__all__ = [
    "COMMAND_KINDS", "SHAPES", "AckTracker", "Alert", "CommandSyntaxError", "DroneRow", "Notice",
    "OperatorCommand", "Script", "ScriptError", "ScriptLine", "SentCommand", "describe", "drone_rows",
    "flag_words", "live_acks", "parse_command", "parse_script", "warnings",
]
