"""Board time and swarm time on the daemon's clock, from the board's time_sync messages.

Each time_sync pairs the board's clock and swarm time at one instant; the daemon notes when it
received it on its own clock. A message cannot arrive before it was sent, so the reception times
lie above the true line by the link's latency (serial transmission, the board's queue, the
daemon's polling): the fit is a least-squares slope through the recent pairs, shifted down to
their lower envelope, which the least-delayed message pins. A jump in the pairs (a board reboot,
a new timing node taking over the swarm's time) starts the fit again.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from uwbswarm_protocol import TimeSync

WINDOW = 256           # pairs kept for the fit: about 25 s at 10 reports per second
JUMP_S = 0.05          # a pair this far off the fit is a new clock, or (late) a stall
LATE_RUN_IS_JUMP = 5   # this many late pairs in a row: the clock jumped forward
MIN_RATE, MAX_RATE = 0.999, 1.001  # crystals are within 1000 ppm of the daemon's clock


def _slope(xs: np.ndarray, ys: np.ndarray) -> float:
    xc = xs - xs.mean()
    return float(np.dot(xc, ys - ys.mean()) / np.dot(xc, xc))


class ClockFit:
    """y = rate * x + offset from pairs whose y runs late by a non-negative delay."""

    def __init__(self) -> None:
        self._x: deque[float] = deque(maxlen=WINDOW)
        self._y: deque[float] = deque(maxlen=WINDOW)
        self.rate = 1.0
        self.offset = 0.0
        self.resets = 0
        self._late_run = 0

    @property
    def ready(self) -> bool:
        return len(self._x) >= 1

    def add(self, x: float, y: float) -> None:
        if self._x:
            off_s = y - self.map(x)
            # Early beyond the fit, or a clock running backwards: the clock itself jumped. Late:
            # usually latency (a daemon that stalled), which the fit must not learn from; only
            # when it persists is it a jump.
            late = off_s > JUMP_S
            self._late_run = self._late_run + 1 if late else 0
            if x <= self._x[-1] or off_s < -JUMP_S or self._late_run >= LATE_RUN_IS_JUMP:
                self._x.clear()
                self._y.clear()
                self._late_run = 0
                self.resets += 1
            elif late:
                return
        self._x.append(x)
        self._y.append(y)
        xs = np.fromiter(self._x, dtype=np.float64)
        ys = np.fromiter(self._y, dtype=np.float64)
        if xs.size >= 8 and xs[-1] - xs[0] > 1.0:
            rate = _slope(xs, ys)
            # refit through the least-delayed quarter: latency only ever adds, so those pairs
            # lie closest to the true line
            residual = ys - rate * xs
            low = residual <= np.quantile(residual, 0.25)
            if low.sum() >= 4 and np.ptp(xs[low]) > 0.5:
                rate = _slope(xs[low], ys[low])
            self.rate = min(MAX_RATE, max(MIN_RATE, rate))
        else:
            self.rate = 1.0
        self.offset = float(np.min(ys - self.rate * xs))

    def map(self, x: float) -> float:
        return self.rate * x + self.offset

    def inverse(self, y: float) -> float:
        return (y - self.offset) / self.rate


@dataclass(frozen=True)
class SyncState:
    synced: bool
    timing_node_id: int
    round_number: int
    clock_offset_ppb: int


class TimeBase:
    """Maps the board's clock and swarm time (both in seconds here) to the daemon's clock."""

    def __init__(self) -> None:
        self.board = ClockFit()   # board_s -> daemon s
        self.swarm = ClockFit()   # swarm_s -> daemon s
        self.last: SyncState | None = None
        self.last_received_s: float | None = None

    def observe(self, sync: TimeSync, received_s: float) -> None:
        self.board.add(sync.board_time_us * 1e-6, received_s)
        if sync.synced:
            previous = self.last
            if previous is not None and previous.synced and previous.timing_node_id != sync.timing_node_id:
                self.swarm = ClockFit()  # another node's round timing: a new swarm clock
            self.swarm.add(sync.swarm_time_us * 1e-6, received_s)
        self.last = SyncState(bool(sync.synced), sync.timing_node_id, sync.round_number,
                              sync.clock_offset_ppb)
        self.last_received_s = received_s

    @property
    def synced(self) -> bool:
        return self.last is not None and self.last.synced and self.swarm.ready

    def swarm_to_local_s(self, swarm_s: float) -> float:
        return self.swarm.map(swarm_s)

    def local_to_swarm_s(self, local_s: float) -> float:
        return self.swarm.inverse(local_s)

    def board_to_local_s(self, board_s: float) -> float:
        return self.board.map(board_s)
