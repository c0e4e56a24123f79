"""The leader's plans: assignment, synchronized lines that keep the separation, ids, re-forming."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from swarm_cases import command, flown, form, scattered, smallest_gap_m
from uwbswarm.formation import Limits
from uwbswarm.formation.trajectory import pair_indices, stage_min_pair_distances
from uwbswarm.swarm import Coordinator, LiveSet, PlanMessage, PlanRefusedError, formation_targets
from uwbswarm_protocol import CommandKind

LIMITS = Limits(min_separation_m=5.0, tracking_error_m=0.5, max_speed_mps=5.0, max_accel_mps2=2.0)
PLANNING_M = LIMITS.planning_separation_m  # 6 m


def _exact_min_gap(plan: PlanMessage, starts: dict[int, np.ndarray]) -> float:
    begins = np.array([starts[n] for n in plan.node_ids])
    i, j = pair_indices(len(plan.node_ids))
    return float(stage_min_pair_distances(begins, plan.targets_enu_m(), i, j).min())


def _check_flight(plan: PlanMessage, starts: dict[int, np.ndarray], seed: int = -1) -> None:
    """Every node ends on its target at the same time, and no pair comes closer than the planning
    separation anywhere on the lines (sampled and exact)."""
    times, positions = flown(plan, starts)
    np.testing.assert_allclose(positions[-1], plan.targets_enu_m(), atol=1e-9)
    assert smallest_gap_m(positions) >= PLANNING_M - 1e-9, seed
    assert _exact_min_gap(plan, starts) >= PLANNING_M - 1e-9, seed
    speeds = np.linalg.norm(np.diff(positions, axis=0), axis=2) / np.diff(times)[:, None]
    assert speeds.max() <= LIMITS.max_speed_mps * 1.001, (seed, speeds.max())


def _hexagon(seed: int, now_s: float = 100.0):
    rng = np.random.default_rng(seed)
    ids = [1, 2, 3, 4, 5, 6]
    starts = scattered(rng, ids)
    leader = Coordinator(1, LIMITS)
    plan = leader.on_operator(form(), starts, LiveSet.of(ids, now_s), now_s)
    assert plan is not None
    return leader, plan, starts


def test_form_for_six_drones_is_a_hexagon_on_synchronized_lines_that_keep_the_separation(seed: int) -> None:
    leader, plan, starts = _hexagon(seed)
    assert sorted(plan.node_ids) == [1, 2, 3, 4, 5, 6] and plan.plan_id == 1
    targets = plan.targets_enu_m()
    np.testing.assert_allclose(targets, formation_targets("polygon", 6, 15.0, (50.0, 50.0, 30.0), 0.0))
    np.testing.assert_allclose(np.linalg.norm(targets - np.roll(targets, 1, axis=0), axis=1), 15.0)
    assert plan.start_swarm_s == pytest.approx(101.0)   # now + the start delay
    _check_flight(plan, starts, seed)
    # the assignment is the least squared movement (what CAPT's guarantee is for)
    current = np.array([starts[n] for n in plan.node_ids])
    cost = float(((targets - current) ** 2).sum())
    ids = list(starts)
    best = min(float(sum(((targets[k] - starts[ids[p[k]]]) ** 2).sum() for k in range(6)))
               for p in itertools.permutations(range(6)))
    assert cost == pytest.approx(best), seed
    # the duration is the longest leg's at the limits, on the body's 0.1 s grid
    longest = float(np.linalg.norm(targets - current, axis=1).max())
    assert plan.duration_s * 5.0 >= longest and plan.duration_s == round(plan.duration_s, 1)
    # the leader keeps it as its own plan, others are not leaders and return nothing
    assert leader.plan == plan and leader.formation is not None and leader.engaged
    assert Coordinator(3, LIMITS).on_operator(form(), starts, LiveSet.of(starts, 100.0), 100.0) is None
    # what goes on the air decodes to the same plan
    assert PlanMessage.decode(plan.encode()) == plan


def test_plan_ids_grow_and_a_lower_or_equal_one_is_ignored(seed: int) -> None:
    leader, first, starts = _hexagon(seed)
    follower = Coordinator(4, LIMITS)
    assert follower.on_plan(first) and follower.plan == first
    assert not follower.on_plan(first)              # a relayed copy
    assert not leader.on_plan(first)                # the leader hears its own plan back
    moved = leader.on_operator(command(CommandKind.MOVE, 2, by_enu_m=(20.0, 0.0)), starts,
                               LiveSet.of(starts, 105.0), 105.0)
    assert moved is not None and moved.plan_id == 2
    assert follower.on_plan(moved) and not follower.on_plan(first)
    assert follower.plan == moved and follower.max_plan_id == 2
    assert follower.formation == moved.formation


def test_a_lost_drone_gives_the_others_an_n_minus_1_polygon(seed: int) -> None:
    leader, hexagon, _ = _hexagon(seed)
    rng = np.random.default_rng(seed)
    lost = int(rng.choice([2, 3, 4, 5, 6]))
    after_s = hexagon.start_swarm_s + hexagon.duration_s + 3.0
    estimates = {n: hexagon.target_of(n) + rng.normal(0.0, 0.2, 3) for n in hexagon.node_ids}
    live = LiveSet.of([n for n in hexagon.node_ids if n != lost], after_s)
    pentagon = leader.on_membership(live, estimates, after_s)
    assert pentagon is not None and pentagon.plan_id == 2
    assert sorted(pentagon.node_ids) == sorted(live.ids) and lost not in pentagon.node_ids
    targets = pentagon.targets_enu_m()
    np.testing.assert_allclose(np.linalg.norm(targets - np.roll(targets, 1, axis=0), axis=1), 15.0)
    np.testing.assert_allclose(targets.mean(axis=0), [50.0, 50.0, 30.0], atol=1e-9)
    assert pentagon.formation.shape == "polygon" and pentagon.start_swarm_s == pytest.approx(after_s + 1.0)
    _check_flight(pentagon, estimates, seed)
    # the lost drone may still be up there, or fall straight down: no target and no line comes
    # within the planning separation of that column
    column = estimates[lost][:2]
    for node in pentagon.node_ids:
        a, b = estimates[node][:2], pentagon.target_of(node)[:2]
        t = np.clip(np.dot(column - a, b - a) / max(np.dot(b - a, b - a), 1e-12), 0.0, 1.0)
        assert np.linalg.norm(a + t * (b - a) - column) >= LIMITS.planning_separation_m - 1e-6, (seed, node)
    # the same drones again: nothing to do
    assert leader.on_membership(live, estimates, after_s + 0.5) is None


def test_a_drone_lost_during_a_move_reforms_when_the_move_is_over(seed: int) -> None:
    leader, hexagon, _ = _hexagon(seed)
    during_s = hexagon.start_swarm_s + hexagon.duration_s / 2
    live = LiveSet.of([1, 2, 3, 5, 6], during_s)
    # its lines start on the hexagon's targets: no estimate is needed
    pentagon = leader.on_membership(live, {}, during_s)
    assert pentagon is not None
    assert pentagon.start_swarm_s == pytest.approx(hexagon.start_swarm_s + hexagon.duration_s)
    _check_flight(pentagon, {n: hexagon.target_of(n) for n in pentagon.node_ids}, seed)


def test_the_next_leader_takes_over_with_the_next_plan_id(seed: int) -> None:
    old_leader, hexagon, starts = _hexagon(seed)
    nodes = {n: Coordinator(n, LIMITS) for n in (2, 3, 4, 5, 6)}
    for node in nodes.values():
        assert node.on_plan(hexagon)
    after_s = hexagon.start_swarm_s + hexagon.duration_s + 1.0
    estimates = {n: hexagon.target_of(n) for n in hexagon.node_ids}
    live = LiveSet.of([2, 3, 4, 5, 6], after_s)      # node 1 (the leader) went silent
    plans = {n: node.on_membership(live, estimates, after_s) for n, node in nodes.items()}
    assert all(plans[n] is None for n in (3, 4, 5, 6))
    new = plans[2]
    assert new is not None and new.plan_id == hexagon.plan_id + 1 and sorted(new.node_ids) == [2, 3, 4, 5, 6]
    for n in (3, 4, 5, 6):
        assert nodes[n].on_plan(new)
    # the old leader, back with a stale view, publishes a plan with an id already used: ignored
    late = old_leader.on_operator(form(heading_deg=10.0), starts, LiveSet.of(range(1, 7), after_s), after_s)
    assert late is not None and late.plan_id == new.plan_id
    assert not any(nodes[n].on_plan(late) for n in (3, 4, 5, 6))
    assert all(nodes[n].plan == new for n in (3, 4, 5, 6))
    # a node that has seen higher ids numbers after them
    nodes[2].max_plan_id = 40
    again = nodes[2].on_membership(LiveSet.of([2, 3, 4, 5], after_s + 30.0),
                                   {n: new.target_of(n) for n in new.node_ids}, after_s + 30.0)
    assert again is not None and again.plan_id == 41


def test_move_and_rotate_move_and_turn_the_active_formation(seed: int) -> None:
    leader, hexagon, _ = _hexagon(seed)
    at_s = hexagon.start_swarm_s + hexagon.duration_s + 1.0
    here = {n: hexagon.target_of(n) for n in hexagon.node_ids}
    live = LiveSet.of(here, at_s)
    moved = leader.on_operator(command(CommandKind.MOVE, 2, by_enu_m=(100.0, -20.0, 5.0)), here, live, at_s)
    assert moved is not None and moved.node_ids == hexagon.node_ids   # a translation keeps every slot
    shift = np.array([100.0, -20.0, 5.0])
    np.testing.assert_allclose(moved.targets_enu_m(), hexagon.targets_enu_m() + shift, atol=1e-9)
    assert moved.formation.centre_enu_m == (150.0, 30.0, 35.0)
    _check_flight(moved, here, seed)
    at_s = moved.start_swarm_s + moved.duration_s + 1.0
    there = {n: moved.target_of(n) for n in moved.node_ids}
    turned = leader.on_operator(command(CommandKind.ROTATE, 3, by_deg=30.0), there, LiveSet.of(there, at_s),
                                at_s)
    assert turned is not None and turned.formation.heading_deg == 30.0
    centre = np.array([150.0, 30.0, 35.0])
    angle = np.radians(-30.0)                         # clockwise seen from above
    c, s = np.cos(angle), np.sin(angle)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    expected = (moved.targets_enu_m() - centre) @ rotation.T + centre
    got = turned.targets_enu_m()
    assert all(np.min(np.linalg.norm(got - p, axis=1)) < 1e-6 for p in expected)   # the same set of places
    _check_flight(turned, there, seed)
    # a rotate issued while a plan still flies starts when that plan ends
    again = leader.on_operator(command(CommandKind.ROTATE, 4, by_deg=-15.0), there, LiveSet.of(there, at_s),
                               at_s + 1.0)
    assert again is not None
    assert again.start_swarm_s == pytest.approx(turned.start_swarm_s + turned.duration_s)


def test_hold_disengages_and_move_engages_again(seed: int) -> None:
    leader, hexagon, _ = _hexagon(seed)
    at_s = hexagon.start_swarm_s + hexagon.duration_s + 1.0
    here = {n: hexagon.target_of(n) for n in hexagon.node_ids}
    assert leader.on_operator(command(CommandKind.HOLD), here, LiveSet.of(here, at_s), at_s) is None
    assert not leader.engaged
    five = LiveSet.of([1, 2, 3, 4, 5], at_s)
    assert leader.on_membership(five, here, at_s) is None          # holding: no re-forming
    moved = leader.on_operator(command(CommandKind.MOVE, by_enu_m=(10.0, 0.0)), here, five, at_s)
    assert moved is not None and len(moved.node_ids) == 5 and leader.engaged


def _six(now_s: float = 0.0) -> tuple[dict[int, np.ndarray], LiveSet]:
    starts = {n: np.array([12.0 * n, 0.0, 30.0]) for n in range(1, 7)}
    return starts, LiveSet.of(starts, now_s)


def test_refusals_say_why_in_words() -> None:
    starts, live = _six()
    leader = Coordinator(1, LIMITS)
    cases = [
        (form(spacing_m=5.5), "tracking_error_m: adjacent drones would be 5.500 m apart, below the minimum "
                              r"separation plus twice the tracking error \(6.000 m\)"),
        (form(spacing_m=4.0), "min_separation_m: adjacent drones would be 4.000 m apart"),
        (form(shape="pair"), "shape 'pair' needs exactly 2 drones, the swarm has 6"),
        (command(CommandKind.MOVE, by_enu_m=(1.0, 0.0)), "no formation to move: form one first"),
        (command(CommandKind.ROTATE, by_deg=10.0), "no formation to rotate: form one first"),
    ]
    for cmd, message in cases:
        with pytest.raises(PlanRefusedError, match=message):
            leader.on_operator(cmd, starts, live, 0.0)
    assert leader.plan is None and leader.formation is None and leader.max_plan_id == 0
    with pytest.raises(PlanRefusedError, match=r"no position estimate for node\(s\) \[4\]"):
        leader.on_operator(form(), {n: p for n, p in starts.items() if n != 4}, live, 0.0)
    banded = Coordinator(1, Limits(max_altitude_m=25.0))
    with pytest.raises(PlanRefusedError, match=r"max_altitude_m: at altitude 30\.0 m the highest drone"):
        banded.on_operator(form(), starts, live, 0.0)
    close = {1: np.array([0.0, 0.0, 30.0]), 2: np.array([4.0, 0.0, 30.0])}
    with pytest.raises(PlanRefusedError, match="min_separation_m: nodes 1 and 2 are already 4 m apart"):
        leader.on_operator(form(shape="pair", spacing_m=8.0), close, LiveSet.of(close, 0.0), 0.0)
    # two drones turned by a right angle on 6.5 m: the straight lines would pass 4.6 m apart
    crossing = {1: np.array([-3.25, 0.0, 30.0]), 2: np.array([3.25, 0.0, 30.0])}
    with pytest.raises(PlanRefusedError, match=r"the straight synchronized move is not safe .*nodes 1 and 2 "
                                               r"would come within 4.596 m"):
        leader.on_operator(form(shape="pair", spacing_m=6.5, centre=(0.0, 0.0)), crossing,
                           LiveSet.of(crossing, 0.0), 0.0)
    # a refused move leaves the formation as it was
    plan = leader.on_operator(form(), starts, live, 0.0)
    assert plan is not None
    with pytest.raises(PlanRefusedError,
                       match=r"move: the formation's centre would be at altitude -270 m, outside "
                             r"1\.\.6000 m"):
        leader.on_operator(command(CommandKind.MOVE, by_enu_m=(0.0, 0.0, -300.0)), starts, live, 1.0)
    assert leader.formation == plan.formation and leader.plan == plan


def test_a_refused_reformation_says_who_is_lost_and_waits_before_trying_again() -> None:
    starts, live = _six()
    leader = Coordinator(1, LIMITS, retry_s=1.0)
    plan = leader.on_operator(form(), starts, live, 0.0)
    assert plan is not None
    after_s = plan.start_swarm_s + plan.duration_s + 1.0
    five = LiveSet.of([1, 2, 3, 4, 6], after_s)
    with pytest.raises(PlanRefusedError, match=r"re-forming for nodes \[1, 2, 3, 4, 6\] \(lost node\(s\) "
                                               r"\[5\]\) refused: no position estimate for node\(s\) \[2\]"):
        leader.on_membership(five, {n: plan.target_of(n) for n in (1, 3, 4, 6)}, after_s)
    assert leader.on_membership(five, {}, after_s + 0.5) is None      # not again so soon
    with pytest.raises(PlanRefusedError, match="re-forming"):
        leader.on_membership(five, {}, after_s + 1.0)
    again = leader.on_membership(five, {n: plan.target_of(n) for n in five.ids}, after_s + 2.0)
    assert again is not None and again.plan_id == 2


def test_a_pair_inside_the_tracking_margin_may_fly_if_it_only_opens() -> None:
    starts = {1: np.array([0.0, 0.0, 30.0]), 2: np.array([5.5, 0.0, 30.0])}
    plan = Coordinator(1, LIMITS).on_operator(form(shape="pair", spacing_m=10.0, centre=(2.75, 40.0),
                                                   heading_deg=90.0), starts, LiveSet.of(starts, 0.0), 0.0)
    assert plan is not None
    _, positions = flown(plan, starts)
    assert smallest_gap_m(positions) >= 5.5 - 1e-9


def test_random_formations_are_safe_or_refused_in_words(seed: int) -> None:
    rng = np.random.default_rng(seed)
    planned = 0
    for trial in range(25):
        count = int(rng.integers(2, 13))
        ids = sorted(int(n) for n in rng.choice(32, count, replace=False))
        starts = scattered(rng, ids, apart_m=float(rng.uniform(5.2, 12.0)), box_m=60.0)
        shape = str(rng.choice(["polygon", "line", "v", "grid"]))
        cmd = form(shape=shape, spacing_m=float(rng.uniform(6.0, 20.0)), centre=tuple(rng.uniform(0, 80, 2)),
                   heading_deg=float(rng.uniform(0, 360)), altitude_m=float(rng.uniform(20, 40)))
        try:
            plan = Coordinator(ids[0], LIMITS).on_operator(cmd, starts, LiveSet.of(ids, 10.0), 10.0)
        except PlanRefusedError as error:
            assert str(error), (seed, trial)
            continue
        assert plan is not None
        planned += 1
        begins = np.array([starts[n] for n in plan.node_ids])
        i, j = pair_indices(count)
        required = np.minimum(PLANNING_M, np.linalg.norm(begins[i] - begins[j], axis=1))
        _, positions = flown(plan, starts, samples=201)
        gaps = np.linalg.norm(positions[:, i] - positions[:, j], axis=2).min(axis=0)
        assert np.all(gaps >= required - 1e-9), (seed, trial)
    assert planned >= 10, (seed, planned)
