"""`uwbswarm replay`: a log made by running localize() replays to the same positions; a
tampered output, a changed call or a refused one is found; bad files exit 2."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from record_flight import NODE_IDS, fly
from uwbswarm.cli import main
from uwbswarm.localization import localize
from uwbswarm.record import Recorder, read_log
from uwbswarm.record.replay import (
    ReplayError,
    localize_call,
    localize_input_message,
    localize_output_message,
    replay_log,
)


def run(args: list[str], capsys) -> tuple[int, str, str]:
    status = main(["replay", *args])
    out, err = capsys.readouterr()
    return status, out, err


def test_a_recorded_flight_replays_to_the_same_positions(tmp_path: Path, seed: int, capsys) -> None:
    path = tmp_path / "flight.mcap"
    fly(path, seed)
    status, out, err = run([str(path)], capsys)
    assert status == 0, f"seed {seed}: {out}{err}"
    assert f"{path}: complete, " in out
    assert "12 cycles compared of 12 localization inputs" in out
    assert "position difference: max 0 m, RMS 0 m" in out  # the same call gives the same floats
    assert "agrees within 1e-06 m" in out and err == ""


def test_the_call_read_back_is_the_call_made(tmp_path: Path, seed: int) -> None:
    rng = np.random.default_rng(seed)
    d = rng.uniform(5.0, 50.0, (4, 4))
    d = (d + d.T) / 2
    np.fill_diagonal(d, 0.0)
    d[0, 3] = d[3, 0] = np.nan
    sigma = np.full((4, 4), 0.2)
    gps = np.array([[1.0, 2.0, 3.0], [np.nan] * 3, [4.0, 5.0, 6.0], [np.nan] * 3])
    message = localize_input_message([7, 8, 9, 10], d, dim=2, sigma=sigma, altitudes=[0, 10, np.nan, 12],
                                     anchors={0: [0.0, 0.0, 0.0]}, gps=gps, gps_sigma_m=[1, 2, 3, 4],
                                     base="perimeter", robust=False, outlier_sigmas=4.0, cycle=3)
    message = json.loads(json.dumps(message, allow_nan=False))  # what the log holds
    ids, distances, kwargs = localize_call(message, "here")
    assert ids == [7, 8, 9, 10]
    np.testing.assert_array_equal(distances, d)
    np.testing.assert_array_equal(kwargs["sigma"], sigma)
    np.testing.assert_array_equal(kwargs["altitudes"], [0, 10, np.nan, 12])
    np.testing.assert_array_equal(kwargs["gps"], gps)
    np.testing.assert_array_equal(kwargs["gps_sigma_m"], [1, 2, 3, 4])
    np.testing.assert_array_equal(kwargs["anchors"][0], [0.0, 0.0, 0.0])
    assert (kwargs["dim"], kwargs["base"], kwargs["robust"], kwargs["outlier_sigmas"]) == \
        (2, "perimeter", False, 4.0)


def tamper(source: Path, target: Path, cycle: int, shift_m: float) -> None:
    """Copy a log, moving node 4's recorded position of one cycle by shift_m (east)."""
    log = read_log(source)
    with Recorder(target, drone_id=3) as recorder:
        for message in log.messages:
            data = message.data
            if message.topic == "/localization/output" and data["cycle"] == cycle:
                data = {**data, "positions_enu_m": [
                    [row[0] + shift_m, *row[1:]] if k == NODE_IDS.index(4) else row
                    for k, row in enumerate(data["positions_enu_m"])]}
            recorder.write(message.topic, message.log_time_s, data)


def test_a_tampered_output_is_found_and_named(tmp_path: Path, capsys) -> None:
    good = tmp_path / "good.mcap"
    fly(good, seed=5)
    bad = tmp_path / "bad.mcap"
    tamper(good, bad, cycle=7, shift_m=0.5)
    status, out, _ = run([str(bad)], capsys)
    assert status == 1, out
    assert "DISAGREES: 1 of 12 cycles beyond 1e-06 m" in out
    assert "worst cycle 7 at t=4.500 s" in out and "cycle 7 at t=4.500 s: max 0.5 m" in out
    # RMS over the 6 nodes of 12 cycles: 0.5 m once
    summary = replay_log(read_log(bad))
    assert summary.rms_diff_m == pytest.approx(0.5 / math.sqrt(6 * 12))
    assert run([str(bad), "--tolerance-m", "0.6"], capsys)[0] == 0
    tiny = tmp_path / "tiny.mcap"
    tamper(good, tiny, cycle=2, shift_m=1e-7)  # below the default tolerance
    assert run([str(tiny)], capsys)[0] == 0
    status, out, _ = run([str(good), str(bad), str(tiny)], capsys)
    assert status == 1 and out.count("agrees within") == 2


def test_placement_and_refusal_differences_are_disagreements(tmp_path: Path, capsys) -> None:
    path = tmp_path / "odd.mcap"
    d = np.array([[0.0, 10.0, 10.0], [10.0, 0.0, 10.0], [10.0, 10.0, 0.0]])
    lonely = np.full((3, 3), np.nan)
    np.fill_diagonal(lonely, 0.0)
    solution = localize(d, dim=2)
    with Recorder(path, drone_id=1) as recorder:
        # 0: localize refuses (nothing ranged), recorded as refused: agrees
        recorder.write("/localization/input", 1.0, localize_input_message([0, 1, 2], lonely, dim=2))
        recorder.write("/localization/output", 1.0,
                       localize_output_message([0, 1, 2], None, error="no two nodes are ranged"))
        # 1: recorded as refused, but it solves now
        recorder.write("/localization/input", 2.0, localize_input_message([0, 1, 2], d, dim=2))
        recorder.write("/localization/output", 2.0,
                       localize_output_message([0, 1, 2], None, error="was refused"))
        # 2: a node recorded as unplaced
        recorder.write("/localization/input", 3.0, localize_input_message([0, 1, 2], d, dim=2))
        output = localize_output_message([0, 1, 2], solution)
        output["positions_enu_m"][2] = None
        recorder.write("/localization/output", 3.0, output)
        # 3: the last input has no output (a killed daemon)
        recorder.write("/localization/input", 4.0, localize_input_message([0, 1, 2], d, dim=2))
    summary = replay_log(read_log(path))
    assert (summary.inputs, summary.compared, summary.refused_both, summary.without_output) == (4, 2, 1, 1)
    problems = [c.problem for c in summary.disagreements]
    assert problems == ["localize refused it in flight (was refused), now solves it",
                        "node 2 is placed in one answer and not the other"]
    status, out, _ = run([str(path)], capsys)
    assert status == 1
    assert "2 cycles compared of 4 localization inputs (1 without a recorded output) (1 refused in " \
           "flight and now)" in out


def test_a_killed_daemon_s_log_replays_up_to_its_last_flush(tmp_path: Path, capsys) -> None:
    path = tmp_path / "killed.mcap"
    # cycles at 1.0, 1.5, ... 6.5 s, flushed every 1 s: the last flush is at the cycle of 6.0 s
    recorder = fly(path, seed=1, cycles=12, close=False)
    status, out, _ = run([str(path)], capsys)
    assert status == 0, out
    assert f"truncated after {recorder.messages_flushed} messages" in out
    assert "11 cycles compared of 11 localization inputs" in out


def test_bad_files_exit_2_with_a_clear_message(tmp_path: Path, capsys) -> None:
    status, out, err = run([str(tmp_path / "missing.mcap")], capsys)
    assert status == 2 and "missing.mcap: cannot read: No such file or directory" in err
    assert "Traceback" not in err
    text = tmp_path / "notes.txt"
    text.write_text("not a log\n")
    status, _, err = run([str(text)], capsys)
    assert status == 2 and "notes.txt: not an MCAP file" in err
    other = tmp_path / "status.mcap"
    with Recorder(other, drone_id=1) as recorder:
        recorder.write("/status", 1.0, {"state": "idle", "reasons": []})
    status, _, err = run([str(other)], capsys)
    assert status == 2 and "no /localization/input messages (topics: /status)" in err
    good = tmp_path / "good.mcap"
    fly(good, seed=2, cycles=2)
    status, out, err = run([str(good), str(text)], capsys)
    assert status == 2 and "agrees within" in out and "notes.txt" in err


def test_a_malformed_input_message_exits_2_naming_it(tmp_path: Path, capsys) -> None:
    path = tmp_path / "malformed.mcap"
    with Recorder(path, drone_id=1) as recorder:
        message = localize_input_message([0, 1, 2], np.zeros((3, 3)), dim=3)
        recorder.write("/localization/input", 2.0, {**message, "distance_m": [[0.0, 1.0], [1.0, 0.0]]})
    status, _, err = run([str(path)], capsys)
    assert status == 2
    assert "/localization/input message 0 (t=2.000 s).distance_m: shape (2, 2), expected (3, 3)" in err
    for bad, match in (({"dim": 4}, r"\.dim: expected 2 or 3"),
                       ({"extra": 1}, "unknown key 'extra'"),
                       ({"altitudes_m": ["high"] * 3}, r"altitudes_m\[0\]: expected a number"),
                       ({"anchors": {"a": [0, 0, 0]}}, "key 'a' is not a node index")):
        with pytest.raises(ReplayError, match=match):
            localize_call({**message, **bad}, "m")
    with pytest.raises(ReplayError, match="missing required key 'node_ids'"):
        localize_call({"dim": 3, "distance_m": []}, "m")


def test_tolerance_must_be_a_number(capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["replay", "x.mcap", "--tolerance-m", "big"])
    assert exit_info.value.code == 2
    assert "not a number: 'big'" in capsys.readouterr().err
