"""Benchmark: how large a swarm the closed loop runs in real time on this machine, and where the
time goes.

    .venv/bin/python hil/bench/bench_closed_loop.py [--drones 2,4,6,9,12] [--seconds 12]

For each size: a ground station, two beacons and N drones on a grid (15 m apart), every node
the real firmware on the emulated radio, every drone its daemon (with its MCAP log) and a
simulated ArduPilot copter, all in lockstep. The drones take off (the copters' EKF ready after
2.5 s) and hover, the phase where every daemon runs its full cycle. Measured: virtual seconds
per wall second (>= 1: real time on one core here), the split between the radio and firmware
emulation, the daemons and the copters, and the peak resident memory of the run (this process
and the firmware processes). The demo's own figures come from `make demo` (summary.json).
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from uwbswarm.geodesy import GeodeticOrigin
from uwbswarm_hil.closed_loop import ClosedLoop, DroneSpec
from uwbswarm_hil.flight import VehicleParams
from uwbswarm_hil.scheduler import parse_scenario
from uwbswarm_protocol import CommandKind

ROOT = Path(__file__).resolve().parents[2]
ORIGIN = GeodeticOrigin(48.8566, 2.3522, 80.0)
ANCHORS = {0: (0.0, 0.0, 1.5), 1: (60.0, 0.0, 3.0), 2: (0.0, 60.0, 2.0)}


def scenario(n_drones: int, seconds: float) -> object:
    nodes = [{"name": "gs", "id": 0, "position_m": list(ANCHORS[0])},
             {"name": "b1", "id": 1, "position_m": list(ANCHORS[1])},
             {"name": "b2", "id": 2, "position_m": list(ANCHORS[2])}]
    for k in range(n_drones):
        nodes.append({"name": f"d{k + 3}", "id": k + 3,
                      "position_m": [10.0 + 15.0 * (k % 4), 10.0 + 15.0 * (k // 4), 0.1]})
    return parse_scenario({"name": f"bench-{n_drones}", "seconds": seconds, "seed": 1, "program": "node",
                           "radio": {"profile": "short-range"},
                           # 5 ms slots while a round fits the 65 ms the firmware allows
                           "swarm": {"max_nodes": len(nodes), "slot_us": min(5000, 60000 // len(nodes)),
                                     "pan_id": 0xDECA},
                           "crystal": {"max_offset_ppm": 10.0}, "channel": {"rx_stamp_sigma_m": 0.05},
                           "node": nodes}, "<bench>")


def run(n_drones: int, seconds: float) -> tuple[float, dict[str, float]]:
    params = VehicleParams(ekf_ready_s=2.5, arming_ready_s=1.5, rc_input_s=1.0)
    drones = [DroneSpec(node_index=3 + k, system_id=4 + k, vehicle_params=params) for k in range(n_drones)]
    with tempfile.TemporaryDirectory() as tmp:
        loop = ClosedLoop(scenario(n_drones, seconds), ROOT / "build/native/uwbs-node", Path(tmp), drones,
                          ORIGIN, ANCHORS, seed=1, horizon_s=seconds + 2.0, timer=time.perf_counter)
        with loop:
            loop.run_until_s(1.0)
            assert loop.ground is not None
            loop.ground.send_command(CommandKind.TAKEOFF, loop.now_s, altitude_m=10.0)
            started = time.perf_counter()
            loop.spent_s = dict.fromkeys(loop.spent_s, 0.0)
            loop.run_until_s(seconds)
            wall_s = time.perf_counter() - started
            flying = sum(r.daemon.mission.phase == "airborne" for r in loop.rigs)
    if flying != n_drones:
        raise SystemExit(f"N = {n_drones}: only {flying} drones airborne; the figure would not be a flight's")
    return (seconds - 1.0) / wall_s, dict(loop.spent_s)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drones", default="2,4,6,9,12")
    parser.add_argument("--seconds", type=float, default=12.0)
    args = parser.parse_args()
    sizes = [int(x) for x in args.drones.split(",")]
    print(f"closed loop, ground station + 2 beacons + N drones, {args.seconds:g} virtual s each "
          f"({os.cpu_count()} cores here):")
    largest_realtime = None
    for n in sizes:
        speed, spent = run(n, args.seconds)
        total = sum(spent.values()) or 1.0
        split = ", ".join(f"{part} {100 * t / total:.0f}%" for part, t in spent.items())
        pace = "real time" if speed >= 1 else "slower than real time"
        print(f"  N = {n:2d}: {speed:5.2f} virtual s per wall s ({pace}); {split}")
        if speed >= 1.0:
            largest_realtime = n
    peak_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
               + resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024
    found = ("none of these sizes" if largest_realtime is None
             else f"{largest_realtime} drones (+3 ground nodes)")
    print(f"  largest swarm in real time here: {found}; "
          f"peak resident memory {peak_mb:.0f} MB (this process + largest firmware process)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
