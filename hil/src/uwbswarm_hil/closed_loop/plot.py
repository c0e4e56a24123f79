"""One picture of a closed-loop run: the drones' true paths from above, the formation error and
the smallest separation over time against the scenario's minimum."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .metrics import Samples, pair_distances


def plot_run(samples: Samples, summary: Mapping[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(13, 6.5))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.1, 1.0))
    top = fig.add_subplot(grid[:, 0])
    err_ax = fig.add_subplot(grid[0, 1])
    sep_ax = fig.add_subplot(grid[1, 1], sharex=err_ax)
    t = samples.t_s
    colours = plt.get_cmap("tab10")

    for col, node in enumerate(samples.node_ids):
        c = colours(col % 10)
        xy = samples.truth_enu_m[:, col, :2]
        if xy.size == 0:
            continue
        top.plot(xy[:, 0], xy[:, 1], color=c, lw=1.2, label=f"drone {node}")
        top.plot(xy[0, 0], xy[0, 1], "o", color=c, ms=5)
        top.plot(xy[-1, 0], xy[-1, 1], "s", color=c, ms=5)
        targets = samples.target_enu_m[:, col, :2]
        seen = targets[np.isfinite(targets).all(axis=1)]
        if seen.size:
            unique = np.unique(np.round(seen, 2), axis=0)
            top.plot(unique[:, 0], unique[:, 1], "x", color=c, ms=7, mew=1.5)
        failed = np.flatnonzero(samples.failed[:, col])
        if failed.size:
            k = failed[0]
            top.plot(xy[k, 0], xy[k, 1], "*", color="red", ms=12)
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("east, m")
    top.set_ylabel("north, m")
    top.set_title("true paths from above (o start, s end, x plan targets, * failure)")
    top.grid(alpha=0.3)
    top.legend(fontsize=8, loc="best")

    live = samples.live
    if t.size:
        tracking = np.linalg.norm(samples.truth_enu_m - samples.reference_enu_m, axis=-1)
        tracking = np.where(live, tracking, np.nan)
        for col, node in enumerate(samples.node_ids):
            if np.isfinite(tracking[:, col]).any():
                err_ax.plot(t, tracking[:, col], color=colours(col % 10), lw=1, label=f"drone {node}")
    formed = summary.get("formed_at_s")
    if formed is not None:
        err_ax.axvline(formed, color="green", ls="--", lw=1, label="formed")
    err_ax.set_ylabel("formation error, m")
    err_ax.set_title("true position minus where the plan wants it (flying drones)")
    err_ax.grid(alpha=0.3)
    if err_ax.lines:
        err_ax.legend(fontsize=7, ncol=2)

    pairs, distance, counted = pair_distances(samples)
    if pairs and distance.size:
        smallest = np.where(counted, distance, np.inf).min(axis=0)
        smallest = np.where(np.isfinite(smallest), smallest, np.nan)
        times = t[:-1] if t.size > 1 else t
        sep_ax.plot(times, smallest, color="black", lw=1.2, label="smallest pair distance")
    required = summary.get("required_separation_m")
    if required is not None:
        sep_ax.axhline(required, color="red", ls="--", lw=1, label=f"minimum separation {required:g} m")
    for event in summary.get("collision_events", []):
        sep_ax.axvspan(event["start_s"], max(event["end_s"], event["start_s"] + 0.1), color="red", alpha=0.3)
    sep_ax.set_xlabel("time, s")
    sep_ax.set_ylabel("separation, m")
    sep_ax.set_title(f"smallest separation (collisions: {summary.get('collisions', 0)})")
    sep_ax.grid(alpha=0.3)
    sep_ax.legend(fontsize=7)
    fig.suptitle(f"{summary.get('scenario', '')} (seed {summary.get('seed', '')})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
