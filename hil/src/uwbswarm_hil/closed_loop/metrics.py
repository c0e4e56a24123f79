"""What a closed-loop run achieved, from its samples: pure functions, no loop needed.

The runner samples every drone every 0.1 s of virtual time (`SampleLog.add`): its true position,
its daemon's own estimate, where its plan wants it now (reference) and where the plan ends
(target), whether its daemon flies it, whether it is truly on the ground, whether a failure was
injected into it, and which command its broadcast state acknowledges as the ground station hears
it. `summarize` turns those into summary.json's figures:

- collisions: a pair of drones closer than the minimum separation, on true positions, counted
  once per approach (an event starts when the pair comes inside, ends when it leaves). Between
  samples the pair is taken to move in straight lines, so a fast pass between two samples counts.
  Pairs with both drones on the ground are not counted (parked drones are not flying).
- time_to_formation_s: from the last form/move/rotate command to the first sample at which every
  live drone (flying, nothing failed) follows a plan taken up after that command and is within the
  tolerance of the plan's target; null if that never happens.
- formation_error_m: final_rms, over the live drones at the last sample before the operator's
  land command (or the end), of true position minus target; max_after_formed, from formed to then,
  of true position minus where the plan wants the drone at that instant (a re-formation after a
  loss is flown on a plan: its transit is not an error, straying from it is).
- localization_error_m: rms and max of the daemons' own estimates minus truth, live drones.
- reformations: per injected failure, when the others were formed again (the same test as
  time_to_formation_s, from the failure), or null.
- commands_acknowledged: commands sent whose seq every drone acknowledged (its broadcast
  `acked_command_seq` reached it), out of those sent; a drone whose failure was injected before it
  acknowledged is excused.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .scenario import FORMATION_KINDS, LANDING_KINDS


@dataclass(frozen=True)
class Samples:
    """Rows in time order; columns in the order of node_ids. NaN where a value is not known."""

    node_ids: tuple[int, ...]
    t_s: NDArray[np.float64]              # (T,)
    truth_enu_m: NDArray[np.float64]      # (T, N, 3)
    estimate_enu_m: NDArray[np.float64]   # (T, N, 3) the daemon's own estimate
    reference_enu_m: NDArray[np.float64]  # (T, N, 3) where its plan (or hover point) wants it now
    target_enu_m: NDArray[np.float64]     # (T, N, 3) the end of the plan it follows (NaN: no plan)
    plan_since_s: NDArray[np.float64]     # (T, N) when it took up that plan
    airborne: NDArray[np.bool_]           # (T, N) its daemon flies it
    on_ground: NDArray[np.bool_]          # (T, N) truly on the ground
    failed: NDArray[np.bool_]             # (T, N) a failure was injected into it
    acked_seq: NDArray[np.int64]          # (T, N) as the ground station hears it; -1 not heard
    phase: tuple[tuple[str, ...], ...] = ()   # (T, N) the daemons' mission phases, for progress lines

    @property
    def live(self) -> NDArray[np.bool_]:
        return self.airborne & ~self.failed


@dataclass
class SampleLog:
    """Collects rows; `samples()` stacks them."""

    node_ids: tuple[int, ...]
    rows: list[dict[str, Any]] = field(default_factory=list)

    def add(self, t_s: float, *, truth: Sequence[Sequence[float]], estimate: Sequence[Any],
            reference: Sequence[Any], target: Sequence[Any], plan_since_s: Sequence[float | None],
            airborne: Sequence[bool], on_ground: Sequence[bool], failed: Sequence[bool],
            acked_seq: Sequence[int | None], phase: Sequence[str] = ()) -> None:
        def vectors(values: Sequence[Any]) -> NDArray[np.float64]:
            return np.array([np.full(3, np.nan) if v is None else np.asarray(v, dtype=float)[:3]
                             for v in values], dtype=float).reshape(len(self.node_ids), 3)

        self.rows.append({
            "t_s": float(t_s), "truth": vectors(truth), "estimate": vectors(estimate),
            "reference": vectors(reference), "target": vectors(target),
            "plan_since_s": np.array([np.nan if v is None else float(v) for v in plan_since_s]),
            "airborne": np.array(airborne, dtype=bool), "on_ground": np.array(on_ground, dtype=bool),
            "failed": np.array(failed, dtype=bool),
            "acked_seq": np.array([-1 if v is None else int(v) for v in acked_seq], dtype=np.int64),
            "phase": tuple(phase),
        })

    def samples(self) -> Samples:
        n = len(self.node_ids)
        rows = self.rows

        def stack(key: str, shape: tuple[int, ...], dtype: Any) -> Any:
            if not rows:
                return np.zeros((0, *shape), dtype=dtype)
            return np.stack([r[key] for r in rows]).astype(dtype)

        return Samples(self.node_ids, np.array([r["t_s"] for r in rows], dtype=float),
                       stack("truth", (n, 3), float), stack("estimate", (n, 3), float),
                       stack("reference", (n, 3), float), stack("target", (n, 3), float),
                       stack("plan_since_s", (n,), float), stack("airborne", (n,), bool),
                       stack("on_ground", (n,), bool), stack("failed", (n,), bool),
                       stack("acked_seq", (n,), np.int64), tuple(r["phase"] for r in rows))


@dataclass(frozen=True)
class SentCommand:
    at_s: float
    kind: str
    seq: int | None            # None: not sent
    why_not: str = ""          # when not sent


@dataclass(frozen=True)
class Collision:
    start_s: float
    end_s: float
    nodes: tuple[int, int]
    min_distance_m: float


# ---------------------------------------------------------------------- separation


def _segment_min_distance(r0: NDArray[np.float64], r1: NDArray[np.float64]) -> NDArray[np.float64]:
    """Smallest |r| along straight lines from r0 to r1 (relative positions, (..., 3))."""
    dr = r1 - r0
    dd = np.einsum("...i,...i->...", dr, dr)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(dd > 0, -np.einsum("...i,...i->...", r0, dr) / dd, 0.0)
    s = np.clip(s, 0.0, 1.0)
    return np.linalg.norm(r0 + s[..., None] * dr, axis=-1)


def pair_distances(samples: Samples) -> tuple[list[tuple[int, int]], NDArray[np.float64],
                                              NDArray[np.bool_]]:
    """Per pair (columns i < j): the smallest distance over each interval between samples
    ((P, T-1); one interval of length 0 when there is one sample) and whether the interval counts
    (not both drones on the ground)."""
    n = len(samples.node_ids)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    t = len(samples.t_s)
    if not pairs or t == 0:
        return pairs, np.zeros((len(pairs), 0)), np.zeros((len(pairs), 0), dtype=bool)
    truth = samples.truth_enu_m
    i_idx = np.array([p[0] for p in pairs])
    j_idx = np.array([p[1] for p in pairs])
    rel = truth[:, i_idx] - truth[:, j_idx]          # (T, P, 3)
    grounded = samples.on_ground[:, i_idx] & samples.on_ground[:, j_idx]   # (T, P)
    if t == 1:
        return pairs, np.linalg.norm(rel, axis=-1).T, ~grounded.T
    distance = _segment_min_distance(rel[:-1], rel[1:]).T           # (P, T-1)
    counted = (~(grounded[:-1] & grounded[1:])).T
    return pairs, distance, counted


def collisions(samples: Samples, min_separation_m: float) -> list[Collision]:
    pairs, distance, counted = pair_distances(samples)
    t = samples.t_s
    events: list[Collision] = []
    for p, (i, j) in enumerate(pairs):
        close = counted[p] & (distance[p] < min_separation_m)
        k = 0
        while k < close.size:
            if not close[k]:
                k += 1
                continue
            start = k
            while k < close.size and close[k]:
                k += 1
            end_index = min(k, len(t) - 1)
            events.append(Collision(float(t[start]), float(t[end_index]),
                                    (samples.node_ids[i], samples.node_ids[j]),
                                    float(distance[p, start:k].min())))
    events.sort(key=lambda c: (c.start_s, c.nodes))
    return events


def min_separation(samples: Samples) -> tuple[float | None, tuple[int, int] | None, float | None]:
    """The smallest true distance between two drones not both on the ground: (m, pair, when)."""
    pairs, distance, counted = pair_distances(samples)
    masked = np.where(counted, distance, np.inf)
    if masked.size == 0 or not np.isfinite(masked).any():
        return None, None, None
    p, k = np.unravel_index(int(np.argmin(masked)), masked.shape)
    i, j = pairs[p]
    return float(masked[p, k]), (samples.node_ids[i], samples.node_ids[j]), float(samples.t_s[k])


# ---------------------------------------------------------------------- formation


def _distance_to(samples: Samples, where: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.linalg.norm(samples.truth_enu_m - where, axis=-1)    # (T, N), NaN where unknown


def formed_at(samples: Samples, after_s: float, tolerance_m: float) -> float | None:
    """First sample time at or after after_s when every live drone follows a plan taken up at or
    after after_s and is within tolerance_m of its target; None if never."""
    error = _distance_to(samples, samples.target_enu_m)
    live = samples.live
    for k, t in enumerate(samples.t_s):
        if t < after_s - 1e-9 or not live[k].any():
            continue
        cols = live[k]
        since = samples.plan_since_s[k, cols]
        if np.all(since >= after_s - 1e-9) and np.all(error[k, cols] <= tolerance_m):
            return float(t)
    return None


def _rms(values: Iterable[float]) -> float | None:
    v = np.asarray(list(values), dtype=float)
    v = v[np.isfinite(v)]
    return None if v.size == 0 else float(math.sqrt(float(np.mean(v * v))))


def formation_error(samples: Samples, formed_s: float | None, end_s: float) -> dict[str, float | None]:
    """final_rms at the last sample at or before end_s; max_after_formed between formed_s and end_s."""
    out: dict[str, float | None] = {"final_rms": None, "max_after_formed": None}
    in_time = np.flatnonzero(samples.t_s <= end_s + 1e-9)
    if in_time.size == 0:
        return out
    k = int(in_time[-1])
    final = _distance_to(samples, samples.target_enu_m)[k, samples.live[k]]
    out["final_rms"] = _rms(final)
    if formed_s is not None:
        window = (samples.t_s >= formed_s - 1e-9) & (samples.t_s <= end_s + 1e-9)
        tracking = np.where(samples.live, _distance_to(samples, samples.reference_enu_m), np.nan)[window]
        if np.isfinite(tracking).any():
            out["max_after_formed"] = float(np.nanmax(tracking))
    return out


def localization_error(samples: Samples) -> dict[str, float | None]:
    error = np.where(samples.live, _distance_to(samples, samples.estimate_enu_m), np.nan)
    finite = error[np.isfinite(error)]
    return {"rms": _rms(finite), "max": float(finite.max()) if finite.size else None,
            "samples": int(finite.size)}


# ---------------------------------------------------------------------- commands


def commands_acknowledged(samples: Samples, commands: Sequence[SentCommand],
                          failed_at_s: Mapping[int, float]) -> dict[str, Any]:
    """failed_at_s: node id -> when a failure was injected into it."""
    sent = [c for c in commands if c.seq is not None]
    missing: list[dict[str, Any]] = []
    acknowledged = 0
    for c in sent:
        assert c.seq is not None
        after = samples.t_s >= c.at_s - 1e-9
        not_yet: list[int] = []
        for col, node in enumerate(samples.node_ids):
            failed_s = failed_at_s.get(node, math.inf)
            if failed_s <= c.at_s:
                continue  # failed before the command: not expected to hear it
            window = after & (samples.t_s < failed_s)
            if not np.any(samples.acked_seq[window, col] >= c.seq):
                if failed_s < math.inf and np.any(after & (samples.t_s >= failed_s)):
                    continue  # failed before it acknowledged: excused
                not_yet.append(node)
        if not_yet:
            missing.append({"seq": c.seq, "kind": c.kind, "at_s": c.at_s, "nodes": not_yet})
        else:
            acknowledged += 1
    not_sent = [{"kind": c.kind, "at_s": c.at_s, "why": c.why_not} for c in commands if c.seq is None]
    return {"acknowledged": acknowledged, "sent": len(sent), "missing": missing, "not_sent": not_sent}


# ---------------------------------------------------------------------- summary


def _round(value: float | None, digits: int = 3) -> float | None:
    return None if value is None else round(float(value), digits)


def summarize(samples: Samples, commands: Sequence[SentCommand], failed_at_s: Mapping[int, float], *,
              min_separation_m: float, formation_tolerance_m: float) -> dict[str, Any]:
    """summary.json's closed-loop figures (rounded to the millimetre / millisecond)."""
    events = collisions(samples, min_separation_m)
    min_m, pair, when_s = min_separation(samples)
    formation_commands = [c for c in commands if c.kind in FORMATION_KINDS and c.seq is not None]
    last_formation_s = formation_commands[-1].at_s if formation_commands else None
    end_s = float(samples.t_s[-1]) if samples.t_s.size else 0.0
    if last_formation_s is not None:
        landing = [c.at_s for c in commands if c.kind in LANDING_KINDS and c.at_s > last_formation_s]
        if landing:
            end_s = min(landing)
    formed_s = (formed_at(samples, last_formation_s, formation_tolerance_m)
                if last_formation_s is not None else None)
    if formed_s is not None and formed_s > end_s:
        formed_s = None
    error = formation_error(samples, formed_s, end_s) if last_formation_s is not None else {
        "final_rms": None, "max_after_formed": None}
    loc = localization_error(samples)
    reformations = []
    for node, failed_s in sorted(failed_at_s.items(), key=lambda item: (item[1], item[0])):
        # the swarm re-forming without the lost drone: a plan taken up after the loss, flown
        landing = [c.at_s for c in commands if c.kind in LANDING_KINDS and c.at_s > failed_s]
        until_s = min(landing) if landing else float(samples.t_s[-1]) if samples.t_s.size else failed_s
        again_s = None if last_formation_s is None else formed_at(samples, failed_s, formation_tolerance_m)
        if again_s is not None and again_s > until_s:
            again_s = None
        reformations.append({"node": node, "failed_at_s": _round(failed_s), "reformed_at_s": _round(again_s),
                             "time_to_reform_s": None if again_s is None else _round(again_s - failed_s)})
    final_on_ground = samples.on_ground[-1] if samples.t_s.size else np.zeros(len(samples.node_ids), bool)
    return {
        "drones": len(samples.node_ids),
        "collisions": len(events),
        "collision_events": [{"start_s": _round(c.start_s), "end_s": _round(c.end_s), "nodes": list(c.nodes),
                              "min_distance_m": _round(c.min_distance_m)} for c in events[:50]],
        "min_separation_m": _round(min_m),
        "min_separation_pair": None if pair is None else list(pair),
        "min_separation_at_s": _round(when_s),
        "required_separation_m": min_separation_m,
        "time_to_formation_s": None if formed_s is None or last_formation_s is None
        else _round(formed_s - last_formation_s),
        "formed_at_s": _round(formed_s),
        "last_formation_command_s": last_formation_s,
        "formation_tolerance_m": formation_tolerance_m,
        "formation_error_m": {k: _round(v) for k, v in error.items()},
        "localization_error_m": {"rms": _round(loc["rms"]), "max": _round(loc["max"]),
                                 "samples": loc["samples"]},
        "reformations": reformations,
        "commands_acknowledged": commands_acknowledged(samples, commands, failed_at_s),
        "on_ground_at_end": [n for n, g in zip(samples.node_ids, final_on_ground, strict=True) if g],
    }
