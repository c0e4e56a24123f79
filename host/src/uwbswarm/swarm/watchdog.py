"""The separation watchdog's prediction: which pairs will come too close if nothing changes."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def predicted_breach(positions_enu_m: ArrayLike, velocities_enu_mps: ArrayLike, min_separation_m: float,
                     horizon_s: float = 2.0) -> list[tuple[int, int]]:
    """Pairs (i, j), i < j, rows of the arrays, that are closing and, flying on at their
    present velocities, come closer than `min_separation_m` within `horizon_s`. A pair moving
    apart (or keeping its distance) is not reported even when it is already close: stopping
    the motion would only keep it there. Rows with a non-finite position or velocity are left
    out (nothing is known about them)."""
    p = np.asarray(positions_enu_m, dtype=float)
    v = np.asarray(velocities_enu_mps, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or v.shape != p.shape:
        raise ValueError(f"positions and velocities must both be (N, 3), got {p.shape} and {v.shape}")
    if not horizon_s >= 0.0 or not min_separation_m > 0.0:
        raise ValueError(f"horizon_s must be >= 0 and min_separation_m > 0, got {horizon_s}, "
                         f"{min_separation_m}")
    known = np.all(np.isfinite(p), axis=1) & np.all(np.isfinite(v), axis=1)
    i, j = np.triu_indices(len(p), 1)
    keep = known[i] & known[j]
    i, j = i[keep], j[keep]
    a = p[j] - p[i]          # relative position
    b = v[j] - v[i]          # relative velocity
    ab = np.einsum("ij,ij->i", a, b)
    bb = np.einsum("ij,ij->i", b, b)
    closing = ab < 0.0
    # time of closest approach, within the horizon: |a + t b| is smallest at t = -a.b / b.b
    t = np.clip(np.where(closing, -ab / np.where(bb > 0, bb, 1.0), 0.0), 0.0, horizon_s)
    nearest = np.linalg.norm(a + t[:, None] * b, axis=1)
    hit = closing & (nearest < min_separation_m)
    return [(int(x), int(y)) for x, y in zip(i[hit], j[hit], strict=True)]
