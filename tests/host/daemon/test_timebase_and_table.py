"""The daemon's clock mapping and distance matrix: what the board's messages become."""

from __future__ import annotations

import numpy as np
import pytest
from uwbswarm.daemon.range_table import RangeTable
from uwbswarm.daemon.timebase import TimeBase
from uwbswarm_protocol import (
    DroneState,
    PeerState,
    PeerStates,
    RangeEntry,
    RangingReport,
    RelayedRange,
    RelayedRanges,
    TimeSync,
)


def test_time_base_recovers_offset_and_rate_under_latency(seed: int) -> None:
    rng = np.random.default_rng(seed)
    base = TimeBase()
    rate = 1 + 30e-6  # the daemon's clock runs 30 ppm fast against the board's
    for k in range(200):
        board_s = 5.0 + 0.1 * k
        swarm_s = board_s + 1234.5
        latency_s = 0.001 + rng.exponential(0.004)
        received_s = 100.0 + rate * board_s + latency_s
        base.observe(TimeSync(board_time_us=round(board_s * 1e6), swarm_time_us=round(swarm_s * 1e6),
                              round_number=k, timing_node_id=0, synced=1, clock_offset_ppb=0), received_s)
    probe_board_s = 30.0
    truth_local_s = 100.0 + rate * probe_board_s
    # the lower envelope sits within the smallest latency (1 ms plus a little) of the truth
    assert abs(base.board_to_local_s(probe_board_s) - truth_local_s - 0.001) < 0.0015, seed
    assert abs(base.swarm_to_local_s(probe_board_s + 1234.5) - truth_local_s - 0.001) < 0.0015, seed
    assert base.local_to_swarm_s(base.swarm_to_local_s(1260.0)) == pytest.approx(1260.0)


def test_time_base_starts_again_when_the_timing_node_changes() -> None:
    base = TimeBase()
    for k in range(20):
        base.observe(TimeSync(board_time_us=k * 100_000, swarm_time_us=10**9 + k * 100_000, round_number=k,
                              timing_node_id=0, synced=1, clock_offset_ppb=0), 50.0 + 0.1 * k)
    # node 0 is gone; node 1 keeps the rounds with its own swarm time, 77 s behind
    for k in range(20, 25):
        base.observe(TimeSync(board_time_us=k * 100_000, swarm_time_us=10**9 - 77 * 10**6 + k * 100_000,
                              round_number=k, timing_node_id=1, synced=1, clock_offset_ppb=0), 50.0 + 0.1 * k)
    assert base.swarm_to_local_s(1000.0 - 77 + 2.4) == pytest.approx(52.4, abs=1e-6)
    assert base.synced


def test_unsynced_board_gives_no_swarm_time() -> None:
    base = TimeBase()
    base.observe(TimeSync(board_time_us=1, swarm_time_us=0, round_number=0, timing_node_id=3, synced=0,
                          clock_offset_ppb=0), 1.0)
    assert not base.synced


def _report(swarm_us: int, peers: dict[int, int], offset_us: int = 0) -> RangingReport:
    return RangingReport(round_number=1, swarm_time_us=swarm_us, ranges=[
        RangeEntry(peer_id=p, distance_mm=d, sigma_mm=30, rssi_cdbm=-8000, fp_power_cdbm=-8200, nlos_score=0,
                   valid_at_offset_us=offset_us, rounds_in_average=1, flags=0) for p, d in peers.items()])


def test_table_merges_own_and_relayed_ranges_freshest_first() -> None:
    table = RangeTable(own_id=2)
    table.add_report(_report(10_000_000, {0: 10_000, 1: 20_000}))
    table.add_relayed(RelayedRanges(swarm_time_us=10_050_000, ranges=[
        RelayedRange(node_a=0, node_b=1, distance_mm=15_000, sigma_mm=40, valid_at_offset_us=-20_000, hops=1),
        # an older copy of our own pair, measured by the peer: the fresher own range stays
        RelayedRange(node_a=0, node_b=2, distance_mm=10_400, sigma_mm=40, valid_at_offset_us=-60_000, hops=1),
    ]))
    snap = table.snapshot(10.1, max_age_s=0.5)
    assert snap.node_ids == (0, 1, 2)
    assert snap.distance_m[2, 0] == pytest.approx(10.0)
    assert snap.distance_m[0, 1] == pytest.approx(15.0)
    assert snap.age_s[0, 1] == pytest.approx(0.07)
    assert snap.sigma_m[0, 1] == pytest.approx(0.04)
    # later, the ranges age out of the window instead of being used
    old = table.snapshot(10.7, max_age_s=0.5)
    assert old.node_ids == (2,) and old.ranges_of(2) == 0


def test_table_keeps_peer_states_with_their_age() -> None:
    table = RangeTable(own_id=0)
    table.add_peer_states(PeerStates(swarm_time_us=5_000_000, states=[
        PeerState(node_id=4, age_ms=200, hops=1, state=DroneState(altitude_cm=3050))]))
    assert table.peers[4].swarm_s == pytest.approx(4.8)
    assert table.peers[4].state.altitude_cm == 3050
    # an older copy relayed later does not replace it
    table.add_peer_states(PeerStates(swarm_time_us=5_100_000, states=[
        PeerState(node_id=4, age_ms=900, hops=2, state=DroneState(altitude_cm=100))]))
    assert table.peers[4].state.altitude_cm == 3050


def test_time_base_ignores_a_stalled_daemon_but_follows_a_jump() -> None:
    base = TimeBase()

    def sync(k: int, received_s: float, swarm_offset_s: float = 0.0) -> None:
        swarm_us = round((k * 0.1 + swarm_offset_s) * 1e6)
        base.observe(TimeSync(board_time_us=k * 100_000, swarm_time_us=swarm_us, round_number=k,
                              timing_node_id=0, synced=1, clock_offset_ppb=0), received_s)

    for k in range(30):
        sync(k, 10.0 + 0.1 * k)
    sync(30, 10.0 + 3.0 + 0.3)  # read 300 ms late (the daemon stalled): not a new clock
    assert base.swarm.resets == 0 and base.swarm_to_local_s(3.0) == pytest.approx(13.0)
    for k in range(31, 40):  # the swarm clock itself jumped 2 s back (a new timing node), and stays
        sync(k, 10.0 + 0.1 * k, swarm_offset_s=-2.0)
    assert base.swarm.resets == 1 and base.swarm_to_local_s(3.9 - 2.0) == pytest.approx(13.9)


def test_table_refuses_stamps_after_their_message_and_can_be_cleared() -> None:
    table = RangeTable(own_id=2)
    table.add_relayed(RelayedRanges(swarm_time_us=10_000_000, ranges=[
        RelayedRange(node_a=0, node_b=1, distance_mm=15_000, sigma_mm=40, valid_at_offset_us=2_000_000_000,
                     hops=1)]))
    assert table.rejected == 1 and not table.pairs
    table.add_report(_report(10_000_000, {0: 10_000}))
    assert table.snapshot(10.1, 0.5).ranges_of(2) == 1
    # a query from before the stamp (a clock that stepped back) does not count it as fresh
    assert table.snapshot(9.0, 0.5).ranges_of(2) == 0
    table.clear()
    assert table.snapshot(10.1, 0.5).ranges_of(2) == 0
