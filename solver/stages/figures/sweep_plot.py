"""The plots of a ``solver sweep``: ``metrics`` (each metric against each parameter) and, for two
parameters, ``heatmap`` (the makespan over both)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..drawing.style import DOUBLE, Labels, color, paper_style


def plot_sweep(frame: pd.DataFrame, params: list[str], lang: str = "en") -> dict[str, Any]:
    """``metrics``: each metric against each parameter (one line per value of the others);
    ``heatmap``: the makespan over two parameters (only for a sweep of exactly two)."""
    labels = Labels(lang)
    figs: dict[str, Any] = {}
    metrics = [m for m in ("makespan_s", "delay_s", "total_time_s", "boxes", "min_separation_m",
                           "trajectory_makespan_s", "tracking_rmse_m") if frame[m].notna().any()]
    names = {
        "makespan_s": "makespan [s]",
        "delay_s": "delay over bound [s]",
        "total_time_s": "total flight time [s]",
        "boxes": "conflict boxes", "min_separation_m": "least separation [m]",
        "trajectory_makespan_s": "makespan of the trajectories [s]", "tracking_rmse_m": "tracking RMSE [m]",
    }
    ok = frame[frame["status"] == "ok"]
    with paper_style(labels):
        if metrics and len(ok):
            fig = Figure(figsize=(DOUBLE, 1.6 * len(metrics) + 0.4), layout="constrained")
            axes = np.atleast_2d(fig.subplots(len(metrics), len(params), squeeze=False))
            for c, p in enumerate(params):
                xs = list(dict.fromkeys(frame[p].tolist()))
                pos = {v: k for k, v in enumerate(xs)}
                others = [q for q in params if q != p]
                groups = list(ok.groupby(others, sort=False))[:6] if others else [((), ok)]
                for r, m in enumerate(metrics):
                    ax = axes[r, c]
                    for g, (gkey, part) in enumerate(groups):
                        label = ", ".join(f"{q}={v}" for q, v in zip(others, np.atleast_1d(gkey))) or None
                        ax.plot([pos[v] for v in part[p]], part[m], "o-", ms=3, color=color(g), label=label)
                    ax.set_xticks(range(len(xs)), [str(v) for v in xs])
                    ax.set_ylabel(labels(names[m]))
                    if r == len(metrics) - 1:
                        ax.set_xlabel(p)
                    if r == 0 and others:
                        ax.legend(fontsize=6)
            figs["metrics"] = fig
        if len(params) == 2 and len(ok):
            p, q = params
            xs = list(dict.fromkeys(frame[p].tolist()))
            ys = list(dict.fromkeys(frame[q].tolist()))
            grid = np.full((len(ys), len(xs)), np.nan)
            for d in ok.to_dict("records"):
                grid[ys.index(d[q]), xs.index(d[p])] = d["makespan_s"]
            fig = Figure(figsize=(0.6 * DOUBLE, 0.45 * DOUBLE), layout="constrained")
            ax = fig.subplots()
            im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
            ax.set_xticks(range(len(xs)), [str(v) for v in xs])
            ax.set_yticks(range(len(ys)), [str(v) for v in ys])
            ax.set_xlabel(p)
            ax.set_ylabel(q)
            fig.colorbar(im, ax=ax, label=labels("makespan [s]"))
            figs["heatmap"] = fig
    return figs
