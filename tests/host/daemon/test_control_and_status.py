"""The control loop's pure parts (estimator, guidance, watchdog) and what the daemon shows."""

from __future__ import annotations

import io

import numpy as np
import pytest
from uwbswarm.daemon.control import Guidance, SwarmEstimator, Watchdog
from uwbswarm.daemon.range_table import Snapshot
from uwbswarm.daemon.runner import run
from uwbswarm.daemon.status import StatusPrinter, logfmt

ANCHORS = {0: np.array([0.0, 0.0, 1.5]), 1: np.array([40.0, 0.0, 3.0]), 2: np.array([0.0, 40.0, 2.0])}


def snapshot(truth: dict[int, np.ndarray], rng: np.random.Generator, sigma_m: float = 0.0,
             drop: tuple[tuple[int, int], ...] = ()) -> Snapshot:
    ids = tuple(sorted(truth))
    n = len(ids)
    d = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            d[i, j] = d[j, i] = np.linalg.norm(truth[ids[i]] - truth[ids[j]]) + rng.normal(0, sigma_m)
    for a, b in drop:
        i, j = ids.index(a), ids.index(b)
        d[i, j] = d[j, i] = np.nan
    s = np.where(np.isfinite(d), max(sigma_m, 0.02), np.nan)
    return Snapshot(10.0, ids, d, s, np.where(np.isfinite(d), 0.05, np.nan))


def test_estimator_places_its_drone_and_says_why_when_it_cannot(seed: int) -> None:
    rng = np.random.default_rng(seed)
    truth = {**ANCHORS, 3: np.array([12.0, 9.0, 20.0]), 4: np.array([25.0, 18.0, 20.5])}
    est = SwarmEstimator(3, ANCHORS).estimate(snapshot(truth, rng, 0.03), {3: 20.0, 4: 20.5})
    assert est.ok, (seed, est.why)
    assert np.linalg.norm(est.own_enu_m - truth[3]) < 0.2, seed
    assert est.data_age_s == pytest.approx(0.05)
    assert est.inputs["anchors"].keys() == {0, 1, 2}  # localize's own arguments, for the log
    few = SwarmEstimator(3, ANCHORS).estimate(snapshot(truth, rng, drop=((3, 0), (3, 1), (3, 2))), {})
    assert not few.ok and "only 1 fresh range" in few.why and few.own_enu_m is None


def test_guidance_shifts_targets_by_the_filtered_offset() -> None:
    g = Guidance(time_constant_s=2.0)
    target = np.array([10.0, 0.0, 20.0])
    assert np.allclose(g.to_fc(target), target)  # no offset known yet
    for k in range(100):  # the flight controller's GPS sits 3 m east of the UWB frame
        g.observe(0.1 * k, np.array([3.0 + (-1) ** k * 0.5, 0.0, 0.0]), np.zeros(3))
    assert g.to_fc(target) == pytest.approx([13.0, 0.0, 20.0], abs=0.05)  # noise filtered out


def test_watchdog_holds_then_lands_and_recovers_only_before_landing() -> None:
    w = Watchdog(land_after_stale_s=5.0)
    assert w.update(0.0, True, "") is None and w.state == "ok"
    assert w.update(1.0, False, "board silent") == "hold" and w.why == "board silent"
    assert w.update(3.0, False, "board silent") is None
    assert w.update(4.0, True, "") == "ok"
    assert w.update(5.0, False, "no ranges") == "hold"
    assert w.update(10.5, False, "no ranges") == "land"
    assert w.update(11.0, True, "") is None and w.state == "land"  # landing is not undone


def test_status_lines_are_logfmt_and_only_on_change() -> None:
    out = io.StringIO()
    p = StatusPrinter(out, "lines")
    status = {"state": "airborne", "board": "ready", "phase": "airborne", "why": ""}
    p.status(0.0, status)
    p.status(1.0, status)           # nothing changed: no new line
    p.status(2.0, {**status, "board": "silent"})
    p.event(2.5, "warning", "holding on the flight controller's estimate: board silent")
    lines = out.getvalue().splitlines()
    assert len(lines) == 3
    assert lines[0].startswith("t=0.000 level=info msg=status state=airborne board=ready")
    assert 'msg="holding on the flight controller\'s estimate: board silent"' in lines[2]
    assert logfmt({"a": None, "b": [1.0, float("nan")], "c": ""}) == 'a=- b=1.00,- c=""'


def test_table_redraws_in_place() -> None:
    out = io.StringIO()
    p = StatusPrinter(out, "table")
    p.status(0.0, {"node_id": 3, "state": "ground"})
    p.status(1.5, {"node_id": 3, "state": "airborne"})
    assert "\x1b[2F\x1b[J" in out.getvalue()  # the first table's two lines erased


def test_runner_steps_on_the_clock_it_is_given() -> None:
    class FakeDaemon:
        def __init__(self) -> None:
            self.steps: list[float] = []
            from uwbswarm.daemon.daemon import Events

            self.events = Events()

        def step(self, now_s: float) -> None:
            self.steps.append(now_s)
            if len(self.steps) == 3:
                self.events.add(now_s, "info", "airborne")

        def status(self, now_s: float) -> dict[str, object]:
            return {"state": "ground"}

    clock = {"t": 100.0}
    daemon = FakeDaemon()
    out = io.StringIO()
    steps = run(daemon, clock=lambda: clock["t"], sleep=lambda s: clock.__setitem__("t", clock["t"] + s),
                should_stop=lambda: len(daemon.steps) >= 5, printer=StatusPrinter(out, "lines"), step_s=0.01)
    assert steps == 5
    assert daemon.steps == pytest.approx([100.0, 100.01, 100.02, 100.03, 100.04])
    assert "msg=airborne" in out.getvalue()
