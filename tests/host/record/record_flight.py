"""A short synthetic flight logged the way the daemon logs it: a ground station and two
beacons (anchors), three drones flying, noisy ranges, localize() run for real each cycle."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from uwbswarm.localization import localize
from uwbswarm.record import Recorder
from uwbswarm.record.replay import localize_input_message, localize_output_message

NODE_IDS = [0, 1, 2, 3, 4, 5]
ANCHORS = {0: [0.0, 0.0, 0.0], 1: [40.0, 0.0, 2.0], 2: [0.0, 40.0, 2.0]}
SIGMA_M = 0.1
CYCLE_S = 0.5


def truth_at(t_s: float) -> np.ndarray:
    p = np.zeros((6, 3))
    for k, anchor in ANCHORS.items():
        p[k] = anchor
    for j, k in enumerate((3, 4, 5)):
        angle = 0.2 * t_s + 2.0 * np.pi * j / 3
        p[k] = [20.0 + 10.0 * np.cos(angle), 20.0 + 10.0 * np.sin(angle), 25.0 + 2.0 * j]
    return p


def fly(path: Path, seed: int, *, cycles: int = 12, drone_id: int = 3, close: bool = True,
        topics: tuple[str, ...] = ("/ranges", "/estimate/tracks", "/truth", "/plan",
                                   "/formation/error")) -> Recorder:
    """Log `cycles` control cycles; localization always, the other topics as asked."""
    rng = np.random.default_rng(seed)
    recorder = Recorder(path, drone_id=drone_id, flush_every_s=1.0)
    targets = truth_at(0.0) + np.array([0.0, 0.0, 5.0])
    if "/plan" in topics:
        recorder.write("/plan", 0.0, {"plan_id": "p1", "start_swarm_s": 0.0, "node_ids": [3, 4, 5],
                                      "targets_enu_m": targets[3:], "duration_s": 30.0,
                                      "shape": "triangle"})
    for cycle in range(cycles):
        now_s = 1.0 + CYCLE_S * cycle
        truth = truth_at(now_s)
        d = np.linalg.norm(truth[:, None] - truth[None], axis=2)
        noise = np.triu(rng.normal(0.0, SIGMA_M, d.shape), 1)
        d = np.abs(d + noise + noise.T)
        np.fill_diagonal(d, 0.0)
        d[1, 2] = d[2, 1] = np.nan  # the beacons do not range each other
        altitudes = truth[:, 2] + rng.normal(0.0, 0.3, 6)
        kwargs = {"dim": 3, "sigma": SIGMA_M, "altitudes": altitudes, "altitude_sigma_m": 0.5,
                  "anchors": ANCHORS}
        recorder.write("/localization/input", now_s,
                       localize_input_message(NODE_IDS, d, cycle=cycle, **kwargs))
        solution = localize(d, **kwargs)
        recorder.write("/localization/output", now_s,
                       localize_output_message(NODE_IDS, solution, cycle=cycle))
        estimate = solution.enu_m()
        if "/ranges" in topics:
            recorder.write("/ranges", now_s, {"node_ids": NODE_IDS, "distance_m": d,
                                              "sigma_m": np.where(np.isnan(d), np.nan, SIGMA_M),
                                              "age_s": np.where(np.isnan(d), np.nan, 0.1)})
        if "/estimate/tracks" in topics:
            recorder.write("/estimate/tracks", now_s, {"node_ids": NODE_IDS,
                                                       "positions_enu_m": estimate,
                                                       "sigma_m": [0.1] * 6, "age_s": [0.0] * 6})
        if "/truth" in topics:
            recorder.write("/truth", now_s, {"node_ids": NODE_IDS, "positions_enu_m": truth})
        if "/formation/error" in topics:
            own = NODE_IDS.index(drone_id)
            recorder.write("/formation/error", now_s, {
                "error_m": float(np.linalg.norm(estimate[own] - targets[own])),
                "target_enu_m": targets[own], "estimate_enu_m": estimate[own], "node_id": drone_id})
        recorder.maybe_flush(now_s)
    if close:
        recorder.close()
    return recorder
