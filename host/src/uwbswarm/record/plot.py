"""PNG plots of drones' logs: trajectories from above, formation error, range error per pair.

Drawn with matplotlib's Agg canvas directly (no pyplot, no display, no global backend state).
Each log is one drone's view: its own trajectories and range plots; the formation error plot
puts every drone (log) on one time axis. A plot whose topics a log lacks is not drawn; the
report says which topics were missing.

Range error: for every pair in a /ranges matrix, the measured distance minus the distance
between the two nodes' true positions (/truth, the message nearest in time), or, without truth,
between their estimated positions (/estimate/tracks). A reference more than MAX_GAP_S away in
time is not used (it would measure the motion, not the ranging).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from uwbswarm.record.jsonvalue import nan_array
from uwbswarm.record.reader import LogContents, LogMessage

PLOT_KINDS = ("trajectories", "formation", "ranges")
MAX_GAP_S = 1.0
MAX_PAIRS_IN_LEGEND = 12
DPI = 110


@dataclass
class PlotReport:
    written: list[Path] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)  # plots not drawn, and the topics they lacked
    notes: list[str] = field(default_factory=list)  # logs left out of a plot that was drawn


def write_plots(logs: Sequence[LogContents], out_dir: Path,
                kinds: Sequence[str] = PLOT_KINDS) -> PlotReport:
    """Draw the plots of `kinds` for `logs` into out_dir (which must exist). A log whose
    messages do not have the shape of their schema gets its plot refused in `missing`."""
    report = PlotReport()
    names = _unique_names(logs)
    if "trajectories" in kinds:
        for log, name in zip(logs, names, strict=True):
            if not log.has("/estimate/tracks"):
                report.missing.append(f"{log.path}: no trajectories plot: the log has no "
                                      f"/estimate/tracks")
                continue
            _draw(report, log, "trajectories", lambda log=log: trajectories_figure(log),
                  out_dir / f"trajectories-{name}.png")
    if "formation" in kinds:
        with_error = [log for log in logs if log.has("/formation/error")]
        for log in logs:
            if with_error and log not in with_error:
                report.notes.append(f"{log.path}: left out of the formation error plot: no "
                                    f"/formation/error")
        if with_error:
            _draw(report, None, "formation error", lambda: formation_figure(with_error),
                  out_dir / "formation-error.png")
        else:
            report.missing.append("no formation error plot: no log has /formation/error")
    if "ranges" in kinds:
        for log, name in zip(logs, names, strict=True):
            lacking = [t for t in ("/ranges",) if not log.has(t)]
            if not (log.has("/truth") or log.has("/estimate/tracks")):
                lacking.append("/truth or /estimate/tracks")
            if lacking:
                report.missing.append(f"{log.path}: no range error plot: the log has no "
                                      f"{' and no '.join(lacking)}")
                continue
            _draw(report, log, "range error", lambda log=log: range_error_figure(log),
                  out_dir / f"range-error-{name}.png")
    return report


def _draw(report: PlotReport, log: LogContents | None, what: str,
          make: Callable[[], Figure | None], path: Path) -> None:
    try:
        figure = make()
    except ValueError as error:  # a message without the shape its schema gives
        report.missing.append(f"{log.path if log else 'logs'}: no {what} plot: {error}")
        return
    if figure is None:
        report.missing.append(f"{log.path if log else 'logs'}: no {what} plot: no /ranges "
                              f"message has a reference position within {MAX_GAP_S:g} s")
        return
    report.written.append(_save(figure, path))


def label(log: LogContents) -> str:
    return f"drone {log.drone_id}" if log.drone_id is not None else log.path.stem


def _unique_names(logs: Sequence[LogContents]) -> list[str]:
    stems = [log.path.stem for log in logs]
    return [stem if stems.count(stem) == 1 else f"{stem}-{k}" for k, stem in enumerate(stems)]


def _save(figure: Figure, path: Path) -> Path:
    FigureCanvasAgg(figure)
    figure.savefig(path, dpi=DPI)
    return path


def _colors(node_ids: Sequence[int]) -> dict[int, tuple[float, ...]]:
    from matplotlib import colormaps

    cmap = colormaps["tab20" if len(node_ids) > 10 else "tab10"]
    return {node: tuple(cmap(k % cmap.N)) for k, node in enumerate(sorted(node_ids))}


# --- series from messages ---------------------------------------------------------------------


def _positions_series(messages: Sequence[LogMessage], topic: str
                      ) -> tuple[NDArray[np.float64], dict[int, NDArray[np.float64]]]:
    """Log times and, per node id, (T, 3) positions (NaN where a message lacks the node)."""
    times = np.array([m.log_time_s for m in messages])
    tracks: dict[int, NDArray[np.float64]] = {}
    for k, message in enumerate(messages):
        ids, positions = _snapshot(message, topic, k)
        for node, position in zip(ids, positions, strict=True):
            tracks.setdefault(node, np.full((len(messages), 3), np.nan))[k] = position
    return times, tracks


def _snapshot(message: LogMessage, topic: str, k: int) -> tuple[list[int], NDArray[np.float64]]:
    data = message.data
    where = f"{topic} message {k}"
    if not isinstance(data, dict) or "node_ids" not in data or "positions_enu_m" not in data:
        raise ValueError(f"{where}: lacks node_ids or positions_enu_m")
    ids = [int(i) for i in data["node_ids"]]
    positions = nan_array(data["positions_enu_m"], f"{where}.positions_enu_m", 2, row_width=3)
    if positions.shape != (len(ids), 3):
        raise ValueError(f"{where}.positions_enu_m: shape {positions.shape}, expected "
                         f"({len(ids)}, 3)")
    return ids, positions


# --- the figures ------------------------------------------------------------------------------


def trajectories_figure(log: LogContents) -> Figure:
    """East-north view of every node's tracked path, true paths dashed, plan targets as x."""
    figure = Figure(figsize=(8.0, 8.0))
    ax = figure.add_subplot()
    _, tracks = _positions_series(log.topic("/estimate/tracks"), "/estimate/tracks")
    truth = (_positions_series(log.topic("/truth"), "/truth")[1] if log.has("/truth") else {})
    targets: dict[int, list[NDArray[np.float64]]] = {}
    for k, message in enumerate(log.topic("/plan")):
        data = message.data
        if isinstance(data, dict) and "targets_enu_m" in data and "node_ids" in data:
            ids = [int(i) for i in data["node_ids"]]
            points = nan_array(data["targets_enu_m"], f"/plan message {k}.targets_enu_m", 2,
                               row_width=3)
            for node, point in zip(ids, points, strict=False):
                targets.setdefault(node, []).append(point)
    colors = _colors(sorted({*tracks, *truth, *targets}))
    for node, path in sorted(tracks.items()):
        ax.plot(path[:, 0], path[:, 1], color=colors[node], linewidth=1.5, label=f"node {node}")
        finite = np.flatnonzero(np.isfinite(path[:, 0]))
        if finite.size:
            ax.plot(path[finite[-1], 0], path[finite[-1], 1], "o", color=colors[node], markersize=5)
    for n, (node, path) in enumerate(sorted(truth.items())):
        ax.plot(path[:, 0], path[:, 1], "--", color=colors[node], linewidth=0.8,
                label="truth (dashed)" if n == 0 else None)
    for n, (node, points) in enumerate(sorted(targets.items())):
        xy = np.array(points)
        ax.plot(xy[:, 0], xy[:, 1], "x", color=colors[node], markersize=10, markeredgewidth=2,
                label="plan targets" if n == 0 else None)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"Trajectories seen by {label(log)} (from above; dot: last estimate)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    figure.tight_layout()
    return figure


def formation_figure(logs: Sequence[LogContents]) -> Figure:
    """Each drone's distance from its place in the formation over time."""
    figure = Figure(figsize=(10.0, 4.5))
    ax = figure.add_subplot()
    for log in logs:
        messages = log.topic("/formation/error")
        times = np.array([m.log_time_s for m in messages])
        errors = np.array([_float(m.data.get("error_m") if isinstance(m.data, dict) else None)
                           for m in messages])
        ax.plot(times, errors, linewidth=1.2, label=label(log))
    ax.set_xlabel("time (s, daemon clock)")
    ax.set_ylabel("formation error (m)")
    ax.set_title("Distance of each drone from its place in the formation")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    figure.tight_layout()
    return figure


def _float(value: object) -> float:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else np.nan


@dataclass
class RangeErrors:
    reference: str  # "truth" or "estimate"
    pairs: dict[tuple[int, int], tuple[list[float], list[float]]]  # (a, b) -> (times, errors)


def range_errors(log: LogContents) -> RangeErrors:
    """Measured minus reference distance for every pair of every /ranges message."""
    reference_topic = "/truth" if log.has("/truth") else "/estimate/tracks"
    reference = log.topic(reference_topic)
    ref_times = np.array([m.log_time_s for m in reference])
    snapshots = [_snapshot(m, reference_topic, k) for k, m in enumerate(reference)]
    pairs: dict[tuple[int, int], tuple[list[float], list[float]]] = {}
    for k, message in enumerate(log.topic("/ranges")):
        data = message.data
        where = f"/ranges message {k}"
        if not isinstance(data, dict) or "node_ids" not in data or "distance_m" not in data:
            raise ValueError(f"{where}: lacks node_ids or distance_m")
        ids = [int(i) for i in data["node_ids"]]
        measured = nan_array(data["distance_m"], f"{where}.distance_m", 2)
        if measured.shape != (len(ids), len(ids)):
            raise ValueError(f"{where}.distance_m: shape {measured.shape}, expected "
                             f"({len(ids)}, {len(ids)})")
        # the upper triangle, or the lower where the upper has no range
        measured = np.where(np.isnan(measured), measured.T, measured)
        t = message.log_time_s
        nearest = _nearest(ref_times, t)
        if nearest is None or abs(ref_times[nearest] - t) > MAX_GAP_S:
            continue
        ref_ids, ref_positions = snapshots[nearest]
        index = {node: j for j, node in enumerate(ref_ids)}
        for a in range(len(ids)):
            for b in range(a + 1, len(ids)):
                if not np.isfinite(measured[a, b]) or ids[a] not in index or ids[b] not in index:
                    continue
                true = float(np.linalg.norm(ref_positions[index[ids[a]]] - ref_positions[index[ids[b]]]))
                if not np.isfinite(true):
                    continue
                key = (min(ids[a], ids[b]), max(ids[a], ids[b]))
                times, errors = pairs.setdefault(key, ([], []))
                times.append(t)
                errors.append(float(measured[a, b]) - true)
    return RangeErrors("truth" if reference_topic == "/truth" else "estimate", pairs)


def _nearest(times: NDArray[np.float64], t: float) -> int | None:
    if times.size == 0:
        return None
    k = int(np.searchsorted(times, t))
    candidates = [j for j in (k - 1, k) if 0 <= j < times.size]
    return min(candidates, key=lambda j: abs(times[j] - t))


def range_error_figure(log: LogContents) -> Figure | None:
    """Range error over time per pair (top) and each pair's mean ± sd (bottom); None when no
    range had a reference."""
    errors = range_errors(log)
    if not errors.pairs:
        return None
    figure = Figure(figsize=(10.0, 8.0))
    top: Axes = figure.add_subplot(2, 1, 1)
    bottom: Axes = figure.add_subplot(2, 1, 2)
    pairs = sorted(errors.pairs)
    for a, b in pairs:
        times, values = errors.pairs[(a, b)]
        top.plot(times, values, linewidth=0.8, label=f"{a}-{b}")
    what = ("measured minus true distance" if errors.reference == "truth"
            else "measured minus distance of the estimated positions")
    top.set_title(f"Range error per pair, {label(log)}: {what}")
    top.set_xlabel("time (s, daemon clock)")
    top.set_ylabel("range error (m)")
    top.axhline(0.0, color="black", linewidth=0.6)
    top.grid(True, alpha=0.3)
    if len(pairs) <= MAX_PAIRS_IN_LEGEND:
        top.legend(loc="best", fontsize="small", ncols=min(len(pairs), 6))
    means = [float(np.mean(errors.pairs[p][1])) for p in pairs]
    sds = [float(np.std(errors.pairs[p][1])) for p in pairs]
    x = np.arange(len(pairs))
    bottom.errorbar(x, means, yerr=sds, fmt="o", markersize=3, capsize=2)
    bottom.axhline(0.0, color="black", linewidth=0.6)
    bottom.set_xticks(x, [f"{a}-{b}" for a, b in pairs], rotation=90 if len(pairs) > 20 else 0,
                      fontsize="small" if len(pairs) <= 40 else "xx-small")
    bottom.set_xlabel("pair (node ids)")
    bottom.set_ylabel("mean ± sd (m)")
    bottom.grid(True, alpha=0.3)
    figure.tight_layout()
    return figure
