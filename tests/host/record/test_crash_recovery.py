"""A log whose writer died: SIGKILL of a recording process, and files cut or damaged anywhere,
are read back up to the last flush (the last complete chunk), saying why reading stopped."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import EndOfFile
from mcap.records import Message
from mcap.stream_reader import StreamReader
from record_kill_driver import STEP_S, TOPICS_CYCLE, UNFLUSHED
from record_samples import as_json, sample
from uwbswarm.record import LogError, Recorder, read_log
from uwbswarm.record.reader import MCAP_MAGIC

DRIVER = Path(__file__).with_name("record_kill_driver.py")


def expected(k: int) -> tuple[str, dict]:
    topic = TOPICS_CYCLE[k % len(TOPICS_CYCLE)]
    return topic, {**as_json(sample(topic, k)), "t_s": STEP_S * k}


def test_sigkilled_recorder_leaves_every_message_up_to_its_last_flush(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    process = subprocess.Popen([sys.executable, str(DRIVER), str(path), "6"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lines = []
        assert process.stdout is not None
        while not lines or not lines[-1].startswith("waiting"):
            line = process.stdout.readline()
            assert line, f"the driver stopped early: {process.stderr.read() if process.stderr else ''}"
            lines.append(line.strip())
        process.send_signal(signal.SIGKILL)
        assert process.wait(timeout=30) == -signal.SIGKILL
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    flushes = [line.split() for line in lines if line.startswith("flushed")]
    assert [int(f[1]) for f in flushes] == [1, 2, 3, 4, 5, 6]
    on_disk = int(flushes[-1][2])
    written = int(lines[-1].split()[1])
    assert written == on_disk + UNFLUSHED

    log = read_log(path)
    assert not log.complete
    assert len(log.messages) == on_disk, log.recovery
    assert log.recovery == (f"truncated after {on_disk} messages (the file ends after its last "
                            f"complete chunk: the writer never finished it)")
    for k, message in enumerate(log.messages):
        assert (message.topic, message.data) == expected(k)
        assert message.log_time_ns == round(STEP_S * k * 1e9)
    assert log.metadata["uwbswarm"]["drone_id"] == "5"
    assert {log.schemas[t].name for t in TOPICS_CYCLE} == {
        "uwbswarm.RangeMatrix", "uwbswarm.SwarmEstimate", "uwbswarm.Telemetry", "uwbswarm.Status",
        "foxglove.Log", "uwbswarm.BoardFrame"}


def flushed_log(path: Path, flushes: int = 8) -> tuple[list[int], list[int], int]:
    """A log flushed every 20 messages and never finished: (file size after each flush,
    messages on disk after each flush, messages written)."""
    recorder = Recorder(path, drone_id=1, flush_every_s=0.2)
    sizes, counts = [path.stat().st_size], [0]  # before the first flush: header and metadata
    k = 0
    while recorder.flushes < flushes:
        recorder.write(TOPICS_CYCLE[k % len(TOPICS_CYCLE)], STEP_S * k,
                       sample(TOPICS_CYCLE[k % len(TOPICS_CYCLE)], k))
        k += 1
        if recorder.maybe_flush(STEP_S * k):
            sizes.append(path.stat().st_size)
            counts.append(recorder.messages_flushed)
    return sizes, counts, k


def chunk_ends(path: Path) -> tuple[list[int], list[int]]:
    """File offsets where a complete record ends (a chunk's messages count at the chunk's end),
    and the messages read by then."""
    ends, counts = [0], [0]
    with path.open("rb") as stream, contextlib.suppress(EndOfFile):  # never finished
        for record in StreamReader(stream).records:
            ends.append(stream.tell())
            counts.append(counts[-1] + isinstance(record, Message))
    return ends, counts


def test_a_file_cut_anywhere_gives_the_messages_of_its_complete_chunks(tmp_path: Path) -> None:
    whole = tmp_path / "whole.mcap"
    sizes, _, _ = flushed_log(whole)
    data = whole.read_bytes()
    assert sizes[-1] == len(data)
    ends, counts = chunk_ends(whole)
    cut_path = tmp_path / "cut.mcap"
    reference = read_log(whole).messages
    for cut in sorted({*range(sizes[0], len(data), 37), *sizes}):
        cut_path.write_bytes(data[:cut])
        log = read_log(cut_path)
        last = max(i for i, end in enumerate(ends) if end <= cut)
        assert len(log.messages) == counts[last], cut
        assert log.messages == reference[:len(log.messages)]
        if cut == ends[last]:
            assert log.stop_reason == ("the file ends after its last complete chunk: the writer "
                                       "never finished it")
        else:
            assert log.stop_reason == (f"the last {cut - ends[last]} bytes are an unfinished "
                                       "record: the writer stopped while writing it"), cut


def test_a_damaged_tail_keeps_what_came_before(tmp_path: Path, seed: int) -> None:
    rng = np.random.default_rng(seed)
    whole = tmp_path / "whole.mcap"
    sizes, counts, _ = flushed_log(whole)
    data = whole.read_bytes()
    damaged = tmp_path / "damaged.mcap"
    for flush in (1, 4, 7):
        following = bytearray(data[sizes[flush]:sizes[flush + 1]])
        following[len(following) // 2] ^= 0xFF  # inside the next chunk's compressed data
        for tail in (rng.bytes(int(rng.integers(1, 5000))), bytes(4096), bytes(following)):
            damaged.write_bytes(data[:sizes[flush]] + tail)
            log = read_log(damaged)
            assert not log.complete, f"seed {seed}"
            assert len(log.messages) == counts[flush], f"seed {seed}: {log.recovery}"
            assert log.stop_reason, f"seed {seed}"
    # a flipped byte inside a compressed chunk: its CRC fails, the chunks before it stay
    corrupt = bytearray(data)
    middle = (sizes[3] + sizes[4]) // 2
    corrupt[middle] ^= 0xFF
    damaged.write_bytes(bytes(corrupt))
    log = read_log(damaged)
    assert len(log.messages) == counts[3], f"seed {seed}: {log.recovery}"
    assert "damaged record" in log.stop_reason


def test_a_finished_file_missing_its_closing_bytes_is_truncated(tmp_path: Path) -> None:
    path = tmp_path / "log.mcap"
    with Recorder(path, drone_id=1) as recorder:
        for k in range(30):
            recorder.write("/status", 0.1 * k, sample("/status", k))
    data = path.read_bytes()
    assert data.endswith(MCAP_MAGIC)
    path.write_bytes(data[:-3])
    log = read_log(path)
    assert len(log.messages) == 30 and not log.complete
    assert log.stop_reason == "the file ends without its closing magic (or with a damaged one)"
    path.write_bytes(data[:-8] + b"MCAP0xxx")
    assert read_log(path).stop_reason == log.stop_reason


def test_missing_empty_and_non_mcap_files_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(LogError, match=r"missing\.mcap: cannot read: No such file or directory"):
        read_log(tmp_path / "missing.mcap")
    (tmp_path / "empty.mcap").write_bytes(b"")
    with pytest.raises(LogError, match=r"not an MCAP file \(the file is empty"):
        read_log(tmp_path / "empty.mcap")
    (tmp_path / "notes.txt").write_text("takeoff at 10:00\n")
    with pytest.raises(LogError, match=r"notes\.txt: not an MCAP file \(it starts with b'takeoff "):
        read_log(tmp_path / "notes.txt")
    with pytest.raises(LogError, match="cannot read: Is a directory"):
        read_log(tmp_path)
    (tmp_path / "magic.mcap").write_bytes(MCAP_MAGIC)
    log = _read_or_error(tmp_path / "magic.mcap")
    assert isinstance(log, LogError) and "no header" in str(log)


def _read_or_error(path: Path) -> object:
    try:
        return read_log(path)
    except LogError as error:
        return error


def test_flush_reaches_the_disk_with_fsync(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # flush() must reach the disk, not only the page cache (a power cut, not only a kill):
    # observed through os.fsync, since a power cut cannot be simulated in a test
    calls: list[int] = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append(fd), real_fsync(fd))[1])
    recorder = Recorder(tmp_path / "log.mcap", drone_id=1, flush_every_s=1.0)
    assert len(calls) == 1  # the header and metadata, before any message
    recorder.write("/status", 0.0, sample("/status", 0))
    assert not recorder.maybe_flush(0.5) and len(calls) == 1
    assert recorder.maybe_flush(1.0) and len(calls) == 2
    recorder.close()
    assert len(calls) == 3
