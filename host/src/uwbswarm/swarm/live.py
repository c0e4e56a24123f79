"""Which drones are in the swarm now, and who leads: rules every node applies alike.

A drone is live when its broadcast state was heard within LIVE_S with its flight controller
link and its position both OK, airborne (for plans), and not in failsafe. Every node sees the
same broadcast flags (within a round or two of each other), so every node derives the same set
and the same leader: the lowest live id. A leader whose board falls silent or whose flight
controller fails drops out of everyone's set LIVE_S after its last good state, so the next id
takes over within LIVE_S plus one round (the round that carries the news).
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass

from uwbswarm_protocol import HealthFlags

from uwbswarm.daemon.range_table import PeerState

LIVE_S = 2.0
REQUIRED = HealthFlags.FC_LINK_OK | HealthFlags.POSITION_OK


def leader_of(live_ids: Iterable[int]) -> int | None:
    """The lowest live drone id, None when none is live."""
    return min(live_ids, default=None)


def is_live(health: HealthFlags | int, *, require_airborne: bool = True) -> bool:
    """Whether a drone with these health flags takes part (when heard recently enough)."""
    flags = int(health)
    needed = int(REQUIRED) | (int(HealthFlags.AIRBORNE) if require_airborne else 0)
    return flags & needed == needed and not flags & int(HealthFlags.FAILSAFE)


@dataclass(frozen=True)
class LiveSet:
    """The live drones at swarm time `swarm_s` (ids sorted) and when each was last heard."""

    swarm_s: float
    ids: tuple[int, ...]
    heard_s: Mapping[int, float]

    @property
    def leader(self) -> int | None:
        return leader_of(self.ids)

    def __contains__(self, node_id: object) -> bool:
        return node_id in self.ids

    def __len__(self) -> int:
        return len(self.ids)

    @classmethod
    def build(cls, peers: Mapping[int, PeerState], now_swarm_s: float, *, own_id: int | None = None,
              own_health: HealthFlags | int | None = None, exclude: Collection[int] = (),
              require_airborne: bool = True, live_s: float = LIVE_S) -> LiveSet:
        """From a RangeTable's `peers` (node -> PeerState, stamped when the peer broadcast it)
        and this node's own health flags (this node counts as heard now; pass own_health None
        on a node that is not a drone, e.g. the ground station). `exclude`: nodes that are never
        swarm drones (anchors, the ground station), whatever they broadcast."""
        heard: dict[int, float] = {}
        for node, peer in peers.items():
            if node in exclude or node == own_id:
                continue
            age_s = now_swarm_s - peer.swarm_s
            if age_s <= live_s and is_live(peer.state.health, require_airborne=require_airborne):
                heard[int(node)] = peer.swarm_s
        if own_id is not None and own_health is not None and own_id not in exclude \
                and is_live(own_health, require_airborne=require_airborne):
            heard[int(own_id)] = now_swarm_s
        return cls(float(now_swarm_s), tuple(sorted(heard)), heard)

    @classmethod
    def of(cls, ids: Iterable[int], now_swarm_s: float) -> LiveSet:
        """A live set given directly (tests, or a daemon that decides liveness itself)."""
        chosen = sorted({int(i) for i in ids})
        return cls(float(now_swarm_s), tuple(chosen), dict.fromkeys(chosen, float(now_swarm_s)))
