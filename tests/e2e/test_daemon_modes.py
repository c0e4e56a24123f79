"""The daemon without GPS (UWB positions as external navigation), with a PX4 autopilot in
Offboard, and the closed loop's reproducibility: same seed, same flight, byte for byte."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
from daemon_rig import ANCHORS, ORIGIN, field_scenario, node_binary
from uwbswarm.formation import plan_formation
from uwbswarm_hil.closed_loop import ClosedLoop, DroneSpec
from uwbswarm_hil.flight import VehicleParams
from uwbswarm_protocol import CommandKind

START = (18.0, 12.0, 0.1)


def fly(tmp_path: Path, params: VehicleParams, *, seconds: float, position_source: str = "gps",
        autopilot: str = "ardupilot", seed: int = 4, move_to: tuple[float, float] | None = None,
        record: bool = False) -> tuple[ClosedLoop, list[np.ndarray]]:
    """Take off at 1 s over the air, optionally fly to `move_to` once airborne; returns the loop
    (stopped) and the drone's true position every second."""
    scenario = field_scenario([START], seconds=seconds)
    drone = DroneSpec(node_index=3, system_id=4, vehicle_params=params, position_source=position_source,
                      autopilot=autopilot)
    track: list[np.ndarray] = []
    with ClosedLoop(scenario, node_binary(), tmp_path, [drone], ORIGIN, ANCHORS, seed=seed,
                    horizon_s=seconds + 2.0, record=record) as loop:
        loop.run_until_s(1.0)
        assert loop.ground is not None
        loop.ground.send_command(CommandKind.TAKEOFF, loop.now_s, altitude_m=8.0)
        rig = loop.rigs[0]
        moved = False
        while loop.now_s < seconds - 1e-9:
            loop.run_until_s(loop.now_s + 1.0)
            track.append(np.array(rig.vehicle.true_position_enu_m))
            if move_to is not None and not moved and rig.daemon.mission.phase == "airborne":
                here = rig.daemon.estimate.own_enu_m
                swarm_now = rig.daemon.timebase.local_to_swarm_s(loop.now_s)
                plan = plan_formation(here[None, :], shape="single", spacing_m=None, altitude_m=10.0,
                                      center_enu=list(move_to), start_time_s=swarm_now + 0.5)
                rig.daemon.follow_plan(plan, [3], loop.now_s, plan_id=1)
                moved = True
    return loop, track


def test_gps_denied_drone_flies_on_its_uwb_position(tmp_path: Path) -> None:
    params = VehicleParams(ekf_ready_s=4.0, arming_ready_s=3.0, gps_denied=True)
    loop, track = fly(tmp_path, params, seconds=34.0, position_source="uwb", move_to=(30.0, 20.0))
    rig = loop.rigs[0]
    said = [text for _, _, text in rig.daemon.events.items]
    assert rig.daemon.mission.phase == "airborne", said[-8:]
    assert rig.vehicle.gps_denied and rig.vehicle.ekf_origin is not None
    # it reached the plan's target, flying on the positions the daemon sent it
    truth = track[-1]
    assert np.linalg.norm(truth[:2] - np.array([30.0, 20.0])) < 1.0, truth
    assert abs(truth[2] - 10.0) < 1.0, truth
    # and the copter's own estimate (fed by our external navigation) stayed near the truth
    assert np.linalg.norm(rig.vehicle.estimate_enu_m - truth) < 0.6


def test_px4_takes_off_and_enters_offboard_after_the_stream(tmp_path: Path) -> None:
    params = VehicleParams(personality="px4", ekf_ready_s=4.0, arming_ready_s=3.0)
    loop, track = fly(tmp_path, params, seconds=34.0, autopilot="px4", move_to=(28.0, 6.0))
    rig = loop.rigs[0]
    said = [text for _, _, text in rig.daemon.events.items]
    assert rig.vehicle.mode == "OFFBOARD", (rig.vehicle.mode, said[-8:])
    assert np.linalg.norm(track[-1][:2] - np.array([28.0, 6.0])) < 1.5, track[-1]


def _summary(loop: ClosedLoop, track: list[np.ndarray]) -> dict[str, Any]:
    rig = loop.rigs[0]
    # the pty a board gets is the kernel's choice, not the run's
    events = [(round(t, 6), level, re.sub(r"/dev/pts/[0-9]+", "PTY", text))
              for t, level, text in rig.daemon.events.items]
    return {"track": [t.tolist() for t in track], "events": events, "setpoints": rig.daemon.setpoints_sent,
            "last": rig.daemon.last_setpoint}


def test_same_seed_same_flight(tmp_path: Path) -> None:
    params = VehicleParams(ekf_ready_s=4.0, arming_ready_s=3.0)
    first = _summary(*fly(tmp_path / "a", params, seconds=16.0, seed=9, move_to=(25.0, 15.0)))
    second = _summary(*fly(tmp_path / "b", params, seconds=16.0, seed=9, move_to=(25.0, 15.0)))
    assert first["setpoints"] > 20
    assert first == second
