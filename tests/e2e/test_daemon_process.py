"""`uwbswarm host` as the process a Pi runs: its config file, an emulated board, a simulated
flight controller, status lines on stdout; killed with SIGKILL, its MCAP log reads back up to
its last flush.

The daemon here runs on the wall clock (its realtime loop), so the emulator and the simulated
copter are advanced to the elapsed wall time as the test goes: not lockstep, which is the point.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from daemon_rig import ANCHORS, ORIGIN, field_scenario, node_binary
from uwbswarm.record import read_log
from uwbswarm_hil.flight import SimulatedCopter, VehicleParams
from uwbswarm_hil.scheduler import Scheduler

CONFIG = """
[drone]
node_id = 3
system_id = 4

[board]
uri = "emulated://{run_dir}/3"

[flight_controller]
url = "udpout:127.0.0.1:{port}"

[swarm]
origin = {{ latitude_deg = {lat}, longitude_deg = {lon}, altitude_m = {alt} }}
anchors = [
  {{ node_id = 0, enu_m = [{a0}] }},
  {{ node_id = 1, enu_m = [{a1}] }},
  {{ node_id = 2, enu_m = [{a2}] }},
]

[log]
dir = "{log_dir}"
flush_every_s = 0.5
status = "lines"
"""


def test_daemon_process_runs_and_leaves_a_readable_log_when_killed(tmp_path: Path) -> None:
    run_dir, log_dir = tmp_path / "run", tmp_path / "logs"
    scenario = field_scenario([(15.0, 12.0, 0.1)], seconds=60.0)
    with Scheduler(scenario, node_binary(), run_dir, seed=3) as sched:
        vehicle = SimulatedCopter(system_id=4, port=0, origin=ORIGIN, start_enu_m=[15.0, 12.0, 0.1],
                                  params=VehicleParams(ekf_ready_s=3.0, arming_ready_s=2.0), seed=3)
        config = tmp_path / "drone.toml"
        config.write_text(CONFIG.format(
            run_dir=run_dir, port=vehicle.port, lat=ORIGIN.lat_deg, lon=ORIGIN.lon_deg, alt=ORIGIN.height_m,
            a0=", ".join(map(str, ANCHORS[0])), a1=", ".join(map(str, ANCHORS[1])),
            a2=", ".join(map(str, ANCHORS[2])), log_dir=log_dir))
        out = (tmp_path / "stdout.txt").open("w")
        proc = subprocess.Popen([sys.executable, "-m", "uwbswarm.cli", "host", "--config", str(config)],
                                stdout=out, stderr=subprocess.STDOUT,
                                env={**os.environ, "PYTHONUNBUFFERED": "1"})
        try:
            start = time.monotonic()
            ready_at = None
            while time.monotonic() - start < 40.0:
                t = time.monotonic() - start
                sched.run_until_s(min(t, 58.0))
                vehicle.step(t)
                text = (tmp_path / "stdout.txt").read_text()
                if ready_at is None and "board node 3 ready" in text and "flight controller heard" in text:
                    ready_at = t
                if ready_at is not None and t - ready_at > 3.0:
                    break
                time.sleep(0.01)
            assert proc.poll() is None, (tmp_path / "stdout.txt").read_text()
            assert ready_at is not None, (tmp_path / "stdout.txt").read_text()
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            out.close()
            vehicle.close()
    text = (tmp_path / "stdout.txt").read_text()
    # structured lines for journald: one per event and a status line on every change
    assert "level=info msg=status" in text and "state=" in text, text[-2000:]
    logs = sorted(log_dir.glob("*.mcap"))
    assert len(logs) == 1, logs
    contents = read_log(logs[0])
    assert not contents.complete  # killed: no summary, no footer
    for topic in ("/board/rx", "/board/tx", "/fc/rx", "/fc/tx", "/fc/telemetry", "/ranges", "/events"):
        assert contents.has(topic), (topic, contents.recovery)
    assert "truncated" in contents.recovery, contents.recovery
    assert contents.schemas["/events"].name == "foxglove.Log"
    # what was flushed reads back whole: the board frames decode again from their bytes
    from uwbswarm_protocol import FrameDecoder

    frames = [m.data for m in contents.topic("/board/rx") if m.data["error"] is None]
    decoder = FrameDecoder(expect_direction="board_to_host")
    decoded = [item for f in frames for item in decoder.feed(bytes.fromhex(f["raw_hex"]))]
    assert len(decoded) == len(frames) > 20 and all(hasattr(d, "message") for d in decoded)
