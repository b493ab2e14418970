"""Figures of the ``fidelity`` stage: estimation error with the filter's band, NEES with its
bounds, tracking error over runs, MPC solve times, and the Monte Carlo spread of flown paths."""

from __future__ import annotations

import warnings

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from scipy import stats

from ...geometry import signed_distance
from ...scenario import Scenario
from ..drawing.axes import aspect_height, draw_obstacles, frame_axes, gid, new_figure, side_legend
from ..drawing.style import DOUBLE, LIMIT, SINGLE, Labels, color
from ..fidelity import FidelityResult
from ..safety import SafetyResult, gumbel_fit


def rigid_body(scenario: Scenario, fid: FidelityResult, drone: int, labels: Labels) -> Figure | None:
    """Thrust over its maximum and body rate of one drone in the first run of the rigid plant,
    against the plan's (``|a + g e3| / (thrust_to_weight g)`` and ``|j_perp| / |a + g e3|``, the
    jerk across the thrust axis: what a multirotor flying the plan exactly would show)."""
    h = fid.histories
    if "r0_thrust" not in h or "reference_a" not in h:
        return None
    t = h["t"]
    g = 9.81
    a, j = h["reference_a"][drone], h["reference_j"][drone]
    d = a.shape[1]
    f = np.zeros((len(t), 3))
    f[:, :d] = a
    f[:, 2] += g
    jj = np.zeros((len(t), 3))
    jj[:, :d] = j
    fn = np.linalg.norm(f, axis=1)
    b3 = f / fn[:, None]
    across = jj - np.sum(jj * b3, axis=1)[:, None] * b3
    air = np.isfinite(h["r0_thrust"][drone])
    fig = new_figure(DOUBLE, 0.55 * DOUBLE)
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(t[air], fn[air] / (fid.config.thrust_to_weight * g), color="gray", ls="--", lw=1.0,
             label=labels("plan"))
    top.plot(t[air], h["r0_thrust"][drone][air], color=color(drone), lw=0.8, label=labels("flown"))
    top.axhline(1.0, color=LIMIT, ls="--", lw=1.0, label=labels("limit"))
    top.set_ylabel(labels("thrust / maximum"))
    top.legend(loc="lower right", ncols=3)
    bottom.plot(t[air], (np.linalg.norm(across, axis=1) / fn)[air], color="gray", ls="--", lw=1.0,
                label=labels("plan"))
    bottom.plot(t[air], np.linalg.norm(h["r0_rates"][drone], axis=1)[air], color=color(drone), lw=0.8,
                label=labels("flown"))
    bottom.set_ylabel(labels("body rate [rad/s]"))
    bottom.set_xlabel(labels("time [s]"))
    top.set_title(labels("Thrust and body rate of {d}", d=scenario.drones[drone].id))
    return fig


def estimation_error(scenario: Scenario, fid: FidelityResult, drone: int, labels: Labels) -> Figure | None:
    """Position estimation error of one drone in the first run, per axis, with the EKF's ±3σ."""
    h = fid.histories
    if "r0_est_p" not in h:
        return None
    t = h["t"]
    err = h["r0_est_p"][drone] - h["r0_truth_p"][drone]
    std = h["r0_est_std"][drone]
    d = err.shape[1]
    fig = new_figure(DOUBLE, 0.22 * DOUBLE * d + 0.3)
    axes = np.atleast_1d(fig.subplots(d, 1, sharex=True))
    names = "xyz"
    for a in range(d):
        ax = axes[a]
        ok = np.isfinite(err[:, a])
        if np.isfinite(std[:, a]).any():
            ax.fill_between(
                t[ok],
                -3 * std[ok, a],
                3 * std[ok, a],
                color="gray",
                alpha=0.3,
                label=labels("±3σ (EKF)") if a == 0 else None,
                lw=0,
            )
        ax.plot(
            t[ok],
            err[ok, a],
            color=color(drone),
            lw=0.8,
            gid=gid(scenario.drones[drone].id) if a == 0 else None,
            label=labels("error") if a == 0 else None,
        )
        ax.set_ylabel(f"{names[a]}: " + labels("position error [m]"))
    axes[0].set_title(labels("Estimation error of {d}", d=scenario.drones[drone].id))
    axes[0].legend(loc="upper right", ncols=2)
    axes[-1].set_xlabel(labels("time [s]"))
    return fig


def nees(scenario: Scenario, fid: FidelityResult, labels: Labels) -> Figure | None:
    """NEES averaged over the runs at each instant, per drone, with its 95% chi-square bounds."""
    m = fid.metrics
    avg = fid.histories["nees_avg"]
    if not np.isfinite(avg).any():
        return None
    t = fid.histories["t"]
    fig = new_figure(DOUBLE, 0.4 * DOUBLE)
    ax = fig.add_subplot()
    for k, drone in enumerate(scenario.drones):
        ax.plot(t, avg[k], color=color(k), lw=0.6, alpha=0.8, gid=gid(drone.id), label=drone.id)
    for q, bound in enumerate((m["nees_lower_95"], m["nees_upper_95"])):
        ax.axhline(bound, color=LIMIT, ls="--", lw=1.0, label=labels("95% bounds") if q == 0 else None)
    ax.axhline(m["nees_dof"], color="black", lw=0.8, ls=":")
    ax.set_xlabel(labels("time [s]"))
    ax.set_ylabel(labels("NEES (average of {k} runs)", k=m["runs"]))
    side_legend(ax)
    return fig


def tracking_error(scenario: Scenario, fid: FidelityResult, labels: Labels) -> Figure:
    """Tracking error against time: per drone the mean over runs; the 5-95% band of all."""
    h = fid.histories
    t = h["t"]
    err = h["tracking_err"].astype(np.float64)  # (K, n, T)
    fig = new_figure(DOUBLE, 0.4 * DOUBLE)
    ax = fig.add_subplot()
    pooled = err.reshape(-1, err.shape[2])
    have = np.isfinite(pooled).any(axis=0)
    lo = np.full(len(t), np.nan)
    hi = np.full(len(t), np.nan)
    if have.any():
        lo[have] = np.nanpercentile(pooled[:, have], 5, axis=0)
        hi[have] = np.nanpercentile(pooled[:, have], 95, axis=0)
    ax.fill_between(t, lo, hi, color="gray", alpha=0.3, lw=0, label=labels("5-95% over runs"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # instants where a drone is not airborne
        for k, drone in enumerate(scenario.drones):
            ax.plot(
                t, np.nanmean(err[:, k], axis=0), color=color(k), lw=0.8, gid=gid(drone.id), label=drone.id
            )
    ax.set_xlabel(labels("time [s]"))
    ax.set_ylabel(labels("tracking error [m]"))
    ax.set_ylim(bottom=0)
    side_legend(ax)
    return fig


def solve_times(fid: FidelityResult, labels: Labels) -> Figure | None:
    """Distribution of the MPC solve times (log scale) against the 50 ms real-time budget."""
    ms = np.asarray(fid.solve_ms, dtype=np.float64)
    ms = ms[np.isfinite(ms) & (ms > 0)]
    if not len(ms):
        return None
    fig = new_figure(SINGLE, 0.75 * SINGLE)
    ax = fig.add_subplot()
    bins = np.logspace(np.log10(max(ms.min(), 1e-3)), np.log10(max(ms.max(), 60.0)), 60)
    ax.hist(ms, bins=bins, color=color(0), gid="solve_times")
    ax.axvline(50.0, color=LIMIT, ls="--", lw=1.0, label=labels("50 ms budget"))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(labels("MPC solve time [ms]"))
    ax.set_ylabel(labels("solves"))
    ax.legend(loc="upper right")
    return fig


def spread(scenario: Scenario, fid: FidelityResult, labels: Labels) -> Figure:
    """Top view of the flown paths of every run around the reference, with a zoom where a run
    came closest to an obstacle (or, without obstacles, strayed furthest)."""
    h = fid.histories
    ref = h["reference_p"]
    flown = h["truth_p"].astype(np.float64)  # (K, n, T, d)
    fig = new_figure(DOUBLE, aspect_height(scenario, DOUBLE * 0.55, 0.4))
    ax, zoom = fig.subplots(1, 2, width_ratios=(1.6, 1.0))
    d = flown.shape[3]
    pts = flown.reshape(-1, d)
    ok = np.isfinite(pts[:, 0])
    if scenario.obstacles and ok.any():
        lifted = np.column_stack([pts[ok], np.zeros(ok.sum())]) if d == 2 else pts[ok]
        worst = pts[ok][int(np.argmin(signed_distance(scenario.obstacles, lifted)))]
    else:
        err = h["tracking_err"].reshape(-1)
        k = int(np.nanargmax(np.where(np.isfinite(err), err, -1)))
        worst = pts[k] if np.isfinite(pts[k, 0]) else pts[ok][0]
    half = max(3.0, 4.0 * float(np.nanmax(h["tracking_err"])))
    for axis in (ax, zoom):
        draw_obstacles(axis, scenario, labels)
        for k, drone in enumerate(scenario.drones):
            for run in range(flown.shape[0]):
                axis.plot(
                    flown[run, k, :, 0],
                    flown[run, k, :, 1],
                    color=color(k),
                    lw=0.4,
                    alpha=0.35,
                    gid=gid(drone.id) if (run == 0 and axis is ax) else None,
                )
            axis.plot(
                ref[k, :, 0],
                ref[k, :, 1],
                color="black",
                lw=0.6,
                ls="--",
                label=labels("reference") if k == 0 else None,
            )
    frame_axes(ax, scenario, labels)
    ax.add_patch(
        Rectangle(
            (worst[0] - half, worst[1] - half), 2 * half, 2 * half, fill=False, edgecolor="black", lw=0.8
        )
    )
    ax.plot([], [], color="gray", lw=0.8, label=labels("flown (all runs)"))
    ax.legend(loc="upper left", frameon=True, framealpha=0.85)
    zoom.set_xlim(worst[0] - half, worst[0] + half)
    zoom.set_ylim(worst[1] - half, worst[1] + half)
    zoom.set_aspect("equal")
    zoom.set_xlabel(labels("x [m]"))
    zoom.set_title(labels("zoom"))
    fig.suptitle(labels("Monte Carlo spread") + f" ({fid.metrics['runs']})", fontsize=9)
    return fig


def margins(safety: SafetyResult | None, labels: Labels) -> Figure | None:
    """The buffers' trade-off. Left: the share of the measured runs (all rounds) whose deficit
    exceeds a buffer, for each distance, with the fitted Gumbel tail and the buffers chosen.
    Right: each round of the loop, its violation probability with the 95% interval and the
    makespan of its plan, and past them the validation runs (where flown) up to their one-sided
    95% bound, the claim."""
    if safety is None or not safety.rounds:
        return None
    d = np.asarray(safety.deficits, dtype=np.float64).reshape(-1, 4)
    fig = new_figure(DOUBLE, 0.4 * DOUBLE)
    left, right = fig.subplots(1, 2)
    top = max(0.5, safety.clearance_buffer, safety.separation_buffer)
    for col, name, chosen, k in ((2, "clearance", safety.clearance_buffer, 0), (3, "separation",
                                                                               safety.separation_buffer, 1)):
        x = d[:, col]
        x = x[np.isfinite(x)]
        if not len(x):
            continue
        top = max(top, float(x.max()))
        grid = np.linspace(0.0, 1.3 * top, 200)
        share = (x[None, :] > grid[:, None]).mean(axis=1)
        left.step(grid, share, where="post", color=color(k), lw=1.0, label=labels("measured, " + name))
        fit = gumbel_fit(x)
        if fit is not None:
            left.plot(grid, stats.gumbel_r.sf(grid, *fit), color=color(k), lw=0.8, ls="--",
                      label=labels("Gumbel fit, " + name))
        left.axvline(chosen, color=color(k), lw=0.8, ls=":")
    left.axhline(safety.target, color=LIMIT, lw=0.8, ls="--", label=labels("target"))
    left.set_yscale("symlog", linthresh=0.01)
    left.set_ylim(0, 1.05)
    left.set_xlabel(labels("buffer [m]"))
    left.set_ylabel(labels("share of runs beyond it"))
    left.legend(loc="upper right", fontsize="small")
    r = np.array([x.round for x in safety.rounds])
    p = np.array([x.probability for x in safety.rounds])
    lo = np.array([x.ci_low for x in safety.rounds])
    hi = np.array([x.ci_high for x in safety.rounds])
    right.errorbar(r, p, yerr=[p - lo, hi - p], fmt="o", color=color(0), capsize=3,
                   label=labels("violation probability"))
    right.axhline(safety.target, color=LIMIT, lw=0.8, ls="--")
    ticks, names = list(r), [str(x) for x in r]
    v = safety.validation
    if v is not None:  # the accepted plan on draws no round flew, up to the bound it claims
        at = int(r[-1]) + 1
        right.errorbar([at], [v.probability], yerr=[[0.0], [v.upper - v.probability]], fmt="D",
                       color=color(2), capsize=3, label=labels("validation"))
        ticks.append(at)
        names.append(labels("validation"))
        right.legend(loc="upper right", fontsize="small")
    right.set_xticks(ticks, names)
    right.set_xlabel(labels("round"))
    right.set_ylabel(labels("violation probability"))
    right.set_ylim(0, 1.05)
    twin = right.twinx()
    twin.plot(r, [x.makespan for x in safety.rounds], "s-", color=color(1), lw=0.8, label=labels("makespan"))
    twin.set_ylabel(labels("makespan [s]"))
    return fig
