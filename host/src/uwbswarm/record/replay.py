"""Localization from a log, again: rerun localize() on every /localization/input and compare.

The daemon records the arguments of each localize() call on /localization/input and what it
returned on /localization/output (build both with the functions below). Replaying a log
checks that the solver in hand gives what it gave in flight (same code, same inputs: the same
positions to rounding), or measures how far a changed solver moves the answers.

Pairing: an output belongs to the last input before it (file order: the daemon writes the
input, calls localize, writes the output); with a "cycle" number on both, by that number.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from uwbswarm.localization import MotionCue, Solution, localize
from uwbswarm.record.jsonvalue import nan_array, to_json_value
from uwbswarm.record.reader import LogContents, LogMessage

INPUT_TOPIC = "/localization/input"
OUTPUT_TOPIC = "/localization/output"
DEFAULT_TOLERANCE_M = 1e-6

INPUT_KEYS = ("node_ids", "distance_m", "sigma_m", "altitudes_m", "altitude_sigma_m", "anchors",
              "dim", "gps_enu_m", "gps_sigma_m", "motion", "base", "robust", "outlier_sigmas",
              "cycle", "t_s")


class ReplayError(ValueError):
    """A /localization/input message that cannot be turned back into a localize() call."""


# --- what the daemon records ------------------------------------------------------------------


def localize_input_message(node_ids: Sequence[int], distances: ArrayLike, *, dim: int = 3,
                           sigma: ArrayLike | None = None, altitudes: ArrayLike | None = None,
                           altitude_sigma_m: ArrayLike = 0.5,
                           anchors: Mapping[int, Sequence[float]] | None = None,
                           gps: ArrayLike | None = None, gps_sigma_m: ArrayLike = 5.0,
                           motion: MotionCue | None = None, base: str = "area",
                           robust: bool = True, outlier_sigmas: float = 3.0,
                           cycle: int | None = None) -> dict[str, Any]:
    """The /localization/input message of `localize(distances, dim=..., sigma=..., ...)`.

    Takes localize()'s own arguments, so the daemon records exactly the call it makes. Arrays
    are JSON lists with null for NaN (JSON keeps every float digit, so a replay is exact).
    """
    n = len(node_ids)
    message: dict[str, Any] = {
        "node_ids": [int(k) for k in node_ids],
        "distance_m": np.asarray(distances, dtype=float),
        "sigma_m": None if sigma is None else np.asarray(sigma, dtype=float),
        "altitudes_m": (np.full(n, np.nan) if altitudes is None
                        else np.asarray(altitudes, dtype=float)),
        "altitude_sigma_m": np.asarray(altitude_sigma_m, dtype=float),
        "anchors": {str(int(k)): np.asarray(v, dtype=float) for k, v in (anchors or {}).items()},
        "dim": int(dim),
        "base": base, "robust": bool(robust), "outlier_sigmas": float(outlier_sigmas),
    }
    if gps is not None:
        message["gps_enu_m"] = np.asarray(gps, dtype=float)
        message["gps_sigma_m"] = np.asarray(gps_sigma_m, dtype=float)
    if motion is not None:
        message["motion"] = {
            "distances_m": np.asarray(motion.distances_m, dtype=float),
            "commanded_m": np.asarray(motion.commanded_m, dtype=float),
            "sigma_m": None if motion.sigma is None else np.asarray(motion.sigma, dtype=float),
            "altitudes_m": (None if motion.altitudes_m is None
                            else np.asarray(motion.altitudes_m, dtype=float))}
    if cycle is not None:
        message["cycle"] = int(cycle)
    return to_json_value(message)


def frame_text(solution: Solution) -> str:
    if solution.frame.absolute:
        return "enu"
    return "relative: " + ", ".join(solution.frame.unresolved) + " free"


def localize_output_message(node_ids: Sequence[int], solution: Solution | None, *,
                            error: str | None = None, cycle: int | None = None) -> dict[str, Any]:
    """The /localization/output message of a localize() result, or of its refusal (`error`,
    the ValueError's text, with solution None)."""
    ids = [int(k) for k in node_ids]
    message: dict[str, Any]
    if solution is None:
        message = {"node_ids": ids, "positions_enu_m": [None] * len(ids), "frame": "none",
                   "error": error or "no solution"}
    else:
        enu = solution.enu_m()
        sigma = np.sqrt(np.clip(np.trace(solution.covariances_m2, axis1=1, axis2=2), 0.0, None))
        message = {"node_ids": ids,
                   "positions_enu_m": [row if solution.placed[k] else None
                                       for k, row in enumerate(enu)],
                   "frame": frame_text(solution),
                   "sigma_m": np.where(solution.placed, sigma, np.nan),
                   "residual_rms_m": solution.residual_rms_m,
                   "unplaced": [ids[k] for k in solution.unplaced],
                   "rejected_pairs": [[ids[a], ids[b]] for a, b in solution.rejected_pairs],
                   "error": None}
    if cycle is not None:
        message["cycle"] = int(cycle)
    return to_json_value(message)


# --- reading a recorded call back -------------------------------------------------------------


def localize_call(message: Mapping[str, Any], where: str) -> tuple[list[int], np.ndarray, dict[str, Any]]:
    """(node_ids, distances, keyword arguments of localize) from a /localization/input message.

    Raises ReplayError naming `where` and the key when the message is not a valid call.
    """
    if not isinstance(message, Mapping):
        raise ReplayError(f"{where}: not a JSON object")
    unknown = [key for key in message if key not in INPUT_KEYS]
    if unknown:
        raise ReplayError(f"{where}: unknown key {unknown[0]!r} (expected some of {', '.join(INPUT_KEYS)})")
    for key in ("node_ids", "distance_m", "dim"):
        if key not in message:
            raise ReplayError(f"{where}: missing required key {key!r}")
    try:
        return _call(message, where)
    except ReplayError:
        raise
    except ValueError as error:
        raise ReplayError(str(error)) from None


def _call(message: Mapping[str, Any], where: str) -> tuple[list[int], np.ndarray, dict[str, Any]]:
    ids = message["node_ids"]
    if not isinstance(ids, list) or not all(isinstance(k, int) and not isinstance(k, bool) for k in ids):
        raise ReplayError(f"{where}.node_ids: expected a list of integers")
    n = len(ids)
    distances = nan_array(message["distance_m"], f"{where}.distance_m", 2)
    if distances.shape != (n, n):
        raise ReplayError(f"{where}.distance_m: shape {distances.shape}, expected ({n}, {n}) "
                          f"for {n} node_ids")
    dim = message["dim"]
    if dim not in (2, 3) or isinstance(dim, bool):
        raise ReplayError(f"{where}.dim: expected 2 or 3, got {dim!r}")
    kwargs: dict[str, Any] = {"dim": dim}
    if message.get("sigma_m") is not None:
        kwargs["sigma"] = _matrix_or_number(message["sigma_m"], f"{where}.sigma_m", n)
    if message.get("altitudes_m") is not None:
        kwargs["altitudes"] = nan_array(message["altitudes_m"], f"{where}.altitudes_m", 1)
    if message.get("altitude_sigma_m") is not None:
        kwargs["altitude_sigma_m"] = _vector_or_number(message["altitude_sigma_m"],
                                                       f"{where}.altitude_sigma_m")
    anchors = message.get("anchors") or {}
    if not isinstance(anchors, Mapping):
        raise ReplayError(f"{where}.anchors: expected an object of node index -> [e, n, u]")
    parsed: dict[int, np.ndarray] = {}
    for key, value in anchors.items():
        try:
            index = int(key)
        except ValueError:
            raise ReplayError(f"{where}.anchors: key {key!r} is not a node index") from None
        parsed[index] = nan_array(value, f"{where}.anchors.{key}", 1)
    kwargs["anchors"] = parsed
    if message.get("gps_enu_m") is not None:
        kwargs["gps"] = nan_array(message["gps_enu_m"], f"{where}.gps_enu_m", 2, row_width=3)
        if message.get("gps_sigma_m") is not None:
            sigma = message["gps_sigma_m"]
            kwargs["gps_sigma_m"] = (nan_array(sigma, f"{where}.gps_sigma_m", 2, row_width=3)
                                     if isinstance(sigma, list) and sigma and isinstance(sigma[0], list)
                                     else _vector_or_number(sigma, f"{where}.gps_sigma_m"))
    if message.get("motion") is not None:
        kwargs["motion"] = _motion(message["motion"], f"{where}.motion", n)
    if "base" in message:
        if message["base"] not in ("area", "perimeter"):
            raise ReplayError(f"{where}.base: expected \"area\" or \"perimeter\", got {message['base']!r}")
        kwargs["base"] = message["base"]
    if "robust" in message:
        if not isinstance(message["robust"], bool):
            raise ReplayError(f"{where}.robust: expected true or false")
        kwargs["robust"] = message["robust"]
    if "outlier_sigmas" in message:
        kwargs["outlier_sigmas"] = float(nan_array(message["outlier_sigmas"], f"{where}.outlier_sigmas", 0))
    return list(ids), distances, kwargs


def _matrix_or_number(value: Any, where: str, n: int) -> np.ndarray | float:
    if not isinstance(value, list):
        return float(nan_array(value, where, 0))
    matrix = nan_array(value, where, 2)
    if matrix.shape != (n, n):
        raise ReplayError(f"{where}: shape {matrix.shape}, expected ({n}, {n})")
    return matrix  # null came from NaN: the call gets the NaN the daemon passed


def _vector_or_number(value: Any, where: str) -> np.ndarray | float:
    if isinstance(value, list):
        return nan_array(value, where, 1)
    return float(nan_array(value, where, 0))


def _motion(value: Any, where: str, n: int) -> MotionCue:
    if not isinstance(value, Mapping):
        raise ReplayError(f"{where}: expected an object")
    for key in ("distances_m", "commanded_m"):
        if key not in value:
            raise ReplayError(f"{where}: missing {key!r}")
    sigma = value.get("sigma_m")
    altitudes = value.get("altitudes_m")
    return MotionCue(
        distances_m=nan_array(value["distances_m"], f"{where}.distances_m", 2),
        commanded_m=nan_array(value["commanded_m"], f"{where}.commanded_m", 2, row_width=3),
        sigma=None if sigma is None else _matrix_or_number(sigma, f"{where}.sigma_m", n),
        altitudes_m=None if altitudes is None else nan_array(altitudes, f"{where}.altitudes_m", 1))


# --- replaying --------------------------------------------------------------------------------


@dataclass(frozen=True)
class CycleResult:
    index: int  # of the input among the log's /localization/input messages
    t_s: float  # its log time
    max_diff_m: float  # largest distance between a node's recorded and replayed position
    rms_diff_m: float  # RMS over the nodes placed by both
    problem: str = ""  # a difference that is not a distance (placed by one only, refused, ...)


@dataclass
class ReplaySummary:
    tolerance_m: float
    cycles: list[CycleResult] = field(default_factory=list)
    inputs: int = 0
    without_output: int = 0  # inputs with no recorded output (e.g. the last one of a killed log)
    refused_both: int = 0  # inputs localize refused, in flight and now

    @property
    def compared(self) -> int:
        return len(self.cycles)

    @property
    def max_diff_m(self) -> float:
        return max((c.max_diff_m for c in self.cycles), default=0.0)

    @property
    def rms_diff_m(self) -> float:
        """RMS over every node of every compared cycle (the cycles' RMS weighted alike)."""
        if not self.cycles:
            return 0.0
        return math.sqrt(sum(c.rms_diff_m ** 2 for c in self.cycles) / len(self.cycles))

    @property
    def worst(self) -> CycleResult | None:
        return max(self.cycles, key=lambda c: c.max_diff_m, default=None)

    @property
    def disagreements(self) -> list[CycleResult]:
        return [c for c in self.cycles if c.problem or not c.max_diff_m <= self.tolerance_m]

    @property
    def agrees(self) -> bool:
        return not self.disagreements


def replay_log(log: LogContents, tolerance_m: float = DEFAULT_TOLERANCE_M) -> ReplaySummary:
    """Rerun every recorded localize() call of `log` and compare with what was recorded.

    Raises ReplayError when the log has no /localization/input or an input is malformed.
    """
    inputs = log.topic(INPUT_TOPIC)
    if not inputs:
        raise ReplayError(f"{log.path}: no {INPUT_TOPIC} messages (topics: "
                          f"{', '.join(log.topics) or 'none'})")
    summary = ReplaySummary(tolerance_m=tolerance_m, inputs=len(inputs))
    for index, (request, output) in enumerate(_pairs(log)):
        where = f"{log.path}: {INPUT_TOPIC} message {index} (t={request.log_time_s:.3f} s)"
        ids, distances, kwargs = localize_call(request.data, where)
        try:
            solution: Solution | None = localize(distances, **kwargs)
            refusal = ""
        except ValueError as error:
            solution, refusal = None, str(error)
        if output is None:
            summary.without_output += 1
            continue
        result = _compare(index, request.log_time_s, ids, solution, refusal, output.data,
                          f"{log.path}: {OUTPUT_TOPIC} at t={output.log_time_s:.3f} s")
        if result is None:
            summary.refused_both += 1
        else:
            summary.cycles.append(result)
    return summary


def _pairs(log: LogContents) -> list[tuple[LogMessage, LogMessage | None]]:
    """Each input with its output (None when none was recorded)."""
    pairs: list[list[Any]] = []
    by_cycle: dict[int, int] = {}
    for message in log.messages:
        if message.topic == INPUT_TOPIC:
            cycle = message.data.get("cycle") if isinstance(message.data, dict) else None
            if isinstance(cycle, int):
                by_cycle[cycle] = len(pairs)
            pairs.append([message, None])
        elif message.topic == OUTPUT_TOPIC and pairs:
            cycle = message.data.get("cycle") if isinstance(message.data, dict) else None
            slot = by_cycle.get(cycle) if isinstance(cycle, int) else len(pairs) - 1
            if slot is not None and pairs[slot][1] is None:
                pairs[slot][1] = message
    return [(request, output) for request, output in pairs]


def _compare(index: int, t_s: float, ids: list[int], solution: Solution | None, refusal: str,
             recorded: Any, where: str) -> CycleResult | None:
    if not isinstance(recorded, dict) or "positions_enu_m" not in recorded:
        raise ReplayError(f"{where}: no positions_enu_m")
    recorded_ids = recorded.get("node_ids", ids)
    if recorded_ids != ids:
        raise ReplayError(f"{where}: node_ids {recorded_ids} differ from the input's {ids}")
    then = nan_array(recorded["positions_enu_m"], f"{where}.positions_enu_m", 2, row_width=3)
    was_refused = recorded.get("error") is not None and not np.isfinite(then).any()
    if solution is None:
        if was_refused:
            return None
        return CycleResult(index, t_s, math.inf, math.inf, f"localize now refuses it: {refusal}")
    if was_refused:
        return CycleResult(index, t_s, math.inf, math.inf,
                           f"localize refused it in flight ({recorded['error']}), now solves it")
    now = solution.enu_m()
    if then.shape != now.shape:
        raise ReplayError(f"{where}.positions_enu_m: shape {then.shape}, expected {now.shape}")
    both = np.isfinite(then) & np.isfinite(now)
    one_only = np.isfinite(then) != np.isfinite(now)
    diff = np.linalg.norm(np.where(both, now - then, 0.0), axis=1)
    compared = both.any(axis=1)
    max_diff = float(diff.max()) if compared.any() else 0.0
    rms = float(np.sqrt(np.mean(np.square(diff[compared])))) if compared.any() else 0.0
    problem = ""
    if one_only.any():
        node = ids[int(np.flatnonzero(one_only.any(axis=1))[0])]
        problem = f"node {node} is placed in one answer and not the other"
    return CycleResult(index, t_s, max_diff, rms, problem)
