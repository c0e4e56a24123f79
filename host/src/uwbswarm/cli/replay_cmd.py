"""`uwbswarm replay LOG.mcap [LOG2.mcap ...]`: rerun localization from a drone's log and compare.

Every /localization/input message of a log is the arguments of one localize() call the daemon
made; this reruns the call and compares the positions with the /localization/output the
daemon recorded. Per log it prints the cycles compared, the largest and the RMS position
difference, the worst cycle, and every cycle beyond the tolerance. A log cut short by a killed
daemon is replayed up to its last flush (the line says so).

Exit status: 0 when every cycle of every log agrees within --tolerance-m (default 1e-6 m); 1
when some cycle does not; 2 when a log is missing, not MCAP, has no /localization/input, or
holds an input that is not a valid localize() call.
"""

from __future__ import annotations

import argparse
import math
import sys

from uwbswarm.cli._input import EXIT_BAD_INPUT
from uwbswarm.record import LogError, read_log
from uwbswarm.record.replay import DEFAULT_TOLERANCE_M, ReplayError, ReplaySummary, replay_log

EXIT_DISAGREES = 1
MAX_LISTED = 10


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = subparsers.add_parser(
        "replay", help="rerun localization from MCAP logs and compare with what was recorded",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("logs", metavar="LOG.mcap", nargs="+", help="logs written by uwbswarm host")
    parser.add_argument("--tolerance-m", type=_tolerance, default=DEFAULT_TOLERANCE_M,
                        metavar="M", help="largest position difference that agrees "
                        f"(metres, default {DEFAULT_TOLERANCE_M:g})")
    parser.set_defaults(func=run)


def _tolerance(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number of metres >= 0, got {text}")
    return value


def run(args: argparse.Namespace) -> int:
    status = 0
    for path in args.logs:
        try:
            log = read_log(path)
            summary = replay_log(log, args.tolerance_m)
        except (LogError, ReplayError) as error:
            print(f"uwbswarm: error: {error}", file=sys.stderr)
            status = max(status, EXIT_BAD_INPUT)
            continue
        print(f"{path}: {log.recovery}")
        for line in summary_lines(summary):
            print(f"  {line}")
        if not summary.agrees:
            status = max(status, EXIT_DISAGREES)
    return status


def _metres(value: float) -> str:
    return "-" if math.isinf(value) else f"{value:.3g} m"


def summary_lines(summary: ReplaySummary) -> list[str]:
    lines = [f"{summary.compared} cycles compared of {summary.inputs} localization inputs"
             + (f" ({summary.without_output} without a recorded output)" if summary.without_output else "")
             + (f" ({summary.refused_both} refused in flight and now)" if summary.refused_both else "")]
    worst = summary.worst
    if worst is not None:
        finite = [c for c in summary.cycles if not c.problem]
        max_diff = max((c.max_diff_m for c in finite), default=0.0)
        rms = (math.sqrt(sum(c.rms_diff_m ** 2 for c in finite) / len(finite)) if finite else 0.0)
        lines.append(f"position difference: max {_metres(max_diff)}, RMS {_metres(rms)}; worst "
                     f"cycle {worst.index} at t={worst.t_s:.3f} s"
                     + (f" ({worst.problem})" if worst.problem else ""))
    bad = summary.disagreements
    if not bad:
        lines.append(f"agrees within {summary.tolerance_m:g} m")
        return lines
    lines.append(f"DISAGREES: {len(bad)} of {summary.compared} cycles beyond "
                 f"{summary.tolerance_m:g} m or otherwise different")
    for cycle in bad[:MAX_LISTED]:
        what = cycle.problem or f"max {_metres(cycle.max_diff_m)}, RMS {_metres(cycle.rms_diff_m)}"
        lines.append(f"  cycle {cycle.index} at t={cycle.t_s:.3f} s: {what}")
    if len(bad) > MAX_LISTED:
        lines.append(f"  ... and {len(bad) - MAX_LISTED} more")
    return lines
