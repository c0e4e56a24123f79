"""A fleet of simulated vehicles: one port and one system id each, true positions for the radio,
and clear errors for what a harness could get wrong."""

from __future__ import annotations

import socket

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from uwbswarm.geodesy import GeodeticOrigin
from uwbswarm_hil.flight import Fleet, SimulatedCopter, VehicleParams
from uwbswarm_hil.flight.client import GroundClient

ORIGIN = GeodeticOrigin(52.0, 5.0, 2.0)
FAST = VehicleParams(arming_ready_s=1.0, ekf_ready_s=2.0, rc_input_s=0.5, rc_mode_revert=False)


def test_fleet_vehicles_answer_on_their_own_ports(seed: int) -> None:
    starts = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0]])
    with Fleet(system_ids=[1, 2, 3], origin=ORIGIN, start_enu_m=starts, seed=seed, params=FAST) as fleet:
        clients = [GroundClient(port, system_id=250) for port in fleet.ports]
        try:
            assert len(set(fleet.ports)) == 3 and fleet.system_ids == [1, 2, 3]
            np.testing.assert_array_equal(fleet.positions_enu_m, starts)
            for k in range(int(12.0 / 0.05) + 1):
                t = k * 0.05
                if k == 0:
                    for c in clients:
                        c.send(c.mav.heartbeat_encode(18, 8, 0, 0, 0))
                if abs(t - 3.0) < 1e-6:   # only vehicle 2 flies
                    clients[1].send(clients[1].mav.set_mode_encode(2, 1, 4))
                    clients[1].command_long(2, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
                if abs(t - 3.5) < 1e-6:
                    clients[1].command_long(2, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 6)
                fleet.receive_until([c.datagrams_sent for c in clients])
                fleet.step(t)
                for c, sent in zip(clients, fleet.datagrams_sent, strict=True):
                    c.receive_until(sent, t)
            for i, c in enumerate(clients):
                assert {m.get_srcSystem() for _, m in c.messages} == {i + 1}, f"seed {seed}"
            heights = fleet.positions_enu_m[:, 2]
            assert heights[0] == 0.0 and heights[2] == 0.0 and heights[1] == pytest.approx(6.0, abs=1.5)
            assert fleet.positions_enu_m.shape == (3, 3) and fleet.velocities_enu_mps.shape == (3, 3)
        finally:
            for c in clients:
                c.close()


def test_fleet_inputs_are_checked() -> None:
    with pytest.raises(ValueError, match=r"start_enu_m must be \(2, 3\)"):
        Fleet(system_ids=[1, 2], origin=ORIGIN, start_enu_m=[[0, 0, 0]], seed=0)
    with pytest.raises(ValueError, match="system ids must be distinct"):
        Fleet(system_ids=[4, 4], origin=ORIGIN, start_enu_m=np.zeros((2, 3)), seed=0)
    with pytest.raises(ValueError, match="params: give one value for all vehicles or 2"):
        Fleet(system_ids=[1, 2], origin=ORIGIN, start_enu_m=np.zeros((2, 3)), seed=0, params=[FAST])


def test_vehicle_construction_errors_name_the_problem() -> None:
    with pytest.raises(ValueError, match=r"system_id must be an integer in 1\.\.250"):
        SimulatedCopter(system_id=0, port=0, origin=ORIGIN, start_enu_m=[0, 0, 0], seed=0)
    with pytest.raises(ValueError, match="signing key is 32 bytes"):
        SimulatedCopter(system_id=1, port=0, origin=ORIGIN, start_enu_m=[0, 0, 0], seed=0,
                        signing_key=b"short")
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    port = busy.getsockname()[1]
    try:
        with pytest.raises(OSError, match=rf"flight controller 9: cannot bind UDP 127\.0\.0\.1:{port}"):
            SimulatedCopter(system_id=9, port=port, origin=ORIGIN, start_enu_m=[0, 0, 0], seed=0)
    finally:
        busy.close()
    v = SimulatedCopter(system_id=1, port=0, origin=ORIGIN, start_enu_m=[0, 0, 0], seed=0)
    try:
        v.step(1.0)
        with pytest.raises(ValueError, match="time went backwards"):
            v.step(0.5)
        with pytest.raises(TimeoutError, match=r"simulated flight controller 1: waited 0\.01 s"):
            v.receive_until(1, timeout_s=0.01)
    finally:
        v.close()
