"""What the operator sees of each drone, and what should worry them, in plain words.

A row per drone from the ground station daemon's range table (each peer's latest broadcast
state, when it was heard) and its swarm estimate (positions and their uncertainty, in the ENU
frame of the ground station), plus the distance to the drone's target when a plan is known
(`targets`, node -> target ENU position, filled from the PLAN messages heard). Flags a drone's
state reports are only believed while that state is fresh; a silent drone is said to be silent
rather than shown with its last flags.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from uwbswarm_protocol import DroneState, GpsFix, HealthFlags

from .acks import AckTracker

# A drone unheard for this long is silent (the swarm's LIVE_S in the design: 2 s, many rounds)
SILENT_AFTER_S = 2.0


class PeerLike(Protocol):
    state: DroneState
    swarm_s: float       # swarm time of the broadcast
    hops: int


class EstimateLike(Protocol):
    node_ids: tuple[int, ...]
    positions_enu_m: NDArray[np.float64]
    sigma_m: NDArray[np.float64]


@dataclass(frozen=True)
class DroneRow:
    node_id: int
    link_age_s: float | None           # since anything (range or state) was heard of it, swarm time
    state_age_s: float | None          # since its latest state was broadcast
    hops: int | None                   # how its state reached the ground station (0: directly)
    position_enu_m: tuple[float, float, float] | None   # the ground station's estimate
    sigma_m: float | None
    target_distance_m: float | None
    battery_pct: int | None            # None without a flight controller link
    gps_fix: str | None
    health: int | None
    flags: tuple[str, ...]             # health in words
    acked_seq: int | None

    @property
    def state_fresh(self) -> bool:
        return self.state_age_s is not None and self.state_age_s <= SILENT_AFTER_S

    @property
    def silent(self) -> bool:
        return self.link_age_s is None or self.link_age_s > SILENT_AFTER_S

    @property
    def live(self) -> bool:
        """Heard lately with a state (so its acknowledgements can be seen)."""
        return self.state_fresh and not self.silent


def flag_words(health: int) -> tuple[str, ...]:
    """The state's health flags in words: what is set, and the two that matter when missing."""
    h = HealthFlags(health)
    words = []
    if h & HealthFlags.ARMED:
        words.append("armed")
    if h & HealthFlags.AIRBORNE:
        words.append("airborne")
    if not h & HealthFlags.FC_LINK_OK:
        words.append("no fc link")
    if not h & HealthFlags.POSITION_OK:
        words.append("no position")
    if h & HealthFlags.GPS_DENIED:
        words.append("gps denied")
    if h & HealthFlags.LOW_BATTERY:
        words.append("low battery")
    if h & HealthFlags.FAILSAFE:
        words.append("failsafe")
    return tuple(words)


def _fix_word(fix: int) -> str:
    try:
        return {GpsFix.NONE: "none", GpsFix.FIX_2D: "2d", GpsFix.FIX_3D: "3d", GpsFix.DGPS: "dgps",
                GpsFix.RTK_FLOAT: "rtk float", GpsFix.RTK_FIXED: "rtk"}[GpsFix(fix)]
    except ValueError:
        return str(fix)


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def drone_rows(peers: Mapping[int, PeerLike], heard_s: Mapping[int, float], swarm_now_s: float | None,
               estimate: EstimateLike | None, *, exclude: Iterable[int] = (),
               targets: Mapping[int, NDArray[np.float64]] | None = None) -> list[DroneRow]:
    """One row per drone heard (peers and range partners, less `exclude`: the ground station and
    the surveyed beacons), by node id. swarm_now_s None: the swarm clock is not known yet, so
    ages are unknown."""
    skip = set(exclude)
    nodes = sorted((set(peers) | set(heard_s)) - skip)
    where = {} if estimate is None else {n: k for k, n in enumerate(estimate.node_ids)}
    rows = []
    for node in nodes:
        peer = peers.get(node)
        heard = heard_s.get(node, peer.swarm_s if peer is not None else None)
        link_age = None if swarm_now_s is None or heard is None else max(0.0, swarm_now_s - heard)
        state_age = None if swarm_now_s is None or peer is None else max(0.0, swarm_now_s - peer.swarm_s)
        position = sigma = distance = None
        if estimate is not None and node in where:
            p = np.asarray(estimate.positions_enu_m[where[node]], dtype=float)
            if np.isfinite(p).all():
                position = (float(p[0]), float(p[1]), float(p[2]))
                sigma = _finite_or_none(float(estimate.sigma_m[where[node]]))
                if targets is not None and node in targets:
                    distance = float(np.linalg.norm(p - np.asarray(targets[node], dtype=float)))
        battery = fix = health = acked = None
        flags: tuple[str, ...] = ()
        if peer is not None:
            s = peer.state
            health = int(s.health)
            flags = flag_words(health)
            fc_ok = bool(health & HealthFlags.FC_LINK_OK)
            battery = int(s.battery_pct) if fc_ok else None   # the drone sends 0 without its FC
            fix = _fix_word(int(s.gps_fix)) if fc_ok else None
            acked = int(s.acked_command_seq)
        rows.append(DroneRow(node, link_age, state_age, None if peer is None else int(peer.hops), position,
                             sigma, distance, battery, fix, health, flags, acked))
    return rows


def live_acks(rows: Iterable[DroneRow]) -> dict[int, int]:
    """drone -> acked seq, for the live drones (what AckTracker.sent and observe take)."""
    return {r.node_id: r.acked_seq for r in rows if r.live and r.acked_seq is not None}


class Alert(str):
    """A warning: its text in plain words, and a `key` that stays the same while the same thing
    is wrong (the text's numbers change: "silent for 2.1 s", "for 2.2 s"), to tell a new warning
    from one still going on."""

    key: str

    def __new__(cls, key: str, text: str) -> Alert:
        alert = super().__new__(cls, text)
        alert.key = key
        return alert


def warnings(rows: Iterable[DroneRow], tracker: AckTracker | None = None, now_s: float | None = None, *,
             min_separation_m: float | None = None) -> list[Alert]:
    """What should worry the operator now, one plain sentence each, drones in id order, then
    separation, then commands not acknowledged."""
    out: list[Alert] = []
    placed: list[tuple[int, NDArray[np.float64]]] = []
    for r in rows:
        n = r.node_id
        if r.link_age_s is None:
            continue  # no swarm clock yet: how old its data is cannot be told
        if r.silent:
            out.append(Alert(f"silent:{n}", f"drone {n} silent for {r.link_age_s:.1f} s"))
            continue
        if not r.state_fresh:
            out.append(Alert(f"no_state:{n}",
                             f"drone {n} is heard but sends no state (is its daemon running?)"))
        else:
            h = HealthFlags(r.health or 0)
            if not h & HealthFlags.FC_LINK_OK:
                out.append(Alert(f"fc_link:{n}", f"drone {n} has no link to its flight controller"))
            if h & HealthFlags.FAILSAFE:
                out.append(Alert(f"failsafe:{n}", f"drone {n}: its flight controller is in failsafe"))
            if h & HealthFlags.LOW_BATTERY:
                out.append(Alert(f"battery:{n}", f"drone {n} battery low"
                                 + ("" if r.battery_pct is None else f" ({r.battery_pct} %)")))
            if h & HealthFlags.GPS_DENIED:
                out.append(Alert(f"gps_denied:{n}", f"drone {n} GPS denied: it flies on UWB positions only"))
            if not h & HealthFlags.POSITION_OK:
                out.append(Alert(f"position:{n}", f"drone {n} position lost: its daemon has no UWB fix"))
        if r.position_enu_m is not None:
            placed.append((n, np.asarray(r.position_enu_m)))
    if min_separation_m is not None:
        for i in range(len(placed)):
            for j in range(i + 1, len(placed)):
                d = float(np.linalg.norm(placed[i][1] - placed[j][1]))
                if d < min_separation_m:
                    a, b = placed[i][0], placed[j][0]
                    out.append(Alert(f"separation:{a}:{b}", f"drones {a} and {b} only {d:.1f} m apart "
                                     f"(minimum {min_separation_m:g} m), as estimated"))
    if tracker is not None and now_s is not None:
        out += [Alert(f"command:{c.seq}", c.summary(now_s, tracker.timeout_s))
                for c in tracker.unacknowledged(now_s)]
    return out


def _num(x: float | None, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


TABLE_HEADER = (f"{'drone':>5} {'link':>6} {'hops':>4} {'east':>8} {'north':>8} {'up':>7} {'sigma':>6} "
                f"{'target':>7} {'batt':>5} {'gps':>5} {'ack':>5}  flags")


def table_row(r: DroneRow) -> str:
    e, n, u = r.position_enu_m if r.position_enu_m is not None else (None, None, None)
    link = "-" if r.link_age_s is None else f"{r.link_age_s:.1f}s"
    return (f"{r.node_id:>5} {link:>6} {_num(r.hops, 'd'):>4} {_num(e, '.1f'):>8} {_num(n, '.1f'):>8} "
            f"{_num(u, '.1f'):>7} {_num(r.sigma_m, '.2f'):>6} {_num(r.target_distance_m, '.1f'):>7} "
            f"{(_num(r.battery_pct, 'd') + '%') if r.battery_pct is not None else '-':>5} "
            f"{r.gps_fix or '-':>5} {_num(r.acked_seq, 'd'):>5}  {', '.join(r.flags) or '-'}")


def row_fields(r: DroneRow) -> dict[str, Any]:
    """A row as logfmt fields (uwbswarm.daemon.status.logfmt), units in the names."""
    return {"drone": r.node_id, "link_age_s": r.link_age_s, "hops": r.hops,
            "position_enu_m": None if r.position_enu_m is None else [round(x, 2) for x in r.position_enu_m],
            "sigma_m": r.sigma_m, "target_distance_m": r.target_distance_m, "battery_pct": r.battery_pct,
            "gps": r.gps_fix, "acked_seq": r.acked_seq, "flags": ",".join(r.flags) or None}
