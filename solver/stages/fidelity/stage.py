"""The ``fidelity`` stage as the runner sees it: its record, its summary line."""

from __future__ import annotations

from ..base import Stage
from ..trajectory import TrajectorySet
from . import FidelityConfig, FidelityResult, check_fidelity
from .artifacts import read_fidelity, write_fidelity


def compute(scenario, cfg: FidelityConfig, *, trajectory: TrajectorySet, progress=None) -> FidelityResult:
    return check_fidelity(scenario, trajectory, cfg, progress)


def summary(r: FidelityResult) -> str:
    m = r.metrics
    solve = (
        f"; MPC solve median {m['mpc_solve_ms_median']:.2f} ms, max {m['mpc_solve_ms_max']:.1f} ms"
        if m["mpc_steps"]
        else ""
    )
    if m.get("mpc_failures"):
        solve += f"; {m['mpc_failures']} MPC solves failed and were flown with the PD law"
    return (
        f"{m['runs']} runs ({m['controller']}, {m['estimator']}): tracking RMSE {m['tracking_rmse_m']:.3f} m "
        f"(max {m['tracking_max_m']:.2f} m), estimation RMSE {m['estimation_rmse_m']:.3f} m, NEES "
        f"{m['nees_mean']:.2f}; min separation {m['min_separation_m']:.2f} m, min clearance "
        f"{m['min_clearance_m']:.2f} m, violations in {m['violation_probability']:.0%} of runs{solve}"
    )


STAGE = Stage(
    name="fidelity",
    config=FidelityConfig,
    requires=("scenario", "trajectory"),
    compute=compute,
    write=write_fidelity,
    read=read_fidelity,
    summary=summary,
    volatile=("metrics.json", "timing.npz"),
    unit="runs",
)
