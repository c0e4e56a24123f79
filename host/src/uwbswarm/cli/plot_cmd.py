"""`uwbswarm plot LOG.mcap [LOG2.mcap ...] --out DIR`: PNG plots of drones' logs.

Give each drone's log (one log per drone). Written into DIR (created if needed):

    trajectories-<log>.png   every node's tracked path from above (/estimate/tracks), the true
                             paths dashed (/truth, emulation), the plan's targets as x (/plan)
    formation-error.png      each drone's distance from its place over time (/formation/error)
    range-error-<log>.png    per pair: measured distance (/ranges) minus the true distance
                             (/truth at the nearest time), or without truth minus the distance
                             of the estimated positions (/estimate/tracks)

It prints the files written. --only draws some of the plots (trajectories, formation, ranges).

Exit status: 0 when every plot asked for was drawn; 2 when a log cannot be read or lacks the
topics a plot needs (the message says which; the plots that can be drawn are drawn).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uwbswarm.cli._input import EXIT_BAD_INPUT
from uwbswarm.record import LogError, read_log
from uwbswarm.record.plot import PLOT_KINDS, write_plots


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = subparsers.add_parser(
        "plot", help="PNG plots of MCAP logs: trajectories, formation error, range error",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("logs", metavar="LOG.mcap", nargs="+", help="logs written by uwbswarm host")
    parser.add_argument("--out", metavar="DIR", required=True, type=Path,
                        help="directory for the PNG files")
    parser.add_argument("--only", metavar="KINDS", type=_kinds, default=PLOT_KINDS,
                        help=f"comma-separated plots to draw (default: {','.join(PLOT_KINDS)})")
    parser.set_defaults(func=run)


def _kinds(text: str) -> tuple[str, ...]:
    kinds = tuple(k.strip() for k in text.split(",") if k.strip())
    unknown = [k for k in kinds if k not in PLOT_KINDS]
    if unknown or not kinds:
        raise argparse.ArgumentTypeError(f"expected some of {', '.join(PLOT_KINDS)}, got {text!r}")
    return kinds


def run(args: argparse.Namespace) -> int:
    status = 0
    logs = []
    for path in args.logs:
        try:
            logs.append(read_log(path))
        except LogError as error:
            print(f"uwbswarm: error: {error}", file=sys.stderr)
            status = EXIT_BAD_INPUT
    if not logs:
        return EXIT_BAD_INPUT
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        print(f"uwbswarm: error: {args.out}: cannot create the directory: {error.strerror}",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    for log in logs:
        if not log.complete:
            print(f"{log.path}: {log.recovery}", file=sys.stderr)
    try:
        report = write_plots(logs, args.out, args.only)
    except OSError as error:
        print(f"uwbswarm: error: {args.out}: cannot write: {error.strerror}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for path in report.written:
        print(path)
    for note in report.notes:
        print(f"uwbswarm: note: {note}", file=sys.stderr)
    for missing in report.missing:
        print(f"uwbswarm: error: {missing}", file=sys.stderr)
    if report.missing:
        status = EXIT_BAD_INPUT
    return status
