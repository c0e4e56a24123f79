"""Everything the board tells about the swarm, as one distance matrix with ages.

Own ranges (ranging_report), the ranges other nodes measured (relayed_ranges) and the peers'
broadcast states (peer_states) arrive at different times and ages; each is stamped in swarm
time (the instant the distance belongs to), so the freshest measurement of a pair wins whoever
measured it. A snapshot gives the matrix over the nodes heard, with each entry's age at a given
swarm time; entries older than the caller's limit are left out rather than used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from uwbswarm_protocol import DroneState, PeerStates, RangingReport, RelayedRanges

FUTURE_TOLERANCE_S = 0.05  # stamps this far after their message's time (or the query's) are not believed
MIN_SIGMA_M = 0.02  # the board's sigma over few rounds can read 0; a range is never that sure
DEFAULT_SIGMA_M = 0.1


@dataclass(frozen=True)
class RangeEntry:
    distance_m: float
    sigma_m: float
    swarm_s: float      # the instant the distance belongs to
    measured_by: int
    hops: int           # 0: this board's own range
    nlos: bool


@dataclass(frozen=True)
class PeerState:
    state: DroneState
    swarm_s: float      # when the peer broadcast it
    hops: int


@dataclass(frozen=True)
class Snapshot:
    """The matrix at one swarm time: node ids sorted, NaN where there is no usable range."""

    swarm_s: float
    node_ids: tuple[int, ...]
    distance_m: NDArray[np.float64]
    sigma_m: NDArray[np.float64]
    age_s: NDArray[np.float64]

    def index(self, node_id: int) -> int:
        return self.node_ids.index(node_id)

    def ranges_of(self, node_id: int) -> int:
        if node_id not in self.node_ids:
            return 0
        return int(np.isfinite(self.distance_m[self.index(node_id)]).sum()) - 1  # not the diagonal


class RangeTable:
    def __init__(self, own_id: int) -> None:
        self.own_id = own_id
        self.pairs: dict[tuple[int, int], RangeEntry] = {}
        self.peers: dict[int, PeerState] = {}
        self.heard_s: dict[int, float] = {}   # node -> swarm time of its latest range or state
        self.rejected = 0

    def clear(self) -> None:
        """Forget every stamp: the swarm clock they were taken on is gone (a new timing node)."""
        self.pairs.clear()
        self.peers.clear()
        self.heard_s.clear()

    def _put(self, a: int, b: int, entry: RangeEntry, message_swarm_s: float) -> None:
        # a distance belongs to the message's round or before it; one stamped later would pin
        # its pair as "freshest" against every later measurement
        if a == b or entry.swarm_s > message_swarm_s + FUTURE_TOLERANCE_S:
            self.rejected += 1
            return
        key = (a, b) if a < b else (b, a)
        old = self.pairs.get(key)
        if old is None or entry.swarm_s >= old.swarm_s:
            self.pairs[key] = entry
        for node in key:
            self.heard_s[node] = max(self.heard_s.get(node, float("-inf")), entry.swarm_s)

    def add_report(self, report: RangingReport) -> None:
        base_s = report.swarm_time_us * 1e-6
        for r in report.ranges:
            self._put(self.own_id, r.peer_id, RangeEntry(
                max(r.distance_mm, 0) * 1e-3, max(r.sigma_mm * 1e-3, MIN_SIGMA_M),
                base_s + r.valid_at_offset_us * 1e-6, self.own_id, 0,
                bool(int(r.flags) & 0x4)), base_s)

    def add_relayed(self, relayed: RelayedRanges) -> None:
        base_s = relayed.swarm_time_us * 1e-6
        for r in relayed.ranges:
            self._put(r.node_a, r.node_b, RangeEntry(
                max(r.distance_mm, 0) * 1e-3, max(r.sigma_mm * 1e-3, MIN_SIGMA_M),
                base_s + r.valid_at_offset_us * 1e-6, r.node_a, r.hops, False), base_s)

    def add_peer_states(self, states: PeerStates) -> None:
        base_s = states.swarm_time_us * 1e-6
        for p in states.states:
            at_s = base_s - p.age_ms * 1e-3
            old = self.peers.get(p.node_id)
            if old is None or at_s >= old.swarm_s:
                self.peers[p.node_id] = PeerState(p.state, at_s, p.hops)
            self.heard_s[p.node_id] = max(self.heard_s.get(p.node_id, float("-inf")), at_s)

    def forget(self, node_id: int) -> None:
        self.pairs = {k: v for k, v in self.pairs.items() if node_id not in k}
        self.peers.pop(node_id, None)
        self.heard_s.pop(node_id, None)

    def snapshot(self, swarm_s: float, max_age_s: float, nodes: tuple[int, ...] | None = None) -> Snapshot:
        """Ranges no older than max_age_s at swarm_s, over `nodes` (default: every node that has
        a usable range, plus this board)."""
        fresh = {k: e for k, e in self.pairs.items()
                 if -FUTURE_TOLERANCE_S <= swarm_s - e.swarm_s <= max_age_s}
        if nodes is None:
            ids = {self.own_id}
            for a, b in fresh:
                ids.update((a, b))
            nodes = tuple(sorted(ids))
        where = {node: k for k, node in enumerate(nodes)}
        n = len(nodes)
        d = np.full((n, n), np.nan)
        s = np.full((n, n), np.nan)
        age = np.full((n, n), np.nan)
        np.fill_diagonal(d, 0.0)
        for (a, b), e in fresh.items():
            if a in where and b in where:
                i, j = where[a], where[b]
                d[i, j] = d[j, i] = e.distance_m
                s[i, j] = s[j, i] = e.sigma_m
                age[i, j] = age[j, i] = swarm_s - e.swarm_s
        return Snapshot(swarm_s, tuple(nodes), d, s, age)
