"""FlightControllerLink against the simulated ArduPilot Copter of hil/ (uwbswarm_hil.flight), in
lockstep: the boot-time EKF wait, the GUIDED revert when RC appears, takeoff, and position+velocity
setpoints confirmed from the echo. Skipped where the simulated vehicle is not installed."""

from __future__ import annotations

import socket

import numpy as np
import pytest
from uwbswarm.daemon.flight_controller import FlightControllerLink
from uwbswarm.geodesy import GeodeticOrigin, enu_to_wgs84

flight = pytest.importorskip("uwbswarm_hil.flight")

ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_takeoff_and_setpoints_on_the_simulated_copter(seed: int) -> None:
    port = _free_udp_port()
    # Shortened start-up (EKF ready at 8 s instead of SITL's 41 s); RC appears after GUIDED is set.
    params = flight.VehicleParams(ekf_ready_s=8.0, arming_ready_s=4.0, rc_input_s=9.5)
    vehicle = flight.SimulatedCopter(
        system_id=3, port=port, origin=ORIGIN, start_enu_m=[0.0, 0.0, 0.0], params=params, seed=seed
    )
    link = FlightControllerLink(f"udpout:127.0.0.1:{port}", system_id=3, now_s=0.0)
    t, dt = 0.0, 0.05
    events = []

    def step() -> None:
        nonlocal t
        t = round(t + dt, 6)
        events.extend(link.poll(t))
        vehicle.receive_until(link.datagrams_sent)
        vehicle.step(t)
        link.receive_until(vehicle.datagrams_sent)

    try:
        for _ in range(20):
            step()
        op = link.takeoff(10.0, t)
        while op.pending and t < 60.0:
            step()
        assert op.state == "done", (seed, op.reason)
        kinds = [e.kind for e in events]
        ekf_ready_t = next(e.t_s for e in events if e.kind == "ekf_ready")
        assert ekf_ready_t >= 8.0, seed
        assert "mode_reverted" in kinds, (seed, kinds)  # GUIDED -> STABILIZE when RC appeared
        assert link.telemetry.mode == "GUIDED" and link.telemetry.armed

        start_t = t
        accepted = []
        while t < start_t + 6.0:  # 2 m/s east along a line, pos+vel, at 20 Hz
            east_m = 2.0 * (t - start_t)
            lat, lon, _ = enu_to_wgs84([east_m, 0.0, 10.0], ORIGIN)[0]
            link.send_setpoint(t, round(lat * 1e7), round(lon * 1e7), 10.0, [0.0, 2.0, 0.0])
            step()
            if t > start_t + 1.0:
                accepted.append(link.setpoint_status(t).accepted)
        assert all(accepted), (seed, link.setpoint_status(t).reason)
        position = link.telemetry.position_enu_m(ORIGIN)
        assert position is not None and 6.0 < position[0] < 13.0, (seed, position)
        assert np.isfinite(position).all()
        c = link.counters
        assert c.bad_crc == c.malformed == c.invalid_fields == 0, (seed, c)
    finally:
        link.close()
        vehicle.close()
