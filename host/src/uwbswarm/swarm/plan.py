"""The PLAN a leader publishes, and how one node flies its part of it.

A PLAN names the formation and the node ids in target order; every node recomputes the targets
with `formation_targets`, so 32 drones fit in a body of 57 bytes. Each node flies a straight line
from where it is at the start to its target, all nodes on one shared progress beta(t) (CAPT's
synchronized parameterization, Turpin, Michael & Kumar, IJRR 2014): pair distances along the
lines are |a + beta b|, which is what the leader checks, whatever the speed profile.

The profile is a function of the plan's duration only, since that is all the body carries: a
trapezoid in speed that spends the first and last RAMP_FRACTION of the duration accelerating and
braking, so every node starts and stops at rest (no velocity jump at either end). The leader
picks the duration so that the longest leg keeps the speed and acceleration limits
(`plan_duration_s`); shorter legs are proportionally slower.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from uwbswarm_protocol import CommandKind

from uwbswarm.daemon.commands import Command, CommandError, decode_command, encode_body
from uwbswarm.swarm.targets import Formation

RAMP_FRACTION = 0.2
_PEAK_RATE = 1.0 / (1.0 - RAMP_FRACTION)  # d beta / d(t / T) while cruising: the trapezoid's area is 1
SWARM_MS_WRAP_S = 2**32 / 1000.0  # the body carries the start in ms mod 2^32


def progress(fraction: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """beta and d beta / d fraction at fractions t / T of the plan (clipped to [0, 1])."""
    s = np.clip(np.asarray(fraction, dtype=float), 0.0, 1.0)
    r, peak = RAMP_FRACTION, _PEAK_RATE
    rising, falling = s < r, s > 1.0 - r
    beta = np.where(rising, peak * s**2 / (2 * r),
                    np.where(falling, 1.0 - peak * (1.0 - s) ** 2 / (2 * r), peak * (s - r / 2)))
    rate = np.where(rising, peak * s / r, np.where(falling, peak * (1.0 - s) / r, peak))
    return beta, rate


def plan_duration_s(longest_m: float, max_speed_mps: float, max_accel_mps2: float | None) -> float:
    """The shortest duration at which the profile flies a leg of `longest_m` within the speed
    limit (peak speed L * peak / T) and the acceleration limit (L * peak / (ramp T^2))."""
    if longest_m <= 0.0:
        return 0.0
    duration_s = longest_m * _PEAK_RATE / max_speed_mps
    if max_accel_mps2 is not None:
        duration_s = max(duration_s, math.sqrt(longest_m * _PEAK_RATE / (RAMP_FRACTION * max_accel_mps2)))
    return duration_s


@dataclass(frozen=True)
class PlanMessage:
    """The PLAN body. start_swarm_s is the start as the body carries it (ms, mod 2^32 ms);
    `start_near` gives it unwrapped near a swarm time. node_ids[k] flies to target k."""

    plan_id: int
    start_swarm_s: float
    duration_s: float
    formation: Formation
    node_ids: tuple[int, ...]

    def encode(self) -> bytes:
        """The body for protocol send (kind PLAN); CommandError when a value does not fit."""
        return encode_body(CommandKind.PLAN, plan_id=self.plan_id, start_swarm_s=self.start_swarm_s,
                           duration_s=self.duration_s, node_ids=self.node_ids, **self.formation.fields())

    @classmethod
    def from_command(cls, command: Command) -> PlanMessage:
        if command.kind is not CommandKind.PLAN or command.plan_id is None or command.node_ids is None \
                or command.start_swarm_s is None or command.duration_s is None:
            raise CommandError(f"a {command.kind.name.lower()} command is not a plan")
        return cls(command.plan_id, command.start_swarm_s, command.duration_s,
                   Formation.from_command(command), command.node_ids)

    @classmethod
    def decode(cls, body: bytes) -> PlanMessage:
        return cls.from_command(decode_command(CommandKind.PLAN, 0, 0, body))

    def on_grid(self) -> PlanMessage:
        """The plan exactly as every receiver decodes it."""
        return PlanMessage.decode(self.encode())

    @cached_property
    def _targets(self) -> NDArray[np.float64]:
        targets = self.formation.targets_enu_m(len(self.node_ids))
        targets.flags.writeable = False
        return targets

    def targets_enu_m(self) -> NDArray[np.float64]:
        """(n, 3) targets in node_ids order."""
        return self._targets.copy()

    def target_of(self, node_id: int) -> NDArray[np.float64]:
        return self._targets[self._row(node_id)].copy()

    def _row(self, node_id: int) -> int:
        if node_id not in self.node_ids:
            raise ValueError(f"node {node_id} has no place in plan {self.plan_id} (nodes "
                             f"{list(self.node_ids)})")
        return self.node_ids.index(node_id)

    def start_near(self, swarm_s: float) -> float:
        """The start in swarm seconds: the value the body's ms mod 2^32 stands for nearest to
        `swarm_s` (exact for any plan within 24 days of that time)."""
        turns = round((swarm_s - self.start_swarm_s) / SWARM_MS_WRAP_S)
        return self.start_swarm_s + turns * SWARM_MS_WRAP_S

    def end_near(self, swarm_s: float) -> float:
        return self.start_near(swarm_s) + self.duration_s

    def progress_at(self, swarm_s: float) -> tuple[float, float]:
        """Shared progress beta in [0, 1] and d beta / dt (1/s) at a swarm time."""
        start_s = self.start_near(swarm_s)
        if self.duration_s <= 0.0:
            return (1.0 if swarm_s >= start_s else 0.0), 0.0
        fraction = (swarm_s - start_s) / self.duration_s
        beta, rate = progress(fraction)
        moving = 0.0 <= fraction < 1.0
        return float(beta), float(rate) / self.duration_s if moving else 0.0

    def state_at(self, node_id: int, swarm_s: float, start_position_enu_m: ArrayLike,
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Position and velocity (ENU, m and m/s) of `node_id` at a swarm time, flying the
        synchronized straight line from `start_position_enu_m` (where it is when the plan
        starts) to its target; at the start before it, at the target after the end, at rest."""
        start = np.asarray(start_position_enu_m, dtype=float).ravel()
        if start.shape != (3,) or not np.all(np.isfinite(start)):
            raise ValueError(f"start_position_enu_m must be 3 finite numbers, got {start_position_enu_m!r}")
        leg = self._targets[self._row(node_id)] - start
        beta, rate = self.progress_at(swarm_s)
        return start + beta * leg, rate * leg
