"""Benchmark: the daemon's control loop for a 21-node swarm, per cycle, on this machine.

    .venv/bin/python host/bench/bench_daemon.py [--cycles 300] [--seed 1]

Each cycle the board's 10 Hz report arrives as serial bytes (time_sync, own ranging report with
20 ranges, the other 190 pairs relayed in batches of 64, 20 peer states: the link budget's worst
case), and the daemon decodes them, localizes all 21 nodes, updates guidance and sends the
setpoint. Measured: CPU time of the step that does this (median, p99), split into decoding and
the control cycle, and the latency from the report's bytes being read to the setpoint that uses
them (the cycle runs on the report, so it is that step's own time). The flight controller is a
stub here (its MAVLink encoding is a few tens of microseconds); the board link is the real one.

Reference: a 100 ms control period. A Raspberry Pi 4 (Cortex-A72, 1.5 GHz) runs single-threaded
Python and numpy about 4-6 times slower than a current x86 core (our assumption, not measured
here: there is no Pi in CI); the budget line uses 6x.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from uwbswarm.daemon.board_link import BoardLink, SerialTransport
from uwbswarm.daemon.daemon import Daemon, DaemonSettings
from uwbswarm.geodesy import GeodeticOrigin, enu_to_wgs84
from uwbswarm_protocol import (
    DroneState,
    HealthFlags,
    PeerState,
    PeerStates,
    RangeEntry,
    RangingReport,
    RelayedRange,
    RelayedRanges,
    TimeSync,
    encode_frame,
)

N_NODES = 21
OWN_ID = 5
PERIOD_S = 0.1
PI4_SLOWDOWN = 6.0
ORIGIN = GeodeticOrigin(48.8566, 2.3522, 80.0)


class BytePort:
    """Stands in for pyserial: read() hands out what the 'board' queued; writes are dropped."""

    def __init__(self) -> None:
        self.queued = bytearray()

    def read(self, n: int) -> bytes:
        out = bytes(self.queued[:n])
        del self.queued[:n]
        return out

    def write(self, data: bytes) -> int:
        return len(data)

    def close(self) -> None:
        pass


class QueuedTransport(SerialTransport):
    def __init__(self) -> None:
        super().__init__("bench")
        self.port = BytePort()

    def open(self) -> None:
        self._port = self.port


@dataclass
class StubTelemetry:
    heard_s: float = 0.0
    mode: str = "GUIDED"
    armed: bool = True
    lat_e7: int | None = None
    lon_e7: int | None = None
    alt_rel_m: float | None = 30.0
    alt_amsl_m: float | None = 110.0
    vel_ned_mps: tuple[float, float, float] | None = (0.0, 0.0, 0.0)
    heading_deg: float | None = 0.0
    gps_fix: int | None = 3
    gps_hacc_m: float | None = 0.8
    battery_pct: float | None = 80.0

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


class StubFlightController:
    def __init__(self, lat_e7: int, lon_e7: int) -> None:
        self.telemetry = StubTelemetry(lat_e7=lat_e7, lon_e7=lon_e7)
        self.setpoints: list[tuple[float, Any]] = []

    def poll(self, now_s: float) -> list[Any]:
        self.telemetry.heard_s = now_s
        return []

    def link_ok(self, now_s: float) -> bool:
        return True

    def send_setpoint(self, now_s: float, *args: Any) -> None:
        self.setpoints.append((now_s, args))
        self.sent_at_s = time.perf_counter()

    def setpoint_status(self, now_s: float) -> Any:
        from uwbswarm.daemon.mavlink_setpoints import SetpointStatus

        return SetpointStatus(True, "echoed", 0.1, 0.0, 0.0)

    def set_mode(self, mode: str, now_s: float) -> Any:
        raise AssertionError("an ArduPilot in GUIDED needs no mode change")


def swarm_positions(rng: np.random.Generator) -> np.ndarray:
    ground = np.array([[0.0, 0.0, 1.5], [60.0, 0.0, 3.0], [0.0, 60.0, 2.0]])
    drones = np.array([[15.0 * (k % 6) + 5, 15.0 * (k // 6) + 5, 30.0] for k in range(N_NODES - 3)])
    return np.vstack([ground, drones + rng.normal(0, 0.5, drones.shape)])


def report_bytes(truth: np.ndarray, swarm_us: int, rng: np.random.Generator, seq: int) -> bytes:
    def dist_mm(a: int, b: int) -> int:
        return round((np.linalg.norm(truth[a] - truth[b]) + rng.normal(0, 0.03)) * 1000)

    own = [RangeEntry(peer_id=p, distance_mm=dist_mm(OWN_ID, p), sigma_mm=30, rssi_cdbm=-8000,
                      fp_power_cdbm=-8100, nlos_score=10, valid_at_offset_us=-5000, rounds_in_average=1,
                      flags=1)
           for p in range(N_NODES) if p != OWN_ID]
    others = [RelayedRange(node_a=a, node_b=b, distance_mm=dist_mm(a, b), sigma_mm=30,
                           valid_at_offset_us=-20000,
                           hops=1)
              for a in range(N_NODES) for b in range(a + 1, N_NODES) if OWN_ID not in (a, b)]
    states = [PeerState(node_id=p, age_ms=20, hops=0, state=DroneState(
        altitude_cm=round(truth[p, 2] * 100), gps_hacc_cm=80, battery_pct=80,
        health=HealthFlags.FC_LINK_OK | HealthFlags.POSITION_OK)) for p in range(N_NODES) if p != OWN_ID]
    messages: list[Any] = [TimeSync(board_time_us=swarm_us, swarm_time_us=swarm_us, round_number=seq,
                                    timing_node_id=0, synced=1, clock_offset_ppb=0),
                           RangingReport(round_number=seq, swarm_time_us=swarm_us, ranges=own)]
    messages += [RelayedRanges(swarm_time_us=swarm_us, ranges=others[k:k + 64])
                 for k in range(0, len(others), 64)]
    messages.append(PeerStates(swarm_time_us=swarm_us, states=states))
    return b"".join(encode_frame(m, (seq + k) & 0xFF) for k, m in enumerate(messages))


def run_cycles(cycles: int, seed: int, recorder: Any) -> tuple[np.ndarray, np.ndarray, int, float]:
    """CPU time of each step (thread time) and latency to its setpoint (wall, s) of the cycles
    after warm-up, cycles with a fix, final own error (m)."""
    rng = np.random.default_rng(seed)
    truth = swarm_positions(rng)
    anchors = {k: tuple(truth[k]) for k in range(3)}
    settings = DaemonSettings(node_id=OWN_ID, origin=ORIGIN, anchors_enu_m=anchors, control_rate_hz=10.0)
    transport = QueuedTransport()
    board = BoardLink(transport, node_id=OWN_ID)
    lat, lon, _ = enu_to_wgs84(truth[OWN_ID], ORIGIN)[0]
    fc = StubFlightController(round(lat * 1e7), round(lon * 1e7))
    daemon = Daemon(settings, board, fc, recorder)
    board.poll(0.0)
    board.state = "ready"  # the handshake is measured by the tests, not here
    daemon.mission.phase = "airborne"
    step_s: list[float] = []
    latency_s: list[float] = []
    ok = 0
    for k in range(cycles + 20):
        now_s = 1.0 + k * PERIOD_S
        data = report_bytes(truth, round(now_s * 1e6), rng, k)
        cpu0 = time.thread_time()
        t0 = time.perf_counter()
        transport.port.queued += data
        sent_before = len(fc.setpoints)
        daemon.step(now_s)
        cpu1 = time.thread_time()
        if k >= 20:
            # (after the first 20, in which the clock fit warms up)
            assert len(fc.setpoints) == sent_before + 1, f"cycle {k}: the report's cycle sent no setpoint"
            step_s.append(cpu1 - cpu0)
            latency_s.append(fc.sent_at_s - t0)
            ok += int(daemon.estimate is not None and daemon.estimate.ok)
    est = daemon.estimate
    own = None if est is None else est.own_enu_m
    err = float(np.linalg.norm(own - truth[OWN_ID])) if own is not None else float("nan")
    return np.array(step_s), np.array(latency_s), ok, err


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=300)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    from uwbswarm.record import Recorder

    rng = np.random.default_rng(args.seed)
    truth = swarm_positions(rng)
    samples = [report_bytes(truth, k, rng, k) for k in range(50)]
    decoder = QueuedTransport()._decoder
    t0 = time.perf_counter()
    for sample in samples:
        list(decoder.feed(sample))
    decode_only_s = (time.perf_counter() - t0) / len(samples)
    print(f"daemon control loop, {N_NODES} nodes, {args.cycles} cycles (seed {args.seed}); one report = "
          f"{len(samples[0])} bytes, decoding it alone {decode_only_s * 1e3:.2f} ms")
    with tempfile.TemporaryDirectory() as tmp:
        for label, recorder in (("without the MCAP log", None),
                                ("with the MCAP log", Recorder(Path(tmp) / "bench.mcap", drone_id=OWN_ID))):
            steps, latencies, ok, err = run_cycles(args.cycles, args.seed, recorder)
            if recorder is not None:
                recorder.close()
            median, p99 = float(np.median(steps)), float(np.percentile(steps, 99))
            lat_median, lat_p99 = float(np.median(latencies)), float(np.percentile(latencies, 99))
            print(f"  {label}: CPU of the step with the report (decode, localize, setpoint, log) median "
                  f"{median * 1e3:.2f} ms, p99 {p99 * 1e3:.2f} ms; fix in {ok}/{args.cycles} cycles, "
                  f"own error {err:.3f} m")
            print(f"    latency range bytes read -> setpoint sent: median {lat_median * 1e3:.2f} ms, "
                  f"p99 {lat_p99 * 1e3:.2f} ms")
            print(f"    Pi 4 at x{PI4_SLOWDOWN:g}: median {median * PI4_SLOWDOWN * 1e3:.0f} ms, p99 "
                  f"{p99 * PI4_SLOWDOWN * 1e3:.0f} ms of CPU per {PERIOD_S * 1e3:.0f} ms period "
                  f"(= {median * PI4_SLOWDOWN / PERIOD_S:.2f} / {p99 * PI4_SLOWDOWN / PERIOD_S:.2f} of one "
                  f"of its 4 cores); setpoint latency p99 {lat_p99 * PI4_SLOWDOWN * 1e3:.0f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
