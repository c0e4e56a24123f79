"""Who is live and who leads, from the range table's peer states and the own drone's flags."""

from __future__ import annotations

from uwbswarm.daemon.range_table import RangeTable
from uwbswarm.swarm import LIVE_S, LiveSet, leader_of
from uwbswarm_protocol import DroneState, HealthFlags, PeerState, PeerStates

FLYING = HealthFlags.FC_LINK_OK | HealthFlags.POSITION_OK | HealthFlags.AIRBORNE
ROUND_S = 0.025


def _hear(table: RangeTable, now_s: float, health: dict[int, HealthFlags]) -> None:
    table.add_peer_states(PeerStates(swarm_time_us=round(now_s * 1e6), states=[
        PeerState(node_id=node, age_ms=0, hops=1, state=DroneState(health=flags))
        for node, flags in health.items()]))


def test_leader_is_the_lowest_live_id() -> None:
    assert leader_of([5, 3, 9]) == 3
    assert leader_of([]) is None
    assert LiveSet.of([7, 2, 4], 0.0).leader == 2


def test_live_needs_fc_link_position_airborne_and_no_failsafe() -> None:
    table = RangeTable(own_id=4)
    _hear(table, 10.0, {1: FLYING, 2: FLYING & ~HealthFlags.POSITION_OK, 3: FLYING & ~HealthFlags.FC_LINK_OK,
                        5: FLYING | HealthFlags.FAILSAFE, 6: FLYING | HealthFlags.GPS_DENIED,
                        7: FLYING & ~HealthFlags.AIRBORNE, 0: FLYING})
    live = LiveSet.build(table.peers, 10.5, own_id=4, own_health=FLYING, exclude={0})
    assert live.ids == (1, 4, 6)          # 0 is the ground station: excluded whatever it says
    assert live.leader == 1 and 4 in live and len(live) == 3
    on_ground = LiveSet.build(table.peers, 10.5, own_id=4, own_health=FLYING, exclude={0},
                              require_airborne=False)
    assert on_ground.ids == (1, 4, 6, 7)
    # the own drone counts as heard now, and only with its own flags
    assert 4 not in LiveSet.build(table.peers, 10.5, own_id=4, own_health=HealthFlags.FC_LINK_OK)
    # a node that is no drone (the ground station) passes no own health
    assert LiveSet.build(table.peers, 10.5, own_id=0, own_health=None).ids == (1, 6)


def test_a_silent_leader_is_replaced_within_live_s_plus_one_round() -> None:
    """Nodes 1, 2, 3 broadcast every round; node 1's board falls silent at 20 s. Every node runs
    the same rule on what it hears: node 2 leads from the first round after LIVE_S."""
    tables = {node: RangeTable(own_id=node) for node in (2, 3)}
    silent_from_s = 20.0
    leaders: dict[int, list[tuple[float, int | None]]] = {2: [], 3: []}
    t = 0.0
    for k in range(round(30.0 / ROUND_S)):
        t = k * ROUND_S
        for own, table in tables.items():
            heard = {node: FLYING for node in (1, 2, 3) if node != own and (node != 1 or t < silent_from_s)}
            _hear(table, t, heard)
            leaders[own].append((t, LiveSet.build(table.peers, t, own_id=own, own_health=FLYING).leader))
    last_heard_s = silent_from_s - ROUND_S
    for own in (2, 3):
        first_new = next(t for t, leader in leaders[own] if leader == 2)
        assert all(leader == 1 for t, leader in leaders[own] if t < first_new)
        assert all(leader == 2 for t, leader in leaders[own] if t >= first_new)
        assert last_heard_s + LIVE_S - 1e-6 <= first_new <= last_heard_s + LIVE_S + ROUND_S + 1e-6, first_new
