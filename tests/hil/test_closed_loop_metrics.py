"""summary.json's closed-loop figures on made-up samples: collisions counted as events (also a
fast pass between two samples), parked drones not counted, time to formation only on a plan taken
up after the command, formation and localization errors over live drones only, acknowledgements
with failed drones excused."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from uwbswarm_hil.closed_loop.metrics import (
    SampleLog,
    Samples,
    SentCommand,
    collisions,
    commands_acknowledged,
    formation_error,
    formed_at,
    localization_error,
    min_separation,
    summarize,
)

DT = 0.1


def make(truth: np.ndarray, **over: Any) -> Samples:
    """truth (T, N, 3); every other column defaults to: flying, nothing failed, no plan."""
    t, n, _ = truth.shape
    log = SampleLog(tuple(range(3, 3 + n)))
    columns = {
        "estimate": truth.copy(), "reference": np.full((t, n, 3), np.nan),
        "target": np.full((t, n, 3), np.nan), "plan_since_s": np.full((t, n), np.nan),
        "airborne": np.ones((t, n), bool), "on_ground": np.zeros((t, n), bool),
        "failed": np.zeros((t, n), bool), "acked_seq": np.full((t, n), -1),
    }
    columns.update(over)
    for k in range(t):
        def col(name: str, k: int = k) -> list[Any]:
            row = columns[name][k]
            return [None if np.isnan(np.asarray(v, dtype=float)).any() else v for v in row] \
                if name in ("estimate", "reference", "target", "plan_since_s") else list(row)

        log.add(k * DT, truth=truth[k], estimate=col("estimate"), reference=col("reference"),
                target=col("target"), plan_since_s=col("plan_since_s"), airborne=col("airborne"),
                on_ground=col("on_ground"), failed=col("failed"), acked_seq=col("acked_seq"),
                phase=["airborne"] * n)
    return log.samples()


def two_drones(gap_m: np.ndarray) -> np.ndarray:
    """Two drones at 10 m up, east apart by gap_m[k] at sample k."""
    t = len(gap_m)
    truth = np.zeros((t, 2, 3))
    truth[:, :, 2] = 10.0
    truth[:, 1, 0] = gap_m
    return truth


def test_one_collision_per_approach() -> None:
    gaps = np.array([10, 8, 4, 3, 4, 8, 10, 8, 4, 10, 10], dtype=float)
    events = collisions(make(two_drones(gaps)), min_separation_m=5.0)
    assert len(events) == 2, events
    first, second = events
    assert first.nodes == (3, 4) and first.min_distance_m == pytest.approx(3.0)
    # inside from the interval 8 -> 4 (sample 1) to the one 4 -> 8 (ends at sample 5)
    assert (first.start_s, first.end_s) == (pytest.approx(0.1), pytest.approx(0.5))
    assert second.start_s == pytest.approx(0.7) and second.min_distance_m == pytest.approx(4.0)
    # a staying-close pair is still one event
    assert len(collisions(make(two_drones(np.array([10, 4, 4, 4, 4, 10.0]))), 5.0)) == 1
    assert collisions(make(two_drones(gaps)), min_separation_m=2.9) == []


def test_a_fast_pass_between_two_samples_is_a_collision() -> None:
    # drone 4 flies through drone 3's spot between two samples: 6 m before, 6 m after
    truth = np.zeros((3, 2, 3))
    truth[:, :, 2] = 10.0
    truth[:, 1, 0] = [18.0, 6.0, -6.0]
    events = collisions(make(truth), min_separation_m=5.0)
    assert len(events) == 1 and events[0].min_distance_m == pytest.approx(0.0, abs=1e-9)
    smallest, pair, when_s = min_separation(make(truth))
    assert smallest == pytest.approx(0.0, abs=1e-9) and pair == (3, 4) and when_s == pytest.approx(0.1)


def test_parked_drones_are_not_collisions_but_one_landing_beside_another_is() -> None:
    gaps = np.full(4, 2.0)
    truth = two_drones(gaps)
    parked = make(truth, on_ground=np.ones((4, 2), bool))
    assert collisions(parked, 5.0) == [] and min_separation(parked) == (None, None, None)
    one_flying = np.ones((4, 2), bool)
    one_flying[:, 1] = False
    assert len(collisions(make(truth, on_ground=one_flying), 5.0)) == 1


def test_min_separation_with_many_drones(seed: int) -> None:
    rng = np.random.default_rng(seed)
    truth = rng.uniform(-50, 50, size=(20, 5, 3))
    truth[..., 2] = 20.0
    smallest, pair, _ = min_separation(make(truth))
    # never above the smallest distance at the samples themselves
    at_samples = min(float(np.linalg.norm(truth[k, i] - truth[k, j]))
                     for k in range(20) for i in range(5) for j in range(i + 1, 5))
    assert smallest is not None and smallest <= at_samples + 1e-9, (seed, smallest, at_samples)
    assert pair is not None and pair[0] < pair[1], seed


def formation_run() -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Two drones flying to targets 20 m east of where they start, from t = 0.5 s (the plan);
    at t = 1.5 s both are within 1.5 m."""
    t = 30
    truth = np.zeros((t, 2, 3))
    truth[:, 1, 1] = 15.0
    truth[:, :, 2] = 10.0
    progress = np.clip((np.arange(t) * DT - 0.5) / 1.2, 0.0, 1.0)       # at the target from 1.7 s
    truth[:, :, 0] = (20.0 * progress)[:, None]
    target = np.zeros((t, 2, 3))
    target[:, 0] = [20.0, 0.0, 10.0]
    target[:, 1] = [20.0, 15.0, 10.0]
    plan_since = np.full((t, 2), np.nan)
    plan_since[5:] = 0.5
    target[:5] = np.nan
    reference = truth.copy()
    reference[:, :, 0] += 0.4        # a steady 0.4 m tracking error
    return truth, {"target": target, "plan_since_s": plan_since, "reference": reference}


def test_time_to_formation_counts_only_a_plan_after_the_command() -> None:
    truth, cols = formation_run()
    samples = make(truth, **cols)
    first = formed_at(samples, after_s=0.3, tolerance_m=1.5)
    # 20 m x progress >= 18.5 m: progress 0.925, t = 0.5 + 1.11 = 1.61 s -> the 1.7 s sample
    assert first == pytest.approx(1.7)
    # a plan taken up before the command does not count (the drones sit at an old target)
    assert formed_at(samples, after_s=0.6, tolerance_m=1.5) is None
    assert formed_at(samples, after_s=0.3, tolerance_m=0.01) == pytest.approx(1.7)


def test_time_to_formation_ignores_a_failed_drone_and_needs_every_live_one() -> None:
    truth, cols = formation_run()
    stuck = truth.copy()
    stuck[:, 1, 0] = 0.0                       # drone 4 never moves
    assert formed_at(make(stuck, **cols), 0.3, 1.5) is None
    failed = np.zeros((30, 2), bool)
    failed[10:, 1] = True                      # ... it failed at 1.0 s: the others formed at 1.7 s
    assert formed_at(make(stuck, failed=failed, **cols), 0.3, 1.5) == pytest.approx(1.7)
    landed = np.ones((30, 2), bool)
    landed[:, 1] = False                       # not flying at all: not live either
    assert formed_at(make(stuck, airborne=landed, **cols), 0.3, 1.5) == pytest.approx(1.7)


def test_formation_error_final_and_after_formed() -> None:
    truth, cols = formation_run()
    truth[-1, 0, 0] += 3.0                     # the last sample: drone 3 is 3 m off its target
    samples = make(truth, **cols)
    error = formation_error(samples, formed_s=1.7, end_s=samples.t_s[-1])
    assert error["final_rms"] == pytest.approx(math.sqrt(3.0 ** 2 / 2))
    # after formed: the tracking error against the reference, 0.4 m, but 3 m - 0.4 m at the end
    assert error["max_after_formed"] == pytest.approx(2.6)
    early = formation_error(samples, formed_s=1.7, end_s=2.5)
    assert early["final_rms"] == pytest.approx(0.0, abs=1e-9)
    assert early["max_after_formed"] == pytest.approx(0.4)
    assert formation_error(samples, formed_s=None, end_s=2.5)["max_after_formed"] is None


def test_localization_error_over_live_drones_only() -> None:
    truth = two_drones(np.full(10, 20.0))
    estimate = truth.copy()
    estimate[:, 0, 1] += 0.3
    estimate[:, 1, 1] += 5.0                   # drone 4's estimate is far off, but it has failed
    failed = np.zeros((10, 2), bool)
    failed[:, 1] = True
    airborne = np.ones((10, 2), bool)
    airborne[:2, 0] = False                    # the first samples: still on the ground
    estimate[:2, 0, 1] += 10.0
    loc = localization_error(make(truth, estimate=estimate, failed=failed, airborne=airborne))
    assert loc["rms"] == pytest.approx(0.3) and loc["max"] == pytest.approx(0.3) and loc["samples"] == 8


def test_acknowledgements() -> None:
    t = 20
    acked = np.full((t, 3), -1)
    acked[3:, :] = 1                    # command 1 (t = 0.1 s) acknowledged by all from 0.3 s
    acked[12:, 0] = 2                   # command 2 (t = 1.0 s): node 3 only ...
    acked[14:, 1] = 2                   # ... and node 4; node 5 failed at 1.1 s before acknowledging
    truth = np.zeros((t, 3, 3))
    truth[:, :, 0] = [0.0, 10.0, 20.0]
    commands = [SentCommand(0.1, "takeoff", 1), SentCommand(1.0, "hold", 2),
                SentCommand(1.5, "form", None, "not supported yet"), SentCommand(1.6, "land", 3)]
    samples = make(truth, acked_seq=acked)
    result = commands_acknowledged(samples, commands, failed_at_s={5: 1.1})
    # land (seq 3) reached no one; the failed node is not expected to hear it
    assert result["sent"] == 3 and result["acknowledged"] == 2, result
    assert result["missing"] == [{"seq": 3, "kind": "land", "at_s": 1.6, "nodes": [3, 4]}]
    assert result["not_sent"] == [{"kind": "form", "at_s": 1.5, "why": "not supported yet"}]
    # without the failure, node 5 owes command 2
    result = commands_acknowledged(samples, commands[:2], failed_at_s={})
    assert result["acknowledged"] == 1 and result["missing"][0]["nodes"] == [5]
    # an acknowledgement from before the command was sent is not one
    early = np.full((t, 3), 2)
    assert commands_acknowledged(make(truth, acked_seq=early), [SentCommand(1.0, "hold", 3)], {})[
        "acknowledged"] == 0


def test_summary_fields() -> None:
    truth, cols = formation_run()
    acked = np.full((30, 2), 3)
    samples = make(truth, acked_seq=acked, **cols)
    commands = [SentCommand(0.0, "takeoff", 1), SentCommand(0.3, "form", 2), SentCommand(2.5, "land", 3)]
    summary = summarize(samples, commands, {}, min_separation_m=5.0, formation_tolerance_m=1.5)
    assert summary["collisions"] == 0 and summary["min_separation_m"] == 15.0
    assert summary["time_to_formation_s"] == pytest.approx(1.4)
    assert summary["formed_at_s"] == pytest.approx(1.7)
    # final: at the land command (2.5 s), at the targets; after formed: the 0.4 m tracking error
    assert summary["formation_error_m"] == {"final_rms": 0.0, "max_after_formed": 0.4}
    assert summary["localization_error_m"]["rms"] == 0.0
    assert summary["commands_acknowledged"]["acknowledged"] == 3
    import json

    json.dumps(summary, allow_nan=False)  # summary.json has no NaN
    none = summarize(samples, commands[:1], {}, min_separation_m=5.0, formation_tolerance_m=1.5)
    assert none["time_to_formation_s"] is None and none["formation_error_m"] == {
        "final_rms": None, "max_after_formed": None}


def test_reformation_after_a_loss() -> None:
    truth, cols = formation_run()
    failed = np.zeros((30, 2), bool)
    failed[10:, 1] = True                       # drone 4 lost at 1.0 s
    commands = [SentCommand(0.0, "takeoff", 1), SentCommand(0.3, "form", 2)]
    # the survivors keep flying the old plan: not a re-formation
    summary = summarize(make(truth, failed=failed, **cols), commands, {4: 1.0}, min_separation_m=5.0,
                        formation_tolerance_m=1.5)
    assert summary["reformations"] == [{"node": 4, "failed_at_s": 1.0, "reformed_at_s": None,
                                        "time_to_reform_s": None}]
    # the leader's new plan from 1.2 s, at its target from 1.7 s
    cols["plan_since_s"][12:, 0] = 1.2
    summary = summarize(make(truth, failed=failed, **cols), commands, {4: 1.0}, min_separation_m=5.0,
                        formation_tolerance_m=1.5)
    assert summary["reformations"][0]["reformed_at_s"] == pytest.approx(1.7)
    assert summary["reformations"][0]["time_to_reform_s"] == pytest.approx(0.7)
