"""The realtime loop: step the daemon on a clock it is given, show its state, stop on request.

The clock and the sleep are parameters (the command passes time.monotonic and time.sleep), so
the loop itself is testable with a fake clock and reads no wall clock of its own.
"""

from __future__ import annotations

from collections.abc import Callable

from .daemon import Daemon
from .status import StatusPrinter

STEP_S = 0.005  # how often the links are read: a serial report waits at most this long


def run(daemon: Daemon, *, clock: Callable[[], float], sleep: Callable[[float], None],
        should_stop: Callable[[], bool], printer: StatusPrinter, step_s: float = STEP_S) -> int:
    """Step until should_stop(); returns the number of steps. Events and status go to printer."""
    steps = 0
    shown = 0
    next_s = clock()
    while not should_stop():
        now_s = clock()
        daemon.step(now_s)
        steps += 1
        for t, level, text in daemon.events.items[shown:]:
            printer.event(t, level, text)
        shown = len(daemon.events.items)
        if shown > 1000:  # keep memory bounded on a long flight: what was shown is in the MCAP log
            del daemon.events.items[:shown]
            shown = 0
        printer.status(now_s, daemon.status(now_s))
        next_s += step_s
        delay = next_s - clock()
        if delay > 0:
            sleep(delay)
        else:
            next_s = clock()  # overran: do not try to catch up in a burst
    return steps
