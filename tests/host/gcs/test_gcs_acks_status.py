"""Who has acknowledged the operator's commands (a drone that drops out is not waited for, stale
numbers from before a restart do not count), and the rows and warnings built from synthetic
peer states."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from uwbswarm.gcs.acks import AckTracker, Notice
from uwbswarm.gcs.status import (
    SILENT_AFTER_S,
    drone_rows,
    flag_words,
    live_acks,
    row_fields,
    table_row,
    warnings,
)
from uwbswarm_protocol import DroneState, GpsFix, HealthFlags

FLYING = HealthFlags.FC_LINK_OK | HealthFlags.ARMED | HealthFlags.AIRBORNE | HealthFlags.POSITION_OK


def test_all_acknowledge_then_the_notice_is_said_once() -> None:
    tracker = AckTracker(timeout_s=3.0)
    tracker.sent(1, "takeoff", 10.0, {3: 0, 4: 0, 5: 0}, "takeoff 30")
    assert tracker.observe(10.1, {3: 0, 4: 0, 5: 0}, [3, 4, 5]) == []
    assert tracker.waiting(10.1)[0].missing == [3, 4, 5]
    assert tracker.observe(10.3, {3: 1, 4: 1, 5: 0}, [3, 4, 5]) == []
    assert tracker.commands[0].summary(10.3, 3.0) == (
        "command 1 (takeoff 30): 2 of 3 acknowledged, waiting for drone 5")
    assert tracker.observe(10.5, {3: 1, 4: 1, 5: 1}, [3, 4, 5]) == [
        Notice("info", "command 1 (takeoff 30): acknowledged by all 3 live drones in 0.5 s")]
    assert tracker.observe(20.0, {3: 1, 4: 1, 5: 1}, [3, 4, 5]) == []   # said once
    assert tracker.unacknowledged(20.0) == [] and tracker.waiting(20.0) == []


def test_who_has_not_after_the_timeout_and_a_drone_that_drops_out() -> None:
    tracker = AckTracker(timeout_s=3.0)
    tracker.sent(7, "land", 0.0, {2: 6, 3: 6, 4: 6}, "land")
    assert tracker.observe(1.0, {2: 7, 3: 6, 4: 6}, [2, 3, 4]) == []
    notices = tracker.observe(3.0, {2: 7, 3: 6, 4: 6}, [2, 3, 4])
    assert notices == [Notice("warning", "command 7 (land): NOT acknowledged after 3.0 s by drones 3, 4 "
                                         "(1 of 3 have it)")]
    assert [c.seq for c in tracker.unacknowledged(3.0)] == [7]
    # drone 4 falls silent: no longer waited for; drone 3 then acknowledges: complete, late
    assert tracker.observe(4.0, {2: 7, 3: 6, 4: 6}, [2, 3]) == []
    assert tracker.commands[0].missing == [3]
    assert tracker.observe(5.0, {2: 7, 3: 7, 4: 6}, [2, 3]) == [
        Notice("info", "command 7 (land): acknowledged by all 2 live drones in 5.0 s, "
                       "dropped out: drone 4 (late)")]
    assert tracker.unacknowledged(5.0) == []
    # drone 4 comes back without it: waited for again
    tracker.observe(6.0, {2: 7, 3: 7, 4: 6}, [2, 3, 4])
    assert tracker.commands[0].missing == [4] and tracker.unacknowledged(6.0)[0].seq == 7


def test_a_later_command_acknowledges_the_earlier_one() -> None:
    tracker = AckTracker()
    tracker.sent(4, "takeoff", 0.0, {1: 3}, "takeoff 30")
    tracker.sent(5, "hold", 1.0, {1: 3}, "hold")
    tracker.observe(1.5, {1: 5}, [1])   # missed 4, has 5: it acts on the last, so 4 is done with too
    assert [c.missing for c in tracker.commands] == [[], []]


def test_numbers_from_before_a_restart_or_not_yet_sent_do_not_count() -> None:
    tracker = AckTracker(timeout_s=3.0)
    # the console restarted: its count begins at 1 again, the drones still show 57 and 2
    tracker.sent(1, "hold", 0.0, {3: 57, 4: 2}, "hold")
    tracker.observe(0.5, {3: 57, 4: 2}, [3, 4])
    assert tracker.commands[0].missing == [3, 4]
    tracker.sent(2, "land", 1.0, {3: 57, 4: 2}, "land")
    tracker.observe(1.5, {3: 57, 4: 2}, [3, 4])
    # 57: never sent by this console; 2: what drone 4 showed before 2 went out
    assert [c.missing for c in tracker.commands] == [[3, 4], [3, 4]]
    tracker.observe(2.0, {3: 2, 4: 2}, [3, 4])
    assert [c.missing for c in tracker.commands] == [[4], [4]]


def test_the_count_wraps_from_65535_to_1() -> None:
    tracker = AckTracker()
    tracker.sent(65535, "hold", 0.0, {1: 65534})
    tracker.sent(1, "land", 0.1, {1: 65534})
    tracker.observe(0.5, {1: 1}, [1])
    assert [c.missing for c in tracker.commands] == [[], []]


def test_a_command_no_drone_heard() -> None:
    tracker = AckTracker()
    tracker.sent(1, "takeoff", 0.0, {}, "takeoff 30")
    assert tracker.observe(0.1, {}, []) == [
        Notice("info", "command 1 (takeoff 30): no drone was heard when it was sent")]


def test_only_the_last_commands_are_kept() -> None:
    tracker = AckTracker(keep=3)
    for seq in range(1, 8):
        tracker.sent(seq, "hold", float(seq), {})
    assert [c.seq for c in tracker.commands] == [5, 6, 7]


# ------------------------------------------------------------------ rows and warnings


@dataclass
class Peer:
    state: DroneState
    swarm_s: float
    hops: int = 0


@dataclass
class Est:
    node_ids: tuple[int, ...]
    positions_enu_m: np.ndarray
    sigma_m: np.ndarray


def state(health: HealthFlags, *, battery: int = 80, acked: int = 0,
          fix: GpsFix = GpsFix.FIX_3D) -> DroneState:
    return DroneState(health=health, battery_pct=battery, acked_command_seq=acked, gps_fix=fix)


def swarm() -> tuple[dict[int, Peer], dict[int, float], Est]:
    peers = {
        3: Peer(state(FLYING, acked=4), 99.9),
        4: Peer(state(FLYING | HealthFlags.LOW_BATTERY | HealthFlags.GPS_DENIED, battery=17, acked=4),
                99.8, 1),
        5: Peer(state(HealthFlags.FC_LINK_OK, acked=3), 99.9),                 # on the ground, no fix
        6: Peer(state(FLYING, acked=2), 96.0),                                 # silent for 4 s
        7: Peer(state(HealthFlags(0), battery=0, acked=4, fix=GpsFix.NONE), 99.9),  # FC link lost
    }
    heard = {0: 100.0, 1: 100.0, 3: 99.9, 4: 99.8, 5: 99.9, 6: 96.0, 7: 99.9, 8: 99.5}   # 8: ranges only
    est = Est((0, 1, 3, 4, 5, 6, 7, 8),
              np.array([[0, 0, 1.5], [40, 0, 1.2], [10, 10, 30], [13, 10, 30], [np.nan] * 3,
                        [30, 30, 30], [50, 0, 20], [60, 0, 1]], dtype=float),
              np.array([0.0, 0.0, 0.12, 0.2, np.nan, 0.5, 0.3, np.inf]))
    return peers, heard, est


def test_rows_from_peer_states_and_the_estimate() -> None:
    peers, heard, est = swarm()
    rows = drone_rows(peers, heard, 100.0, est, exclude=(0, 1), targets={3: np.array([10.0, 14.0, 30.0])})
    assert [r.node_id for r in rows] == [3, 4, 5, 6, 7, 8]
    r3, r4, r5, r6, r7, r8 = rows
    assert r3.link_age_s is not None and abs(r3.link_age_s - 0.1) < 1e-9
    assert r3.position_enu_m == (10.0, 10.0, 30.0) and r3.sigma_m == 0.12
    assert r3.target_distance_m is not None and abs(r3.target_distance_m - 4.0) < 1e-9
    assert r4.target_distance_m is None   # no plan known for it
    assert r3.flags == ("armed", "airborne") and r3.battery_pct == 80 and r3.gps_fix == "3d"
    assert r4.flags == ("armed", "airborne", "gps denied", "low battery") and r4.hops == 1
    assert r5.position_enu_m is None and r5.flags == ("no position",)
    assert r6.silent and not r6.live and r6.acked_seq == 2
    assert r7.flags == ("no fc link", "no position") and r7.battery_pct is None and r7.gps_fix is None
    assert r8.state_age_s is None and r8.acked_seq is None and r8.sigma_m is None and not r8.live
    assert live_acks(rows) == {3: 4, 4: 4, 5: 3, 7: 4}
    assert table_row(r3).split()[:4] == ["3", "0.1s", "0", "10.0"]
    fields = row_fields(r4)
    assert fields["flags"] == "armed,airborne,gps denied,low battery" and fields["battery_pct"] == 17


def test_warnings_in_plain_words() -> None:
    peers, heard, est = swarm()
    rows = drone_rows(peers, heard, 100.0, est, exclude=(0, 1))
    tracker = AckTracker(timeout_s=3.0)
    tracker.sent(5, "land", 10.0, live_acks(rows), "land")
    tracker.observe(14.0, {3: 5, 4: 5, 5: 3, 7: 5}, [r.node_id for r in rows if r.live])
    said = warnings(rows, tracker, 14.0, min_separation_m=5.0)
    assert said == [
        "drone 4 battery low (17 %)",
        "drone 4 GPS denied: it flies on UWB positions only",
        "drone 5 position lost: its daemon has no UWB fix",
        f"drone 6 silent for {100.0 - 96.0:.1f} s",
        "drone 7 has no link to its flight controller",
        "drone 7 position lost: its daemon has no UWB fix",
        "drone 8 is heard but sends no state (is its daemon running?)",
        "drones 3 and 4 only 3.0 m apart (minimum 5 m), as estimated",
        "command 5 (land): NOT acknowledged after 4.0 s by drone 5 (3 of 4 have it)",
    ]
    assert [a.key for a in said] == ["battery:4", "gps_denied:4", "position:5", "silent:6", "fc_link:7",
                                     "position:7", "no_state:8", "separation:3:4", "command:5"]
    # the key stays while the same thing is wrong, whatever the numbers say
    later = warnings(drone_rows(peers, heard, 101.0, est, exclude=(0, 1)))
    assert "silent:6" in [a.key for a in later] and "drone 6 silent for 5.0 s" in later


def test_silence_and_no_clock() -> None:
    # just inside the limit is live, just past it is silent
    peers = {3: Peer(state(FLYING), 100.0 - SILENT_AFTER_S)}
    heard = {3: 100.0 - SILENT_AFTER_S}
    assert drone_rows(peers, heard, 100.0, None)[0].live
    assert drone_rows(peers, heard, 100.001, None)[0].silent
    # without a swarm clock nothing can be said of ages: no row is live, no warning made up
    rows = drone_rows(peers, heard, None, None)
    assert rows[0].link_age_s is None and not rows[0].live and warnings(rows) == []


def test_flag_words() -> None:
    assert flag_words(int(FLYING)) == ("armed", "airborne")
    assert flag_words(0) == ("no fc link", "no position")
    assert flag_words(int(FLYING | HealthFlags.FAILSAFE)) == ("armed", "airborne", "failsafe")
