"""Benchmarks of the fidelity stage (a script that prints figures, not a timed test).

    .venv/bin/python benchmarks/bench_fidelity.py [--quick]

1. Cruise: four drones fly 1.2 km straight, parallel lanes 60 m apart at a 10 m/s limit
   (planned by the pipeline), 20 runs with the default noise and wind: tracking and
   estimation RMSE, NEES against its 95% bounds, MPC solve times.
2. Ablations on the same cruise, side by side in one run (10 runs each): MPC or PD, EKF or raw
   GPS, noise and wind doubled, a 10-step horizon.
3. The stage on the default dataset (data/city.yaml, 20 runs, all cores): wall time.

``--quick`` runs 4 runs and skips part 3.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from solver.pipeline import Runner  # noqa: E402
from solver.scenario import load_scenario, parse_scenario  # noqa: E402
from solver.stages.fidelity import FidelityConfig, check_fidelity  # noqa: E402

CRUISE = {
    "name": "cruise",
    "world": {"bounds": {"min": [0, 0, 0], "max": [1300, 300, 60]}, "resolution": 10.0},
    "safety": {"obstacle_clearance": 5.0, "separation": 15.0},
    "drone_defaults": {"v_max": 10.0, "a_max": 3.0},
    "drones": [
        {"id": f"C{k}", "start": [50, 60 + 60 * k, 30], "goal": [1250, 60 + 60 * k, 30]} for k in range(4)
    ],
}


def _row(name: str, m: dict, wall: float) -> str:
    return (
        f"| {name} | {m['tracking_rmse_m']:.3f} | {m['tracking_max_m']:.2f} | {m['estimation_rmse_m']:.3f} | "
        f"{m['nees_mean']:.2f} | {m['mpc_solve_ms_median']:.2f} | {m['mpc_solve_ms_max']:.1f} | {wall:.1f} |"
    )


def main() -> None:
    quick = "--quick" in sys.argv
    runs = 4 if quick else 20
    sc = parse_scenario(CRUISE)
    with tempfile.TemporaryDirectory() as tmp:
        plan = Runner(sc, Path(tmp), log=None).run(until="trajectory").results["trajectory"]
    speed = max(float(abs(d.evaluate(d.breaks[:1] + 60.0, 1)[0]).max()) for d in plan.drones)
    print(f"cruise: 4 drones, 1.2 km at up to {speed:.1f} m/s")

    t0 = time.perf_counter()
    res = check_fidelity(sc, plan, FidelityConfig(runs=runs))
    wall = time.perf_counter() - t0
    m = res.metrics
    print(f"1. default noise and wind, {runs} runs ({wall:.1f} s):")
    print(
        f"   tracking RMSE {m['tracking_rmse_m']:.3f} m (p95 {m['tracking_p95_m']:.2f}, "
        f"max {m['tracking_max_m']:.2f})"
    )
    print(f"   estimation RMSE {m['estimation_rmse_m']:.3f} m")
    print(
        f"   NEES mean {m['nees_mean']:.2f} (dof {m['nees_dof']}), {runs}-run 95% bounds "
        f"[{m['nees_lower_95']:.2f}, {m['nees_upper_95']:.2f}], run-averages inside: "
        f"{m['nees_inside_fraction']:.1%}"
    )
    print(
        f"   MPC solve: median {m['mpc_solve_ms_median']:.3f} ms, p95 {m['mpc_solve_ms_p95']:.2f} ms, "
        f"max {m['mpc_solve_ms_max']:.1f} ms; conic solver on {m['mpc_qp_steps']}/{m['mpc_steps']} steps "
        f"(median {m['mpc_qp_solve_ms_median']:.2f} ms, max {m['mpc_qp_solve_ms_max']:.1f} ms)"
    )

    print(f"2. ablations on the cruise ({max(2, runs // 2)} runs each, all cores):")
    print(
        "| setting | tracking RMSE [m] | tracking max [m] | estimation RMSE [m] | NEES "
        "| MPC median [ms] | MPC max [ms] | wall [s] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    base = dict(runs=max(2, runs // 2))
    for name, extra in [
        ("MPC + EKF (default)", {}),
        ("PD + EKF", {"controller": "pd"}),
        ("MPC + raw GPS", {"estimator": "gps"}),
        ("noise x2", {"noise_scale": 2.0}),
        ("wind x2", {"wind_scale": 2.0}),
        ("horizon 10", {"horizon": 10}),
    ]:
        t0 = time.perf_counter()
        m = check_fidelity(sc, plan, FidelityConfig(**base, **extra)).metrics
        print(_row(name, m, time.perf_counter() - t0), flush=True)

    if quick:
        return
    city = load_scenario(ROOT / "data" / "city.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        plan = Runner(city, Path(tmp), log=None).run(until="trajectory").results["trajectory"]
        t0 = time.perf_counter()
        m = check_fidelity(city, plan, FidelityConfig(runs=20)).metrics
        wall = time.perf_counter() - t0
    print(
        f"3. city (8 drones, ~120 s flights), 20 runs on all cores: {wall:.1f} s; tracking RMSE "
        f"{m['tracking_rmse_m']:.3f} m, NEES {m['nees_mean']:.2f} [{m['nees_lower_95']:.2f}, "
        f"{m['nees_upper_95']:.2f}], MPC median {m['mpc_solve_ms_median']:.3f} ms, "
        f"max {m['mpc_solve_ms_max']:.1f} ms"
    )


if __name__ == "__main__":
    main()
