"""The operator's command language: one line of words, one command for the whole swarm.

    takeoff <altitude_m>
    form <shape> spacing <m> alt <m> centre <east_m> <north_m> [heading <deg>]
    move <east_m> <north_m> [<up_m>]
    rotate <deg>                      (positive: clockwise seen from above)
    hold | rtl | land

A line parses into (kind, fields); the fields are the keyword arguments of
Daemon.send_command for that kind, in the units their names carry. A line that does not parse
raises CommandSyntaxError naming the word that is wrong, so an operator (or a script's author)
sees what to fix rather than a command the swarm half-understood.

The value ranges are what the over-the-air bodies carry (uwbswarm.daemon.commands: decimetres in
u16, centimetres in i32/i16, centidegrees in i16/u16): a value they cannot hold is refused here,
in words, before anything is sent.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from typing import Any, NamedTuple

from uwbswarm_protocol import CommandKind

COMMAND_KINDS: dict[str, CommandKind] = {
    "takeoff": CommandKind.TAKEOFF,
    "form": CommandKind.FORM,
    "move": CommandKind.MOVE,
    "rotate": CommandKind.ROTATE,
    "hold": CommandKind.HOLD,
    "rtl": CommandKind.RETURN_AND_LAND,
    "land": CommandKind.LAND,
}
ALIASES = {"return": "rtl"}
# the shape codes of the FORM body (design: polygon 0, pair 1, single 2, line 3, v 4, grid 5)
SHAPES = ("polygon", "pair", "single", "line", "v", "grid")
_FORM_KEYS = {"spacing": "spacing", "alt": "alt", "altitude": "alt", "heading": "heading",
              "centre": "centre", "center": "centre"}

MIN_ALTITUDE_M, MAX_ALTITUDE_M = 1.0, 6000.0   # as the bodies take them: a formation on the ground is none
MIN_SPACING_M, MAX_SPACING_M = 0.1, 6553.5     # u16 decimetres
MAX_HORIZONTAL_M = 100_000.0  # well inside i32 centimetres (21 474 km); no swarm flies further
MAX_UP_M = 327.67            # i16 centimetres
MAX_ROTATE_DEG = 180.0       # i16 centidegrees hold 327.67; a larger turn is the other way round

USAGE = {
    "takeoff": "takeoff <altitude_m>",
    "form": "form <shape> spacing <m> alt <m> centre <east_m> <north_m> [heading <deg>]",
    "move": "move <east_m> <north_m> [<up_m>]",
    "rotate": "rotate <deg>",
    "hold": "hold",
    "rtl": "rtl",
    "land": "land",
}
HELP = "commands:\n" + "\n".join(f"  {text}" for text in USAGE.values()) + f"\nshapes: {', '.join(SHAPES)}"


class CommandSyntaxError(ValueError):
    """A line that is not a command; the text names the wrong word (`word`, None when a word is
    missing) and what was expected."""

    def __init__(self, text: str, word: str | None = None) -> None:
        super().__init__(text)
        self.word = word


class OperatorCommand(NamedTuple):
    kind: str                 # a key of COMMAND_KINDS
    fields: dict[str, Any]    # Daemon.send_command's keyword arguments for the kind

    @property
    def command_kind(self) -> CommandKind:
        return COMMAND_KINDS[self.kind]


def _did_you_mean(word: str, choices: tuple[str, ...] | list[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _number(kind: str, what: str, word: str | None, check: Callable[[float], str | None]) -> float:
    if word is None:
        raise CommandSyntaxError(f"{kind}: missing {what} (usage: {USAGE[kind]})")
    try:
        value = float(word)
    except ValueError:
        raise CommandSyntaxError(f"{kind}: '{word}' is not a number ({what})", word) from None
    if not math.isfinite(value):
        raise CommandSyntaxError(f"{kind}: '{word}' is not a finite number ({what})", word)
    problem = check(value)
    if problem:
        raise CommandSyntaxError(f"{kind}: '{word}' ({what}) {problem}", word)
    return value


def _within(limit: float, unit: str) -> Callable[[float], str | None]:
    return lambda v: None if abs(v) <= limit else f"is out of range (at most {limit:g} {unit} either way)"


def _between(low: float, high: float, unit: str) -> Callable[[float], str | None]:
    def check(v: float) -> str | None:
        if v < low:
            return f"is too small (at least {low:g} {unit})"
        return None if v <= high else f"is too large (at most {high:g} {unit})"
    return check


def _word(words: list[str], i: int) -> str | None:
    return words[i] if i < len(words) else None


def _any(value: float) -> str | None:
    return None


def _no_more(kind: str, words: list[str]) -> None:
    if words:
        raise CommandSyntaxError(f"{kind}: unexpected '{words[0]}' (usage: {USAGE[kind]})", words[0])


def _form(words: list[str]) -> dict[str, Any]:
    if not words:
        raise CommandSyntaxError(f"form: missing the shape ({', '.join(SHAPES)}; usage: {USAGE['form']})")
    shape, rest = words[0].lower(), words[1:]
    if shape not in SHAPES:
        raise CommandSyntaxError(f"form: '{words[0]}' is not a shape{_did_you_mean(shape, SHAPES)}; "
                                 f"shapes: {', '.join(SHAPES)}", words[0])
    given: dict[str, list[float]] = {}
    i = 0
    while i < len(rest):
        word = rest[i]
        key = _FORM_KEYS.get(word.lower())
        if key is None:
            hint = _did_you_mean(word.lower(), list(_FORM_KEYS))
            raise CommandSyntaxError(f"form: unknown word '{word}'{hint} (usage: {USAGE['form']})", word)
        if key in given:
            raise CommandSyntaxError(f"form: '{word}' given twice", word)
        if key == "centre":
            given[key] = [_number("form", f"the centre's {axis} in metres", _word(rest, i + k),
                                  _within(MAX_HORIZONTAL_M, "m")) for k, axis in ((1, "east"), (2, "north"))]
            i += 3
            continue
        what, check = {"spacing": ("the spacing in metres", _between(MIN_SPACING_M, MAX_SPACING_M, "m")),
                       "alt": ("the altitude in metres", _between(MIN_ALTITUDE_M, MAX_ALTITUDE_M, "m")),
                       "heading": ("the heading in degrees", _any)}[key]
        given[key] = [_number("form", what, _word(rest, i + 1), check)]
        i += 2
    missing = [f"'{k} {hint}'" for k, hint in (("spacing", "<m>"), ("alt", "<m>"),
                                               ("centre", "<east_m> <north_m>")) if k not in given]
    if missing:
        raise CommandSyntaxError(f"form: missing {', '.join(missing)} (usage: {USAGE['form']})")
    altitude_m = given["alt"][0]
    east_m, north_m = given["centre"]
    heading_deg = given.get("heading", [0.0])[0] % 360.0
    return {"shape": shape, "spacing_m": given["spacing"][0], "altitude_m": altitude_m,
            "centre_enu_m": (east_m, north_m, altitude_m), "heading_deg": heading_deg}


def parse_command(line: str) -> OperatorCommand:
    """One operator command from a line of words (case-insensitive keywords, '#' starts a
    comment). Raises CommandSyntaxError for anything else, an empty line included."""
    words = line.split("#", 1)[0].split()
    if not words:
        raise CommandSyntaxError("empty line: no command")
    first = words[0].lower()
    kind = ALIASES.get(first, first)
    rest = words[1:]
    if kind not in COMMAND_KINDS:
        raise CommandSyntaxError(f"'{words[0]}' is not a command{_did_you_mean(first, list(COMMAND_KINDS))}; "
                                 f"commands: {', '.join(COMMAND_KINDS)}", words[0])
    fields: dict[str, Any]
    if kind == "takeoff":
        fields = {"altitude_m": _number(kind, "the altitude in metres", _word(rest, 0),
                                        _between(MIN_ALTITUDE_M, MAX_ALTITUDE_M, "m"))}
        _no_more(kind, rest[1:])
    elif kind == "form":
        fields = _form(rest)
    elif kind == "move":
        east = _number(kind, "the distance east in metres", _word(rest, 0), _within(MAX_HORIZONTAL_M, "m"))
        north = _number(kind, "the distance north in metres", _word(rest, 1), _within(MAX_HORIZONTAL_M, "m"))
        up = 0.0 if len(rest) < 3 else _number(kind, "the distance up in metres", rest[2],
                                               _within(MAX_UP_M, "m"))
        _no_more(kind, rest[3:])
        fields = {"by_enu_m": (east, north, up)}
    elif kind == "rotate":
        fields = {"by_deg": _number(kind, "the turn in degrees", _word(rest, 0),
                                    _within(MAX_ROTATE_DEG, "degrees"))}
        _no_more(kind, rest[1:])
    else:
        fields = {}
        _no_more(kind, rest)
    return OperatorCommand(kind, fields)


def describe(command: OperatorCommand) -> str:
    """The command as a line of the language again (what the console shows it sent)."""
    f = command.fields
    if command.kind == "takeoff":
        return f"takeoff {f['altitude_m']:g}"
    if command.kind == "form":
        e, n, _ = f["centre_enu_m"]
        return (f"form {f['shape']} spacing {f['spacing_m']:g} alt {f['altitude_m']:g} centre {e:g} {n:g} "
                f"heading {f['heading_deg']:g}")
    if command.kind == "move":
        e, n, u = f["by_enu_m"]
        return f"move {e:g} {n:g}" + (f" {u:g}" if u else "")
    if command.kind == "rotate":
        return f"rotate {f['by_deg']:g}"
    return command.kind
