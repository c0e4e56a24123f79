"""The control loop's decisions, without I/O: where the swarm is, where this drone should go,
and whether the data is fresh enough to fly on.

- `SwarmEstimator`: one `localize` per cycle over the fresh part of the distance matrix, with
  the surveyed anchors and the drones' altitudes as priors; says plainly why it cannot place
  its own drone when it cannot.
- `Guidance`: the flight controller flies on its own estimate (GPS, or our external navigation
  plus its inertial drift), which sits some metres off the UWB frame. A target in the UWB frame
  is handed to it shifted by that offset, low-pass filtered so that UWB noise does not shake the
  setpoints: the formation is kept in the UWB frame, where the swarm measures itself.
- `Watchdog`: fresh -> fly; stale -> brake and hold on the flight controller's own estimate;
  stale past a second limit -> land (and stay landing).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uwbswarm.localization import Solution, localize

from .range_table import Snapshot

MIN_OWN_RANGES = 3


@dataclass(frozen=True)
class Estimate:
    swarm_s: float
    node_ids: tuple[int, ...]
    positions_enu_m: NDArray[np.float64]     # (N, 3), NaN rows unplaced
    sigma_m: NDArray[np.float64]             # (N,) sqrt of the covariance trace, NaN unplaced
    own_enu_m: NDArray[np.float64] | None    # None: own drone not placed
    own_sigma_m: float
    data_age_s: float                        # oldest own range used
    ok: bool
    why: str                                 # when not ok: what is missing, in plain words
    frame: str
    inputs: dict[str, Any] = field(default_factory=dict)   # localize's keyword arguments, for the log
    solution: Solution | None = None


class SwarmEstimator:
    def __init__(self, own_id: int, anchors_enu_m: Mapping[int, NDArray[np.float64]], *,
                 altitude_sigma_m: float = 0.3) -> None:
        self.own_id = own_id
        self.anchors = {int(k): np.asarray(v, dtype=float) for k, v in anchors_enu_m.items()}
        self.altitude_sigma_m = altitude_sigma_m

    def estimate(self, snap: Snapshot, altitudes_m: Mapping[int, float], *,
                 keep_inputs: bool = True) -> Estimate:
        """keep_inputs: put localize's arguments in JSON form on the estimate (for the log)."""
        ids = snap.node_ids
        n = len(ids)
        nan3 = np.full((n, 3), np.nan)

        def refuse(why: str, inputs: dict[str, Any] | None = None) -> Estimate:
            return Estimate(snap.swarm_s, ids, nan3, np.full(n, np.nan), None, float("nan"),
                            float("inf"), False, why, "none", inputs or {})

        own_ranges = snap.ranges_of(self.own_id)
        if own_ranges < MIN_OWN_RANGES:
            return refuse(f"only {own_ranges} fresh range(s) to this drone's board; at least "
                          f"{MIN_OWN_RANGES} are needed")
        anchors = {ids.index(k): v.tolist() for k, v in self.anchors.items() if k in ids}
        altitudes = np.array([altitudes_m.get(i, np.nan) for i in ids], dtype=float)
        sigma = np.where(np.isfinite(snap.sigma_m), snap.sigma_m, 0.1)
        inputs: dict[str, Any] = {} if not keep_inputs else {
            "distances": snap.distance_m, "dim": 3, "sigma": sigma, "altitudes": altitudes,
            "altitude_sigma_m": self.altitude_sigma_m, "anchors": anchors}
        try:
            solution = localize(snap.distance_m, dim=3, sigma=sigma, altitudes=altitudes,
                                altitude_sigma_m=self.altitude_sigma_m, anchors=anchors)
        except ValueError as error:
            return refuse(f"localization failed: {error}", inputs)
        positions = solution.enu_m()
        sig = np.sqrt(np.trace(solution.covariances_m2, axis1=1, axis2=2))
        sig = np.where(np.isfinite(positions[:, 0]), sig, np.nan)
        frame = "enu" if solution.frame.absolute else "relative: " + ", ".join(solution.frame.unresolved)
        k = ids.index(self.own_id)
        own = positions[k]
        own_age = float(np.nanmax(snap.age_s[k])) if own_ranges else float("inf")
        if not np.isfinite(own).all():
            return Estimate(snap.swarm_s, ids, positions, sig, None, float("nan"), own_age, False,
                            "the ranges do not fix this drone's position", frame, inputs, solution)
        if not solution.frame.absolute:
            return Estimate(snap.swarm_s, ids, positions, sig, None, float("nan"), own_age, False,
                            "the anchors heard do not fix the frame (" + ", ".join(solution.frame.unresolved)
                            + " unresolved)", frame, inputs, solution)
        return Estimate(snap.swarm_s, ids, positions, sig, own.copy(), float(sig[k]), own_age, True, "",
                        frame, inputs, solution)


class Guidance:
    """Target in the UWB frame -> target in the flight controller's frame."""

    def __init__(self, time_constant_s: float = 2.0) -> None:
        self.time_constant_s = time_constant_s
        self.offset_enu_m: NDArray[np.float64] | None = None
        self._last_s: float | None = None

    def observe(self, now_s: float, fc_enu_m: NDArray[np.float64], uwb_enu_m: NDArray[np.float64]) -> None:
        offset = np.asarray(fc_enu_m, dtype=float) - np.asarray(uwb_enu_m, dtype=float)
        if self.offset_enu_m is None or self._last_s is None:
            self.offset_enu_m = offset
        else:
            dt = max(0.0, now_s - self._last_s)
            alpha = dt / (self.time_constant_s + dt)
            self.offset_enu_m = self.offset_enu_m + alpha * (offset - self.offset_enu_m)
        self._last_s = now_s

    def to_fc(self, target_enu_m: NDArray[np.float64]) -> NDArray[np.float64]:
        offset = np.zeros(3) if self.offset_enu_m is None else self.offset_enu_m
        return np.asarray(target_enu_m, dtype=float) + offset


class Watchdog:
    """ok -> hold (data stale) -> land (stale past land_after_stale_s); hold -> ok when fresh."""

    def __init__(self, *, land_after_stale_s: float) -> None:
        self.land_after_stale_s = land_after_stale_s
        self.state = "ok"
        self.why = ""
        self.stale_since_s: float | None = None

    def update(self, now_s: float, fresh: bool, why: str) -> str | None:
        """Returns the new state when it changed."""
        if self.state == "land":
            return None
        if fresh:
            self.stale_since_s = None
            if self.state != "ok":
                self.state, self.why = "ok", ""
                return "ok"
            return None
        if self.stale_since_s is None:
            self.stale_since_s = now_s
        self.why = why
        if now_s - self.stale_since_s > self.land_after_stale_s:
            self.state = "land"
            return "land"
        if self.state != "hold":
            self.state = "hold"
            return "hold"
        return None
