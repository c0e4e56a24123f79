"""The operator's command language and its scripts: what each line means, every error naming the
word that is wrong, and a script handing out its commands at their times."""

from __future__ import annotations

import pytest
from uwbswarm.gcs.language import COMMAND_KINDS, CommandSyntaxError, describe, parse_command
from uwbswarm.gcs.script import ScriptError, parse_script
from uwbswarm_protocol import CommandKind


@pytest.mark.parametrize(("line", "kind", "fields"), [
    ("takeoff 30", "takeoff", {"altitude_m": 30.0}),
    ("TakeOff 12.5  # to the first level", "takeoff", {"altitude_m": 12.5}),
    ("form polygon spacing 15 alt 30 heading 0 centre 50 50", "form",
     {"shape": "polygon", "spacing_m": 15.0, "altitude_m": 30.0, "centre_enu_m": (50.0, 50.0, 30.0),
      "heading_deg": 0.0}),
    # keywords in any order, 'center' and 'altitude' too; heading taken modulo 360, default 0
    ("form V center -5 3 altitude 20 spacing 10 heading -90", "form",
     {"shape": "v", "spacing_m": 10.0, "altitude_m": 20.0, "centre_enu_m": (-5.0, 3.0, 20.0),
      "heading_deg": 270.0}),
    ("form grid spacing 8 alt 25 centre 0 0", "form",
     {"shape": "grid", "spacing_m": 8.0, "altitude_m": 25.0, "centre_enu_m": (0.0, 0.0, 25.0),
      "heading_deg": 0.0}),
    ("move 100 0", "move", {"by_enu_m": (100.0, 0.0, 0.0)}),
    ("move -20 35.5 -4", "move", {"by_enu_m": (-20.0, 35.5, -4.0)}),
    ("rotate 30", "rotate", {"by_deg": 30.0}),
    ("rotate -180", "rotate", {"by_deg": -180.0}),
    ("hold", "hold", {}),
    ("rtl", "rtl", {}),
    ("return", "rtl", {}),
    ("land", "land", {}),
])
def test_good_lines(line: str, kind: str, fields: dict[str, object]) -> None:
    command = parse_command(line)
    assert command == (kind, fields)
    k, f = command  # a (kind, fields) pair
    assert (k, f) == (kind, fields)
    assert parse_command(describe(command)) == command  # what the console shows parses back


def test_kinds_map_onto_the_protocol() -> None:
    assert COMMAND_KINDS == {"takeoff": CommandKind.TAKEOFF, "form": CommandKind.FORM,
                             "move": CommandKind.MOVE, "rotate": CommandKind.ROTATE,
                             "hold": CommandKind.HOLD, "rtl": CommandKind.RETURN_AND_LAND,
                             "land": CommandKind.LAND}
    assert parse_command("rtl").command_kind is CommandKind.RETURN_AND_LAND


@pytest.mark.parametrize(("line", "word", "message"), [
    ("takof 30", "takof", "'takof' is not a command (did you mean 'takeoff'?); commands: takeoff, form, "
                          "move, rotate, hold, rtl, land"),
    ("fly 3", "fly", "'fly' is not a command; commands:"),
    ("takeoff", None, "takeoff: missing the altitude in metres (usage: takeoff <altitude_m>)"),
    ("takeoff abc", "abc", "takeoff: 'abc' is not a number (the altitude in metres)"),
    ("takeoff nan", "nan", "takeoff: 'nan' is not a finite number (the altitude in metres)"),
    ("takeoff 0.5", "0.5", "takeoff: '0.5' (the altitude in metres) is too small (at least 1 m)"),
    ("takeoff 7000", "7000", "takeoff: '7000' (the altitude in metres) is too large (at most 6000 m)"),
    ("takeoff 30 40", "40", "takeoff: unexpected '40' (usage: takeoff <altitude_m>)"),
    ("form", None, "form: missing the shape (polygon, pair, single, line, v, grid;"),
    ("form hexagon spacing 15", "hexagon", "form: 'hexagon' is not a shape; shapes: polygon, pair, single, "
                                           "line, v, grid"),
    ("form polygn spacing 15", "polygn", "form: 'polygn' is not a shape (did you mean 'polygon'?)"),
    ("form polygon spcing 15 alt 30 centre 0 0", "spcing",
     "form: unknown word 'spcing' (did you mean 'spacing'?)"),
    ("form polygon spacing 15 spacing 3", "spacing", "form: 'spacing' given twice"),
    ("form polygon spacing -1 alt 30 centre 0 0", "-1",
     "form: '-1' (the spacing in metres) is too small (at least 0.1 m)"),
    ("form polygon spacing 15 alt x centre 0 0", "x", "form: 'x' is not a number (the altitude in metres)"),
    ("form polygon spacing 15 alt 30", None, "form: missing 'centre <east_m> <north_m>'"),
    ("form polygon centre 5", None, "form: missing the centre's north in metres"),
    ("form polygon spacing 15 centre 0 0", None, "form: missing 'alt <m>'"),
    ("form line spacing 5 alt 30 centre 0 0 heading east", "east",
     "form: 'east' is not a number (the heading in degrees)"),
    ("move 100", None, "move: missing the distance north in metres"),
    ("move 100 0 500", "500", "move: '500' (the distance up in metres) is out of range (at most 327.67 m"),
    ("move 1 2 3 4", "4", "move: unexpected '4'"),
    ("rotate", None, "rotate: missing the turn in degrees"),
    ("rotate 270", "270",
     "rotate: '270' (the turn in degrees) is out of range (at most 180 degrees either way)"),
    ("hold now", "now", "hold: unexpected 'now' (usage: hold)"),
    ("land here", "here", "land: unexpected 'here'"),
    ("   # only a comment", None, "empty line: no command"),
])
def test_bad_lines_name_the_wrong_word(line: str, word: str | None, message: str) -> None:
    with pytest.raises(CommandSyntaxError) as caught:
        parse_command(line)
    assert str(caught.value).startswith(message), str(caught.value)
    assert caught.value.word == word


SCRIPT = """\
# the demo, shortened
at 0 takeoff 30
at 20   form polygon spacing 15 alt 30 centre 50 50   # hexagon for six
at 20 hold
at 60.5 move 100 0

at 90 land
"""


def test_script_hands_out_each_command_once_at_its_time() -> None:
    script = parse_script(SCRIPT, "demo.gcs")
    assert [(line.at_s, line.command.kind, line.line_no) for line in script.lines] == [
        (0.0, "takeoff", 2), (20.0, "form", 3), (20.0, "hold", 4), (60.5, "move", 5), (90.0, "land", 7)]
    assert script.lines[1].text == "form polygon spacing 15 alt 30 centre 50 50"
    assert script.next_at_s == 0.0
    assert [d.command.kind for d in script.due(0.0)] == ["takeoff"]
    assert script.due(0.0) == [] and script.due(19.99) == []   # nothing twice, nothing early
    assert [d.command.kind for d in script.due(20.0)] == ["form", "hold"]
    assert script.next_at_s == 60.5
    assert [d.command.kind for d in script.due(200.0)] == ["move", "land"]   # a late step sends all due
    assert script.done and script.next_at_s is None and script.due(1e9) == []


def test_a_bad_script_lists_every_bad_line_with_its_number() -> None:
    text = ("at 0 takeoff 30\n"
            "takeoff 30\n"
            "at soon land\n"
            "at 10 takof 30\n"
            "at 5 hold\n"
            "at -1 hold\n"
            "at 20\n"
            "at\n"
            "at 30 form polygon spacing 15 alt 30\n"
            "at 40 land\n")
    with pytest.raises(ScriptError) as caught:
        parse_script(text, "ops.gcs")
    assert caught.value.problems == [
        "ops.gcs:2: 'takeoff': a line starts with 'at <seconds>' (at 5 takeoff 30)",
        "ops.gcs:3: 'soon' is not a time in seconds from the start (0 or more)",
        "ops.gcs:4: 'takof' is not a command (did you mean 'takeoff'?); commands: takeoff, form, move, "
        "rotate, hold, rtl, land",
        # line 5 is in order: line 4 was refused, so the last good time is 0
        "ops.gcs:6: '-1' is not a time in seconds from the start (0 or more)",
        "ops.gcs:7: at 20: no command after the time",
        "ops.gcs:8: 'at' without the time in seconds (at 5 takeoff 30)",
        "ops.gcs:9: form: missing 'centre <east_m> <north_m>' (usage: form <shape> spacing <m> alt <m> "
        "centre <east_m> <north_m> [heading <deg>])",
    ]
    with pytest.raises(ScriptError) as caught:
        parse_script("at 10 hold\nat 5 land\n", "order.gcs")
    assert caught.value.problems == [
        "order.gcs:2: at 5 is before the line above it (at 10); lines go in time order"]


def test_an_empty_script_is_a_script_with_nothing_to_do() -> None:
    script = parse_script("# nothing yet\n\n")
    assert script.done and script.lines == ()
