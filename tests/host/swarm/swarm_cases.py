"""Shared pieces of the swarm tests: scattered airborne drones, commands, sampled separation."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from uwbswarm.daemon.commands import Command, decode_command, encode_body
from uwbswarm.swarm import PlanMessage
from uwbswarm_protocol import CommandKind


def scattered(rng: np.random.Generator, ids: list[int], *, apart_m: float = 10.0, box_m: float = 40.0,
              height_m: tuple[float, float] = (26.0, 34.0)) -> dict[int, NDArray[np.float64]]:
    """Positions for `ids`, every pair at least apart_m apart (rejection sampling)."""
    placed: dict[int, NDArray[np.float64]] = {}
    while len(placed) < len(ids):
        p = np.array([*rng.uniform(0.0, box_m, 2), rng.uniform(*height_m)])
        if all(np.linalg.norm(p - q) >= apart_m for q in placed.values()):
            placed[ids[len(placed)]] = p
    return placed


def command(kind: CommandKind, seq: int = 1, **fields: object) -> Command:
    """A command as a daemon receives it: through its body."""
    return decode_command(kind, seq, 0, encode_body(kind, **fields))


def form(shape: str = "polygon", spacing_m: float = 15.0, altitude_m: float = 30.0,
         centre: tuple[float, float] = (50.0, 50.0), heading_deg: float = 0.0, seq: int = 1) -> Command:
    return command(CommandKind.FORM, seq, shape=shape, spacing_m=spacing_m, altitude_m=altitude_m,
                   centre_enu_m=centre, heading_deg=heading_deg)


def flown(plan: PlanMessage, starts: dict[int, NDArray[np.float64]], samples: int = 401,
          ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(times, positions (T, n, 3) in plan.node_ids order) of every node flying its line."""
    start_s = plan.start_swarm_s
    times = np.linspace(start_s - 0.5, start_s + plan.duration_s + 0.5, samples)
    positions = np.array([[plan.state_at(node, t, starts[node])[0] for node in plan.node_ids] for t in times])
    return times, positions


def smallest_gap_m(positions: NDArray[np.float64]) -> float:
    n = positions.shape[1]
    i, j = np.triu_indices(n, 1)
    return float(np.linalg.norm(positions[:, i] - positions[:, j], axis=2).min()) if len(i) else np.inf
