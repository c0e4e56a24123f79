"""`uwbswarm plot`: PNGs of a synthetic flight's logs; the range errors they show are right;
logs without the topics a plot needs are refused naming the topics; bad files exit 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib import image
from record_flight import SIGMA_M, fly
from uwbswarm.cli import main
from uwbswarm.record import Recorder, read_log
from uwbswarm.record.plot import range_errors

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run(args: list[str], capsys) -> tuple[int, str, str]:
    status = main(["plot", *args])
    out, err = capsys.readouterr()
    return status, out, err


def assert_png_with_a_drawing(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG_MAGIC, path
    pixels = image.imread(path)
    assert pixels.shape[0] > 300 and pixels.shape[1] > 300
    assert np.std(pixels[..., :3]) > 0.05, f"{path} looks blank"


def test_three_drones_logs_give_every_plot(tmp_path: Path, capsys) -> None:
    logs = []
    for drone in (3, 4, 5):
        logs.append(tmp_path / f"drone{drone}.mcap")
        fly(logs[-1], seed=drone, drone_id=drone)
    out_dir = tmp_path / "plots" / "new"
    status, out, err = run([*map(str, logs), "--out", str(out_dir)], capsys)
    assert status == 0, err
    expected = sorted([f"trajectories-drone{d}.png" for d in (3, 4, 5)]
                      + [f"range-error-drone{d}.png" for d in (3, 4, 5)] + ["formation-error.png"])
    assert sorted(p.name for p in out_dir.iterdir()) == expected
    assert sorted(Path(line).name for line in out.splitlines()) == expected
    for name in expected:
        assert_png_with_a_drawing(out_dir / name)


def test_range_error_is_measured_minus_true_or_estimated_distance(tmp_path: Path, seed: int) -> None:
    path = tmp_path / "flight.mcap"
    fly(path, seed=seed, cycles=40)
    errors = range_errors(read_log(path))
    assert errors.reference == "truth"
    assert (1, 2) not in errors.pairs and len(errors.pairs) == 14  # 15 pairs, beacons unranged
    everything = np.concatenate([values for _, values in errors.pairs.values()])
    assert everything.size == 14 * 40
    # the flight's ranges are the true distances plus N(0, SIGMA_M) noise
    assert abs(everything.mean()) < 4 * SIGMA_M / np.sqrt(everything.size), f"seed {seed}"
    assert everything.std() == pytest.approx(SIGMA_M, rel=0.15), f"seed {seed}"

    no_truth = tmp_path / "no-truth.mcap"
    fly(no_truth, seed=seed, cycles=40, topics=("/ranges", "/estimate/tracks"))
    errors = range_errors(read_log(no_truth))
    assert errors.reference == "estimate"
    residuals = np.concatenate([values for _, values in errors.pairs.values()])
    # against the least-squares fit the residuals are smaller than the noise, not zero
    assert 0.2 * SIGMA_M < residuals.std() < SIGMA_M, f"seed {seed}"


def test_logs_without_the_topics_are_refused_naming_them(tmp_path: Path, capsys) -> None:
    bare = tmp_path / "bare.mcap"
    with Recorder(bare, drone_id=9) as recorder:
        recorder.write("/status", 1.0, {"state": "idle", "reasons": []})
    status, out, err = run([str(bare), "--out", str(tmp_path / "out")], capsys)
    assert status == 2 and out == ""
    assert "bare.mcap: no trajectories plot: the log has no /estimate/tracks" in err
    assert "no formation error plot: no log has /formation/error" in err
    assert ("bare.mcap: no range error plot: the log has no /ranges and no /truth or "
            "/estimate/tracks") in err
    assert "Traceback" not in err

    tracks_only = tmp_path / "tracks.mcap"
    fly(tracks_only, seed=1, cycles=3, topics=("/estimate/tracks",))
    status, out, err = run([str(tracks_only), "--out", str(tmp_path / "out")], capsys)
    assert status == 2
    assert out.strip() == str(tmp_path / "out" / "trajectories-tracks.png")
    assert "tracks.mcap: no range error plot: the log has no /ranges" in err
    assert_png_with_a_drawing(tmp_path / "out" / "trajectories-tracks.png")

    full = tmp_path / "full.mcap"
    fly(full, seed=1, cycles=3)
    status, out, err = run([str(full), str(tracks_only), "--out", str(tmp_path / "both"),
                            "--only", "formation"], capsys)
    assert status == 0 and out.strip().endswith("formation-error.png")
    assert "tracks.mcap: left out of the formation error plot: no /formation/error" in err


def test_bad_files_and_options_exit_2(tmp_path: Path, capsys) -> None:
    status, _, err = run([str(tmp_path / "missing.mcap"), "--out", str(tmp_path)], capsys)
    assert status == 2 and "missing.mcap: cannot read: No such file or directory" in err
    text = tmp_path / "notes.txt"
    text.write_text("hello\n")
    status, _, err = run([str(text), "--out", str(tmp_path)], capsys)
    assert status == 2 and "notes.txt: not an MCAP file" in err
    good = tmp_path / "good.mcap"
    fly(good, seed=0, cycles=3)
    status, out, err = run([str(good), str(text), "--out", str(tmp_path / "p"),
                            "--only", "trajectories"], capsys)
    assert status == 2 and out.strip().endswith("trajectories-good.png") and "notes.txt" in err
    blocker = tmp_path / "file"
    blocker.write_text("")
    status, _, err = run([str(good), "--out", str(blocker / "sub")], capsys)
    assert status == 2 and "cannot create the directory" in err
    with pytest.raises(SystemExit) as exit_info:
        main(["plot", str(good), "--out", str(tmp_path), "--only", "maps"])
    assert exit_info.value.code == 2
    assert "expected some of trajectories, formation, ranges, got 'maps'" in capsys.readouterr().err


def test_malformed_messages_are_refused_not_a_traceback(tmp_path: Path, capsys) -> None:
    path = tmp_path / "odd.mcap"
    with Recorder(path, drone_id=1) as recorder:
        recorder.write("/estimate/tracks", 1.0, {"node_ids": [1, 2], "positions_enu_m": [[1, 2, 3]],
                                                 "sigma_m": [], "age_s": []})
    status, _, err = run([str(path), "--out", str(tmp_path / "o"), "--only", "trajectories"], capsys)
    assert status == 2
    assert ("odd.mcap: no trajectories plot: /estimate/tracks message 0.positions_enu_m: shape "
            "(1, 3), expected (2, 3)") in err


def test_same_named_logs_get_distinct_files(tmp_path: Path, capsys) -> None:
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        fly(tmp_path / sub / "flight.mcap", seed=1, cycles=3)
    status, out, _ = run([str(tmp_path / "a" / "flight.mcap"), str(tmp_path / "b" / "flight.mcap"),
                          "--out", str(tmp_path / "o"), "--only", "trajectories"], capsys)
    assert status == 0
    assert sorted(Path(line).name for line in out.splitlines()) == [
        "trajectories-flight-0.png", "trajectories-flight-1.png"]
