"""The separation watchdog's prediction on straight flight at present velocities."""

from __future__ import annotations

import numpy as np
import pytest
from uwbswarm.swarm import predicted_breach


def test_an_approaching_pair_is_found_and_a_passing_apart_one_is_not() -> None:
    positions = np.array([[0.0, 0.0, 30.0], [20.0, 0.0, 30.0],      # head on, 10 m/s closing
                          [100.0, 0.0, 30.0], [104.0, 0.0, 30.0],   # 4 m apart but moving apart
                          [0.0, 100.0, 30.0], [30.0, 108.0, 30.0]])  # will pass 8 m apart
    velocities = np.array([[5.0, 0.0, 0.0], [-5.0, 0.0, 0.0],
                           [-3.0, 0.0, 0.0], [3.0, 0.0, 0.0],
                           [5.0, 0.0, 0.0], [-5.0, 0.0, 0.0]])
    assert predicted_breach(positions, velocities, 5.0) == [(0, 1)]
    # beyond the horizon the head-on pair is not yet a breach: 20 m at 10 m/s, 5 m after 1.5 s
    assert predicted_breach(positions, velocities, 5.0, horizon_s=1.4) == []
    assert predicted_breach(positions, velocities, 5.0, horizon_s=1.6) == [(0, 1)]
    # hovering drones predict nothing, however close
    assert predicted_breach(positions[2:4], np.zeros((2, 3)), 5.0) == []
    # a drone with no estimate is left out
    unknown = positions.copy()
    unknown[1] = np.nan
    assert predicted_breach(unknown, velocities, 5.0) == []
    with pytest.raises(ValueError, match=r"must both be \(N, 3\)"):
        predicted_breach(positions, velocities[:2], 5.0)


def test_prediction_matches_dense_sampling(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for trial in range(50):
        n = int(rng.integers(2, 10))
        p = rng.uniform(0.0, 40.0, (n, 3))
        v = rng.normal(0.0, 4.0, (n, 3))
        found = set(predicted_breach(p, v, 5.0, horizon_s=2.0))
        times = np.linspace(0.0, 2.0, 4001)
        for i, j in zip(*np.triu_indices(n, 1), strict=True):
            a, b = p[j] - p[i], v[j] - v[i]
            distance = np.linalg.norm(a[None] + times[:, None] * b[None], axis=1)
            closing = float(a @ b) < 0
            expected = closing and distance.min() < 5.0
            # sampling can miss a grazing minimum by a hair; only clear cases are compared
            if abs(distance.min() - 5.0) > 1e-3:
                assert ((int(i), int(j)) in found) == expected, (seed, trial, i, j)
