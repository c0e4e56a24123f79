"""Formation targets every node computes alike, the PLAN body, and one node's synchronized line."""

from __future__ import annotations

import math

import numpy as np
import pytest
from uwbswarm.daemon.commands import CommandError
from uwbswarm.formation import make_shape
from uwbswarm.swarm import Formation, PlanMessage, formation_targets, plan_duration_s, progress

HEX = Formation("polygon", 15.0, (50.0, 50.0, 30.0), 0.0)


def test_targets_are_the_formation_packages_shapes_turned_to_a_compass_heading() -> None:
    targets = formation_targets("polygon", 6, 15.0, (50.0, 50.0, 30.0), 0.0)
    assert targets.shape == (6, 3)
    np.testing.assert_allclose(targets.mean(axis=0), [50.0, 50.0, 30.0], atol=1e-9)
    sides = np.linalg.norm(targets - np.roll(targets, 1, axis=0), axis=1)
    np.testing.assert_allclose(sides, 15.0)              # a regular hexagon with side 15 m
    np.testing.assert_allclose(targets[0], [50.0, 65.0, 30.0], atol=1e-9)   # heading 0: x axis north
    east = formation_targets("polygon", 6, 15.0, (50.0, 50.0, 30.0), 90.0)
    np.testing.assert_allclose(east[0], [65.0, 50.0, 30.0], atol=1e-9)      # 90: east, clockwise
    # a V points its apex along the heading
    v = formation_targets("v", 5, 10.0, (0.0, 0.0, 20.0), 180.0)
    assert np.argmin(v[:, 1]) == 0
    # the same offsets as uwbswarm.formation.shapes, only turned and placed
    line = formation_targets("line", 4, 8.0, (0.0, 0.0, 10.0), 90.0)
    np.testing.assert_allclose(line[:, 0], make_shape("line", 4, 8.0).offsets_m[:, 0], atol=1e-9)


def test_plan_message_round_trips_and_names_targets_in_node_order() -> None:
    plan = PlanMessage(12, 100.25, 14.5, HEX, (5, 2, 9, 1, 3, 4))
    again = PlanMessage.decode(plan.encode())
    assert again == plan
    np.testing.assert_allclose(again.targets_enu_m(), HEX.targets_enu_m(6))
    np.testing.assert_allclose(again.target_of(9), HEX.targets_enu_m(6)[2])
    with pytest.raises(ValueError, match=r"node 7 has no place in plan 12 \(nodes \[5, 2, 9, 1, 3, 4\]\)"):
        plan.target_of(7)
    with pytest.raises(CommandError, match=r"plan plan_id must be a whole number within 1\.\.65535"):
        PlanMessage(0, 1.0, 1.0, HEX, (1,)).encode()


def test_a_nodes_line_starts_and_stops_at_rest_on_time_within_the_limits(seed: int) -> None:
    rng = np.random.default_rng(seed)
    longest_m = float(rng.uniform(1.0, 150.0))
    speed, accel = float(rng.uniform(2.0, 12.0)), float(rng.uniform(1.0, 5.0))
    duration_s = plan_duration_s(longest_m, speed, accel)
    plan = PlanMessage(1, 40.0, duration_s, HEX, (8, 3, 6))
    target = plan.target_of(3)
    direction = rng.normal(size=3)
    start = target - direction / np.linalg.norm(direction) * longest_m * rng.uniform(0.3, 1.0)
    leg_m = float(np.linalg.norm(target - start))
    times = np.linspace(39.0, 41.0 + duration_s, 4001)
    states = [plan.state_at(3, t, start) for t in times]
    positions = np.array([p for p, _ in states])
    velocities = np.array([v for _, v in states])
    before = times <= 40.0
    np.testing.assert_allclose(positions[before], np.broadcast_to(start, (int(before.sum()), 3)))
    np.testing.assert_allclose(positions[times >= 40.0 + duration_s][0], target, atol=1e-9)
    assert np.all(velocities[times <= 40.0] == 0) and np.all(velocities[times >= 40.0 + duration_s] == 0)
    # on the straight line, monotone, velocity the derivative of position
    along = (positions - start) @ (target - start) / leg_m**2
    assert np.all(np.diff(along) >= -1e-12)
    np.testing.assert_allclose(positions, start + along[:, None] * (target - start), atol=1e-9)
    dt = times[1] - times[0]
    np.testing.assert_allclose(np.gradient(positions, dt, axis=0)[1:-1], velocities[1:-1], atol=speed * 0.02)
    speeds = np.linalg.norm(velocities, axis=1)
    scale = leg_m / longest_m   # this leg against the longest one the duration was made for
    assert speeds.max() <= speed * scale * (1 + 1e-9), (seed, speeds.max(), speed)
    accels = np.abs(np.diff(speeds)) / dt
    assert accels.max() <= accel * scale * 1.02, (seed, accels.max(), accel)
    # one of the limits is reached by the longest leg: the duration is no longer than it need be
    assert math.isclose(speeds.max(), speed * scale, rel_tol=1e-6) or accels.max() >= accel * scale * 0.95


def test_progress_is_shared_smooth_and_whole() -> None:
    s = np.linspace(0.0, 1.0, 10001)
    beta, rate = progress(s)
    assert beta[0] == 0.0 and beta[-1] == pytest.approx(1.0) and np.all(np.diff(beta) >= 0)
    assert rate[0] == 0.0 and rate[-1] == pytest.approx(0.0)
    np.testing.assert_allclose(np.gradient(beta, s)[1:-1], rate[1:-1], atol=2e-3)
    assert plan_duration_s(0.0, 5.0, 2.0) == 0.0
    # without an acceleration limit, speed alone decides
    assert plan_duration_s(100.0, 5.0, None) == pytest.approx(100.0 / 5.0 / 0.8)


def test_start_unwraps_the_bodys_millisecond_counter() -> None:
    wrap_s = 2**32 / 1000
    plan = PlanMessage.decode(PlanMessage(3, wrap_s + 5.0, 2.0, HEX, (1, 2)).encode())
    assert plan.start_swarm_s == pytest.approx(5.0)
    assert plan.start_near(wrap_s + 1.0) == pytest.approx(wrap_s + 5.0)
    assert plan.start_near(3.0) == pytest.approx(5.0)
    p, _ = plan.state_at(1, wrap_s + 100.0, [0.0, 0.0, 30.0])
    np.testing.assert_allclose(p, plan.target_of(1))
    zero = PlanMessage(4, 10.0, 0.0, HEX, (1, 2))
    np.testing.assert_allclose(zero.state_at(2, 9.9, [1.0, 2.0, 3.0])[0], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(zero.state_at(2, 10.0, [1.0, 2.0, 3.0])[0], zero.target_of(2))
