"""The plan figures, one function each: data in, a matplotlib ``Figure`` out (no file I/O)."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import MaxNLocator
from numpy.typing import NDArray

from ...geometry import Box, Cylinder, Sphere, signed_distance
from ...scenario import Scenario
from ..conflicts import ConflictSet
from ..drawing.axes import aspect_height, draw_obstacles, frame_axes, gid, new_figure, side_legend
from ..drawing.style import DOUBLE, LIMIT, OBSTACLE, SIGHT, SINGLE, Labels, color
from ..paths import PathSet
from ..schedule import ScheduleResult, flown_path
from ..sensitivity import SensitivityResult
from ..trajectory import TrajectorySet

FloatArray = NDArray[np.float64]



def top_view(
    scenario: Scenario, paths: PathSet, conflicts: ConflictSet, traj: TrajectorySet, labels: Labels
) -> Figure:
    """Obstacles with clearance zones; grid path, shortened path and trajectory of each drone;
    starts, goals and conflict points."""
    fig = new_figure(DOUBLE, aspect_height(scenario, DOUBLE * 0.78))
    ax = fig.add_subplot()
    draw_obstacles(ax, scenario, labels)
    for k, drone in enumerate(scenario.drones):
        col = color(k)
        grid = paths.grid_paths[k]
        ax.plot(
            grid[:, 0],
            grid[:, 1],
            color=col,
            lw=0.6,
            ls=":",
            alpha=0.8,
            zorder=3,
            label=labels("grid path") if k == 0 else None,
        )
        way = paths.waypoints[k]
        ax.plot(
            way[:, 0],
            way[:, 1],
            color=col,
            lw=0.8,
            ls="--",
            marker="o",
            ms=2,
            alpha=0.8,
            zorder=3,
            label=labels("shortened path") if k == 0 else None,
        )
        _, p, _, _ = traj.samples(k)
        ax.plot(p[:, 0], p[:, 1], color=col, lw=1.6, zorder=4, gid=gid(drone.id), label=drone.id)
        ax.plot(*drone.start[:2], marker="o", ms=5, color=col, mec="black", mew=0.5, zorder=5)
        ax.plot(*drone.goal[:2], marker="*", ms=8, color=col, mec="black", mew=0.5, zorder=5)
    ax.plot([], [], marker="o", ls="none", color="white", mec="black", label=labels("start"))
    ax.plot([], [], marker="*", ls="none", color="white", mec="black", ms=8, label=labels("goal"))
    near = np.array([r == "separation" for r in conflicts.reason], dtype=bool)
    if near.any():
        loc = conflicts.location[near]
        ax.scatter(
            loc[:, 0], loc[:, 1], marker="x", s=18, color="black", lw=0.8, zorder=6, label=labels("conflict")
        )
    seen = [traj.samples(k)[1] for k in range(len(scenario.drones))]
    for o in scenario.obstacles:
        o_lo, o_hi = o.aabb()
        corners = [np.nan_to_num(o_lo, posinf=0, neginf=0), np.nan_to_num(o_hi, posinf=0, neginf=0)]
        seen.append(np.array(corners))
    frame_axes(ax, scenario, labels, np.concatenate(seen))
    ax.set_title(labels("Top view"))
    side_legend(ax)
    return fig


def _box_faces(lo: FloatArray, hi: FloatArray) -> list:
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array(
        [
            [x0, y0, z0],
            [x1, y0, z0],
            [x1, y1, z0],
            [x0, y1, z0],
            [x0, y0, z1],
            [x1, y0, z1],
            [x1, y1, z1],
            [x0, y1, z1],
        ]
    )
    idx = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
    return [v[f] for f in idx]


def view_3d(scenario: Scenario, traj: TrajectorySet, labels: Labels) -> Figure:
    """Obstacles as solids, the trajectories, starts and goals in 3D."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = Figure(figsize=(DOUBLE, 0.7 * DOUBLE))
    ax = fig.add_subplot(projection="3d")
    lo_w, hi_w = scenario.bounds_min, scenario.bounds_max
    for obs in scenario.obstacles:
        lo, hi = obs.aabb()
        lo = np.maximum(lo, lo_w)
        hi = np.minimum(hi, hi_w)
        if isinstance(obs, Box):
            ax.add_collection3d(
                Poly3DCollection(
                    _box_faces(lo, hi), facecolor=OBSTACLE, edgecolor="#555555", linewidth=0.2, alpha=0.35
                )
            )
        elif isinstance(obs, Cylinder):
            th = np.linspace(0, 2 * math.pi, 40)
            z = np.array([lo[2], hi[2]])
            T, Z = np.meshgrid(th, z)
            ax.plot_surface(
                obs.center[0] + obs.radius * np.cos(T),
                obs.center[1] + obs.radius * np.sin(T),
                Z,
                color=OBSTACLE,
                alpha=0.35,
                linewidth=0,
            )
        elif isinstance(obs, Sphere):
            u, v = np.meshgrid(np.linspace(0, 2 * math.pi, 30), np.linspace(0, math.pi, 15))
            c, r = obs.center, obs.radius
            ax.plot_surface(
                c[0] + r * np.cos(u) * np.sin(v),
                c[1] + r * np.sin(u) * np.sin(v),
                c[2] + r * np.cos(v),
                color=OBSTACLE,
                alpha=0.35,
                linewidth=0,
            )
    for k, drone in enumerate(scenario.drones):
        _, p, _, _ = traj.samples(k)
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=color(k), lw=1.5, gid=gid(drone.id), label=drone.id)
        ax.scatter(*drone.start, marker="o", s=14, color=color(k), edgecolors="black", linewidths=0.4)
        ax.scatter(*drone.goal, marker="*", s=30, color=color(k), edgecolors="black", linewidths=0.4)
    ax.set_xlim(lo_w[0], hi_w[0])
    ax.set_ylim(lo_w[1], hi_w[1])
    ax.set_zlim(lo_w[2], hi_w[2])
    span = hi_w - lo_w
    ax.set_box_aspect((span[0], span[1], max(span[2], 0.15 * max(span[0], span[1]))))
    ax.set_xlabel(labels("x [m]"))
    ax.set_ylabel(labels("y [m]"))
    ax.set_zlabel(labels("z [m]"))
    ax.zaxis.set_major_locator(MaxNLocator(3))
    ax.set_title(labels("3D view"))
    ax.view_init(elev=28, azim=-60)
    ax.legend(loc="upper left", frameon=False, ncols=2)
    return fig


def _progress(sched: ScheduleResult, k: int, t: FloatArray) -> FloatArray:
    """Arc length of drone k at times t under the timetable (held before and after)."""
    tt = sched.timetable
    return np.interp(t, tt.t[k], tt.s[k])


def worst_pairs(conflicts: ConflictSet, count: int) -> list[tuple[int, int]]:
    """Up to ``count`` conflicting pairs, closest paths first."""
    best: dict[tuple[int, int], float] = {}
    for (i, j), dist in zip(conflicts.pairs, conflicts.min_distance):
        key = (int(i), int(j))
        best[key] = min(best.get(key, math.inf), float(dist))
    return sorted(best, key=lambda p: (best[p], p))[:count]


def coordination(
    scenario: Scenario, conflicts: ConflictSet, sched: ScheduleResult, pair: tuple[int, int], labels: Labels
) -> Figure:
    """Coordination space of one pair: its conflict boxes and the joint progress of the schedule."""
    i, j = pair
    ids = scenario.drone_ids
    tt = sched.timetable
    fig = new_figure(SINGLE, SINGLE)
    ax = fig.add_subplot()
    shown: set[str] = set()
    for b in np.flatnonzero((conflicts.pairs[:, 0] == i) & (conflicts.pairs[:, 1] == j)):
        (a0, a1), (b0, b1) = conflicts.a[b], conflicts.b[b]
        sight = conflicts.reason[b] == "line_of_sight"
        tint = SIGHT if sight else LIMIT
        name = "line of sight open" if sight else "conflict box"
        ax.add_patch(
            Rectangle(
                (a0, b0),
                a1 - a0,
                b1 - b0,
                facecolor=tint,
                alpha=0.35,
                edgecolor=tint if not sight else "none",
                label=labels(name) if name not in shown else None,
            )
        )
        shown.add(name)
    t = np.linspace(min(tt.t[i][0], tt.t[j][0]), max(tt.t[i][-1], tt.t[j][-1]), 2000)
    ax.plot(
        _progress(sched, i, t),
        _progress(sched, j, t),
        color="black",
        lw=1.3,
        label=labels("schedule"),
        gid="schedule",
        zorder=5,
    )
    # a margin, so that a schedule running along an edge (one drone waiting at its start or
    # done at its goal) is not hidden under the frame
    li, lj = tt.s[i][-1], tt.s[j][-1]
    ax.set_xlim(-0.03 * li, 1.03 * li)
    ax.set_ylim(-0.03 * lj, 1.03 * lj)
    ax.set_xlabel(labels("arc length of {i} [m]", i=ids[i]), color=color(i))
    ax.set_ylabel(labels("arc length of {i} [m]", i=ids[j]), color=color(j))
    ax.set_title(labels("Coordination diagram {i} - {j}", i=ids[i], j=ids[j]))
    ax.legend(loc="lower right", frameon=True, framealpha=0.85)
    return fig


def space_time(scenario: Scenario, conflicts: ConflictSet, sched: ScheduleResult, labels: Labels) -> Figure:
    """Normalised progress of every drone against time; the spans inside conflict boxes shaded."""
    tt = sched.timetable
    fig = new_figure(DOUBLE, 0.45 * DOUBLE)
    ax = fig.add_subplot()
    t_all = np.linspace(float(tt.departures.min()), float(tt.arrivals.max()), 3000)
    for k, drone in enumerate(scenario.drones):
        length = tt.s[k][-1]
        # only while airborne: before departure and after arrival the drone occupies nothing
        air = (t_all >= tt.t[k][0]) & (t_all <= tt.t[k][-1])
        s = np.where(air, _progress(sched, k, t_all), np.nan)
        ax.plot(t_all, s / length, color=color(k), lw=1.3, gid=gid(drone.id), label=drone.id)
        for b in range(len(conflicts)):
            i, j = conflicts.pairs[b]
            if k not in (i, j) or conflicts.reason[b] != "separation":
                continue  # a line-of-sight region spans whole paths: nothing to shade
            lo, hi = conflicts.a[b] if k == i else conflicts.b[b]
            inside = air & (s >= lo) & (s <= hi)
            ax.plot(
                t_all[inside], (s / length)[inside], color=color(k), lw=5, alpha=0.3, solid_capstyle="butt"
            )
    ax.plot([], [], color="gray", lw=5, alpha=0.3, label=labels("occupies a conflict box"))
    ax.set_xlabel(labels("time [s]"))
    ax.set_ylabel(labels("progress s / L"))
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(labels("Space-time diagram"))
    side_legend(ax)
    return fig


def _common_samples(traj: TrajectorySet, dt: float):
    """Times (m,) on one grid, positions (n, m, 3) and an airborne mask (n, m)."""
    t0 = min(d.breaks[0] for d in traj.drones)
    t1 = max(d.breaks[-1] for d in traj.drones)
    t = np.arange(t0, t1 + dt / 2, dt)
    pos = np.stack([d.evaluate(t, 0) for d in traj.drones])
    air = np.stack([(t > d.breaks[0]) & (t < d.breaks[-1]) for d in traj.drones])
    return t, pos, air


def distances(scenario: Scenario, traj: TrajectorySet, labels: Labels) -> Figure:
    """Least pairwise distance and least obstacle clearance against time, with the limits."""
    t, pos, air = _common_samples(traj, traj.sample_dt)
    n = len(traj.drones)
    fig = new_figure(DOUBLE, 0.5 * DOUBLE)
    axes = fig.subplots(2, 1, sharex=True)
    least = np.full(len(t), np.inf)
    for i in range(n):
        for j in range(i + 1, n):
            d = np.linalg.norm(pos[i] - pos[j], axis=1)
            both = air[i] & air[j]
            least = np.where(both, np.minimum(least, d), least)
    ax = axes[0]
    ax.plot(t, np.where(np.isfinite(least), least, np.nan), color="black", lw=1.0)
    ax.axhline(scenario.separation, color=LIMIT, ls="--", lw=1.0, label=labels("separation"))
    ax.set_ylabel(labels("least pairwise distance [m]"))
    ax.legend(loc="upper right")
    ax = axes[1]
    if scenario.obstacles:
        for k, drone in enumerate(scenario.drones):
            clr = signed_distance(scenario.obstacles, pos[k])
            ax.plot(
                t, np.where(air[k], clr, np.nan), color=color(k), lw=1.0, gid=gid(drone.id), label=drone.id
            )
        ax.axhline(
            scenario.obstacle_clearance, color=LIMIT, ls="--", lw=1.0, label=labels("required clearance")
        )
        side_legend(ax)
    ax.set_ylabel(labels("least obstacle clearance [m]"))
    ax.set_xlabel(labels("time [s]"))
    return fig


def profiles(scenario: Scenario, traj: TrajectorySet, labels: Labels) -> Figure:
    """Speed and acceleration of each drone against time, with each drone's limits."""
    fig = new_figure(DOUBLE, 0.5 * DOUBLE)
    axes = fig.subplots(2, 1, sharex=True)
    v_lims, a_lims = set(), set()
    for k, drone in enumerate(scenario.drones):
        t, _, v, a = traj.samples(k)
        axes[0].plot(t, np.linalg.norm(v, axis=1), color=color(k), lw=1.0, gid=gid(drone.id), label=drone.id)
        axes[1].plot(t, np.linalg.norm(a, axis=1), color=color(k), lw=1.0)
        v_lims.add(drone.v_max)
        a_lims.add(drone.a_max)
    for ax, lims in ((axes[0], v_lims), (axes[1], a_lims)):
        for q, lim in enumerate(sorted(lims)):
            ax.axhline(lim, color=LIMIT, ls="--", lw=0.9, label=labels("limit") if q == 0 else None)
    axes[0].set_ylabel(labels("speed [m/s]"))
    axes[1].set_ylabel(labels("acceleration [m/s²]"))
    axes[1].set_xlabel(labels("time [s]"))
    side_legend(axes[0])
    return fig


def speed_along_path(scenario: Scenario, paths, sched: ScheduleResult, traj: TrajectorySet, labels: Labels):
    """Speed along its flight path of the drone that holds longest on the way (else the one that
    loses most against its own time-optimal flight): as flown, its time-optimal profile alone at
    its own limits, the corner speeds ``min(v_max, sqrt(a_max R))`` that bound it, ``v_max`` and
    the plan's limit. None without a multirotor plan."""
    from ...motion.topp import profile

    if not sched.plans or all(p is None for p in sched.plans):
        return None
    delay = [
        -np.inf if p is None else float(tr.breaks[-1] - sched.earliest[k] - sched.own_times[k])
        for k, (p, tr) in enumerate(zip(sched.plans, traj.drones))
    ]
    held = [0.0 if p is None else sum(h.loss for h in p.holds) for p in sched.plans]
    k = int(np.argmax(held)) if max(held) > 0 else int(np.argmax(delay))
    d, plan = scenario.drones[k], sched.plans[k]
    path = flown_path(paths, k, int(sched.routes[k]) if sched.routes is not None else 0, plan)
    fig = new_figure(DOUBLE, 0.38 * DOUBLE)
    ax = fig.subplots(1, 1)
    t, p, v, _ = traj.samples(k)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    ax.plot(s, np.linalg.norm(v, axis=1), color=color(k), lw=1.2, label=labels("flown"))
    grid = np.linspace(0.0, path.length, 2000)
    alone = profile(path.track(d.v_max, d.a_max), [(x, 0.0) for x in path.stops])
    ax.plot(grid, np.sqrt(alone.x(grid)), color="0.35", lw=0.9, ls=":", label=labels("time-optimal alone"))
    starts, kappa = path.starts, path.curvature
    caps = np.minimum(d.v_max, np.sqrt(d.a_max / np.maximum(kappa, 1e-12)))
    if np.any(kappa > 0):
        cap_s = np.repeat(starts, 2)[1:-1]
        ax.plot(cap_s, np.repeat(caps, 2), color=LIMIT, lw=0.8, alpha=0.6, label=labels("corner speed"))
    ax.axhline(d.v_max, color=LIMIT, ls="--", lw=0.9, label=labels("limit"))
    if plan.v_max < d.v_max - 1e-9:
        ax.axhline(plan.v_max, color=LIMIT, ls="-.", lw=0.7, label=labels("planned limit"))
    ax.set_ylim(0, d.v_max * 1.15)
    ax.set_xlim(0, path.length)
    ax.set_xlabel(labels("arc length along its path [m]"))
    ax.set_ylabel(labels("speed [m/s]"))
    ax.set_title(labels("Drone {d}: speed along its path", d=d.id))
    side_legend(ax)
    return fig


def strategies(sched: ScheduleResult, labels: Labels) -> Figure | None:
    """Makespan and total flight time of the strategies, separation violations written on the bars."""
    rows = list(sched.comparison)
    if not rows:
        return None
    fig = new_figure(DOUBLE, 0.35 * DOUBLE)
    axes = fig.subplots(1, 2)
    names = [labels(r.strategy) for r in rows]
    cols = [color(k) for k in range(len(rows))]
    for ax, key, ylabel in (
        (axes[0], "makespan", "makespan [s]"),
        (axes[1], "total_time", "total flight time [s]"),
    ):
        vals = [getattr(r, key) for r in rows]
        bars = ax.bar(names, vals, color=cols)
        for bar, r in zip(bars, rows):
            ax.annotate(
                f"{r.separation_violations}",
                (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                ha="center",
                va="bottom",
                fontsize=7,
                xytext=(0, 1),
                textcoords="offset points",
            )
        ax.set_ylabel(labels(ylabel))
        ax.set_xlabel(labels("strategy"))
        ax.grid(axis="x", visible=False)
    fig.suptitle(labels("Strategy comparison") + " (" + labels("separation violations") + ")", fontsize=9)
    return fig


def sensitivity(result: SensitivityResult, labels: Labels) -> Figure | None:
    """Makespan and its lower bound against each sensitivity parameter, one panel each; a
    variant without a solution is a cross on the axis."""
    params = list(result.parameters)
    if not params or result.table.empty:
        return None
    n = len(params)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig = new_figure(DOUBLE if n > 1 else SINGLE, 0.42 * DOUBLE * rows if n > 1 else 0.75 * SINGLE)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, param in zip(axes, params):
        part = result.table[result.table["parameter"] == param]
        x = np.arange(len(part))
        ok = part["makespan_s"].notna().to_numpy()
        ax.plot(x[ok], part["makespan_s"].to_numpy()[ok], "o-", color=color(0), label=labels("makespan"))
        ax.plot(x[ok], part["bound_s"].to_numpy()[ok], "s--", color=color(1), ms=3,
                label=labels("lower bound"))
        if (~ok).any():
            ymin = np.nanmin(part["bound_s"].to_numpy()) if ok.any() else 0.0
            ax.plot(x[~ok], np.full((~ok).sum(), ymin), "x", color=LIMIT, label=labels("no solution"))
        ax.set_xticks(x, [str(v) for v in part["value"]])
        ax.set_xlabel(param)
        ax.set_ylabel(labels("makespan [s]"))
        ax.legend(fontsize=6)
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.suptitle(labels("Sensitivity of the schedule"), fontsize=9)
    return fig
