"""A stand-in daemon for the SIGKILL test: records, flushes, then waits to be killed.

    python record_kill_driver.py LOG.mcap FLUSHES

Message k goes to TOPICS_CYCLE[k % len] with the content record_samples.sample(topic, k) at the
virtual time 0.01 k s; the recorder flushes every 0.5 s of that time. After each flush it prints
"flushed <flushes> <messages on disk>". After FLUSHES flushes it writes UNFLUSHED more messages
(they stay in the open chunk, in memory), prints "waiting <messages written>" and sleeps until
killed. It never closes the recorder.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from record_samples import sample
from uwbswarm.record import Recorder

TOPICS_CYCLE = ("/ranges", "/estimate/tracks", "/fc/telemetry", "/status", "/events", "/board/rx")
UNFLUSHED = 300
STEP_S = 0.01


def main(path: str, flushes: int) -> None:
    recorder = Recorder(path, drone_id=5, flush_every_s=0.5)
    k = 0
    while recorder.flushes < flushes:
        now_s = STEP_S * k
        recorder.write(TOPICS_CYCLE[k % len(TOPICS_CYCLE)], now_s,
                       sample(TOPICS_CYCLE[k % len(TOPICS_CYCLE)], k))
        k += 1
        if recorder.maybe_flush(now_s):
            print(f"flushed {recorder.flushes} {recorder.messages_flushed}", flush=True)
    for _ in range(UNFLUSHED):
        recorder.write(TOPICS_CYCLE[k % len(TOPICS_CYCLE)], STEP_S * k,
                       sample(TOPICS_CYCLE[k % len(TOPICS_CYCLE)], k))
        k += 1
    print(f"waiting {recorder.messages_written}", flush=True)
    while True:
        time.sleep(1.0)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
