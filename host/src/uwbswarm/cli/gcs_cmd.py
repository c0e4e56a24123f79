"""`uwbswarm gcs`: the operator console on the ground station's computer.

    uwbswarm gcs --config /etc/uwbswarm/ground-station.toml [--script FILE] [--status table|lines]

It runs the ground station's daemon (the same configuration as `uwbswarm host`, role
ground_station: board link, swarm estimate, MCAP log) and takes the operator's commands, one a
line, from the terminal (or a pipe), or timed from a script file (`at <seconds> <command>`,
seconds from the moment the board link is ready; the terminal is read too). Each command goes out
over the air with a sequence number, and the console shows which drones have acknowledged it,
with a row per drone (link age, estimated position and sigma, distance to target, battery,
health) and warnings in plain words. Commands:

    takeoff <altitude_m>
    form <shape> spacing <m> alt <m> centre <east_m> <north_m> [heading <deg>]
        shapes: polygon, pair, single, line, v, grid
    move <east_m> <north_m> [<up_m>]
    rotate <deg>            (clockwise seen from above)
    hold | rtl | land       (rtl: return and land)
    help | quit

It stops on quit, SIGINT or SIGTERM. A bad configuration or script is listed, one problem per
line, with exit status 2, before anything is opened.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time

from uwbswarm.cli._input import EXIT_BAD_INPUT, InputError, read_text


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = subparsers.add_parser(
        "gcs", help="the operator console: run the ground station and command the swarm",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", required=True, metavar="FILE",
                        help="the ground station's daemon configuration (TOML, role ground_station)")
    parser.add_argument("--script", metavar="FILE",
                        help="commands at times: one `at <seconds> <command>` a line, # comments")
    parser.add_argument("--status", choices=("table", "lines"), default=None,
                        help="a table redrawn in place, or logfmt lines (default: table on a terminal)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from uwbswarm.daemon.config import ConfigError, load_config
    from uwbswarm.daemon.daemon import Daemon
    from uwbswarm.daemon.runner import run as run_loop
    from uwbswarm.gcs.console import Console, LineReader
    from uwbswarm.gcs.script import Script, ScriptError, parse_script

    from .host_cmd import SetupError, open_board, open_recorder, settings_from_config

    try:
        config = load_config(args.config)
    except ConfigError as error:
        print(str(error), file=sys.stderr)
        return EXIT_BAD_INPUT
    if config.drone.role != "ground_station":
        print(f"{args.config}: drone.role: the console runs on the ground station (role = "
              f"\"ground_station\"), this configuration is a {config.drone.role}'s", file=sys.stderr)
        return EXIT_BAD_INPUT
    script: Script | None = None
    if args.script is not None:
        try:
            script = parse_script(read_text(args.script, args.script), args.script)
        except (InputError, ScriptError) as error:
            print(str(error), file=sys.stderr)
            return EXIT_BAD_INPUT

    try:
        board = open_board(config, args.config)
    except SetupError as error:
        print(str(error), file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        recorder = open_recorder(config, args.config, suffix="-gcs", console="gcs",
                                 script=str(args.script or ""))
    except SetupError as error:
        print(str(error), file=sys.stderr)
        board.close()
        return EXIT_BAD_INPUT
    mode = args.status or ("table" if sys.stdout.isatty() else "lines")
    daemon = Daemon(settings_from_config(config), board, None, recorder)
    reader = None
    try:
        reader = LineReader(sys.stdin.fileno())
    except (OSError, ValueError, AttributeError):
        reader = None  # no stdin at all (closed): the script alone
    console = Console(daemon, sys.stdout, mode, script=script,
                      read_lines=None if reader is None else reader.read_lines,
                      min_separation_m=config.swarm.limits.min_separation_m,
                      echoes_input=sys.stdin is not None and sys.stdin.isatty())
    stop = {"requested": False}

    def request_stop(signum: int, _frame: object) -> None:
        stop["requested"] = True

    signal.signal(signal.SIGTERM, request_stop)
    signal.signal(signal.SIGINT, request_stop)
    try:
        run_loop(daemon, clock=time.monotonic, sleep=time.sleep,
                 should_stop=lambda: stop["requested"] or console.stop_requested, printer=console)  # type: ignore[arg-type]
    finally:
        if reader is not None:
            reader.close()
        board.close()
        recorder.close()
    return 0
