"""The daemon's board side against the real firmware on the emulated radio: connect, check the
board, read one distance matrix, localize, stream the drone's state for the swarm to hear."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from daemon_rig import ANCHORS, ORIGIN, field_scenario, node_binary
from uwbswarm.daemon.board_link import BoardLink, SerialTransport
from uwbswarm.daemon.daemon import Daemon, DaemonSettings
from uwbswarm_hil.scheduler import Scheduler


def test_daemon_connects_localizes_and_its_state_is_broadcast(tmp_path: Path) -> None:
    starts = [(10.0, 12.0, 0.2), (25.0, 8.0, 0.2)]
    scenario = field_scenario(starts, seconds=3.0)
    with Scheduler(scenario, node_binary(), tmp_path, seed=2) as sched:
        daemons = {}
        for index in (0, 3, 4):
            node = sched.nodes[index]
            settings = DaemonSettings(node_id=node.node_id, origin=ORIGIN, anchors_enu_m=ANCHORS,
                                      role="ground_station" if index == 0 else "drone")
            link = BoardLink(SerialTransport(node.serial_path), node_id=node.node_id)
            daemons[index] = Daemon(settings, link)
        t = 0.0
        while t < 2.5:
            t = round(t + 0.01, 6)
            sched.run_until_s(t)
            for daemon in daemons.values():
                daemon.step(t)
        for index, daemon in daemons.items():
            assert daemon.board.ready, (index, daemon.board.state, daemon.board.problem)
            assert daemon.board.counters.frames_rejected == 0
            assert daemon.timebase.synced
        # without a flight controller's altitude a drone near the anchors' plane could be above or
        # below it: the daemon says so instead of flying on one of the two (the shape is right)
        for index, start in zip((3, 4), starts, strict=True):
            est = daemons[index].estimate
            assert est is not None and not est.ok and "reflection" in est.why, (index, est)
            assert est.data_age_s < 0.1
            k = est.node_ids.index(index)
            for anchor, where in ANCHORS.items():
                measured = np.linalg.norm(est.positions_enu_m[k] - est.positions_enu_m[anchor])
                assert abs(measured - np.linalg.norm(np.subtract(start, where))) < 0.1, (index, anchor)
        # the ground station hears the drones' states that their daemons gave their boards
        gs = daemons[0]
        assert {3, 4} <= set(gs.table.peers), sorted(gs.table.peers)
        # "GPS accuracy unknown" is what drone 3's daemon says without a flight controller; a
        # board left alone broadcasts zeros
        assert gs.table.peers[3].state.gps_hacc_cm == 65535
