"""Figures of the ``study`` stage: the plan under each objective, each sweep, the two-parameter map."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from ...scenario import Scenario
from ..drawing.axes import draw_obstacles, new_figure, side_legend
from ..drawing.style import DOUBLE, LIMIT, Labels, color
from ..schedule import SOLVED
from ..study import StudyResult


def plans(scenario: Scenario, study: StudyResult, labels: Labels) -> Figure | None:
    """One top view per study objective: every drone's verified trajectory under it."""
    if not study.plans:
        return None
    names = list(study.plans)
    cols = min(len(names), 2)
    rows = math.ceil(len(names) / cols)
    pts = np.concatenate([p for plan in study.plans.values() for p in plan])
    lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    for o in scenario.obstacles:
        o_lo, o_hi = o.aabb()
        lo, hi = np.minimum(lo, o_lo[:2]), np.maximum(hi, o_hi[:2])
    pad = 0.06 * float(np.max(hi - lo))
    lo, hi = lo - pad, hi + pad
    aspect = float((hi[1] - lo[1]) / (hi[0] - lo[0]))
    width = DOUBLE / cols
    fig = new_figure(DOUBLE, min(rows * (width * aspect + 0.7), 9.0))
    answers = {row["label"]: row for row in study.answers.to_dict("records")}
    for k, name in enumerate(names):
        ax = fig.add_subplot(rows, cols, k + 1)
        draw_obstacles(ax, scenario, labels)
        for i, drone in enumerate(scenario.drones):
            p = study.plans[name][i]
            ax.plot(p[:, 0], p[:, 1], color=color(i), lw=1.3, label=drone.id)
            ax.plot(*drone.start[:2], marker="o", ms=4, color=color(i), mec="black", mew=0.5)
            ax.plot(*drone.goal[:2], marker="*", ms=7, color=color(i), mec="black", mew=0.5)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xlabel(labels("x [m]"))
        ax.set_ylabel(labels("y [m]"))
        row = answers.get(name, {})
        objective = labels(str(row.get("objective", "")).replace("_", " "))
        holds = [
            labels("{d} holds {s:.0f} s", d=d.id, s=float(row[f"hold_{d.id}"]))
            for d in scenario.drones
            if isinstance(row.get(f"hold_{d.id}"), float) and row[f"hold_{d.id}"] > 0
        ]
        ax.set_title(f"{name}: {objective}" + (f" ({', '.join(holds)})" if holds else ""), fontsize="medium")
        if k == len(names) - 1:
            ax.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize="small", frameon=False)
    return fig


def sweep(study: StudyResult, label: str, labels: Labels) -> Figure | None:
    """First and last arrival and the giving-way drone's hold over a one-parameter sweep, one
    line per objective, with the bracketed thresholds."""
    rows = study.sweeps[study.sweeps["sweep"] == label]
    if not len(rows):
        return None
    if "v2" in rows and rows["v2"].notna().any():
        return sweep_map(study, label, labels)
    fig = new_figure(DOUBLE, 0.55 * DOUBLE)
    top, bottom = fig.subplots(2, 1, sharex=True)
    parameter = str(rows["p1"].iloc[0])
    for k, (objective, group) in enumerate(rows.groupby("objective", sort=False)):
        ok = group[group["status"].isin(SOLVED)].sort_values("v1")
        name = study.labels.get(objective, objective)
        x = ok["v1"].astype(float)
        top.plot(
            x,
            ok["first_arrival_s"],
            color=color(k),
            lw=1.2,
            ls="-",
            label=f"{name}: " + labels("first arrival"),
        )
        top.plot(
            x,
            ok["last_arrival_s"],
            color=color(k),
            lw=1.2,
            ls="--",
            label=f"{name}: " + labels("last arrival"),
        )
        bottom.plot(x, ok["hold_s"], color=color(k), lw=1.2, marker=".", ms=3, label=name)
        bad = group[~group["status"].isin(SOLVED)]
        if len(bad):
            bottom.plot(
                bad["v1"].astype(float), np.zeros(len(bad)), "x", color=LIMIT, label=labels("no solution")
            )
    marked = False
    for t in study.thresholds[study.thresholds["sweep"] == label].to_dict("records"):
        mid = 0.5 * (float(t["lo"]) + float(t["hi"]))
        for ax in (top, bottom):
            ax.axvline(
                mid,
                color="gray",
                lw=0.7,
                ls=":",
                label=labels("answer changes") if ax is top and not marked else None,
            )
        marked = True
    top.set_ylabel(labels("arrival [s]"))
    bottom.set_ylabel(labels("hold of the drone giving way [s]"))
    bottom.set_xlabel(parameter)
    top.set_title(labels("{label}: the answer as {p} varies", label=label, p=parameter))
    side_legend(top)
    side_legend(bottom)
    return fig


def sweep_map(study: StudyResult, label: str, labels: Labels) -> Figure | None:
    """Two-parameter map of one objective: which drone gives way (colour) and by how long (text)."""
    rows = study.sweeps[study.sweeps["sweep"] == label]
    objective = str(rows["objective"].iloc[0])
    rows = rows[rows["objective"] == objective]
    xs = np.unique(rows["v1"].astype(float))
    ys = np.unique(rows["v2"].astype(float))
    who = sorted(set(rows["giving_way"].dropna().astype(str)) - {""})
    code = np.full((len(ys), len(xs)), np.nan)
    hold = np.full((len(ys), len(xs)), np.nan)
    for r in rows.to_dict("records"):
        i, j = int(np.searchsorted(ys, float(r["v2"]))), int(np.searchsorted(xs, float(r["v1"])))
        if r["status"] in SOLVED:
            code[i, j] = who.index(str(r["giving_way"]))
            hold[i, j] = float(r["hold_s"])
    fig = new_figure(DOUBLE, 0.6 * DOUBLE)
    ax = fig.add_subplot()
    palette = ["#DDDDDD" if w == "none" else color(k) for k, w in enumerate(who)]
    dx = (xs[1] - xs[0]) if len(xs) > 1 else 1.0
    dy = (ys[1] - ys[0]) if len(ys) > 1 else 1.0
    extent = (xs[0] - dx / 2, xs[-1] + dx / 2, ys[0] - dy / 2, ys[-1] + dy / 2)
    ax.imshow(
        code,
        origin="lower",
        extent=extent,
        aspect="auto",
        cmap=ListedColormap(palette or ["#DDDDDD"]),
        vmin=-0.5,
        vmax=max(len(who) - 0.5, 0.5),
        alpha=0.75,
        interpolation="nearest",
    )
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            text = "x" if math.isnan(hold[i, j]) else f"{hold[i, j]:.0f}"
            ax.text(x, y, text, ha="center", va="center", fontsize=6)
    for k, w in enumerate(who):
        ax.fill_between(
            [],
            [],
            color=palette[k],
            label=labels("nobody waits") if w == "none" else labels("{d} gives way", d=w),
        )
    ax.set_xlabel(str(rows["p1"].iloc[0]))
    ax.set_ylabel(str(rows["p2"].iloc[0]))
    name = study.labels.get(objective, objective)
    ax.set_title(labels("{label} ({name}): who gives way, and the hold [s]", label=label, name=name))
    side_legend(ax)
    return fig


__all__ = ["plans", "sweep", "sweep_map"]
