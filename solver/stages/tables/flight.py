"""The tables of the plan in flight and of its alternatives: the closed loop, the safety margins,
the strategies, the sensitivity."""

from __future__ import annotations

import math

from ..fidelity import FidelityResult
from ..safety import SafetyResult, clopper_pearson, upper_bound
from ..schedule import ScheduleResult
from ..sensitivity import SensitivityResult
from .model import Table
from .words import Words, count, kv_table, num, strategy_words


def fidelity_table(f: FidelityResult, w: Words, safety: SafetyResult | None = None) -> Table:
    m = f.metrics
    runs, p = int(m["runs"]), float(m["violation_probability"])
    lo, hi = clopper_pearson(int(round(p * runs)), runs) if runs else (math.nan, math.nan)
    k = int(round(p * runs))
    extra: list[tuple[str, str, str, str]] = [
        ("violation_interval", "Violation probability 95% interval",
         f"{num(100 * lo, 1)}-{num(100 * hi, 1)}", "%"),
        ("violation_upper", "Violation probability at most (95% confidence)",
         num(100 * upper_bound(k, runs), 1) if runs else "-", "%"),
    ]
    if m.get("plant") == "rigid":
        extra += [
            ("plant", "Plant", w("rigid-body quadrotor"), ""),
            ("rotor_saturation", "Time with a rotor saturated",
             num(100 * m["rotor_saturation_fraction"], 3), "%"),
            ("rotor_saturation_worst", "Worst drone's time with a rotor saturated",
             num(100 * m["rotor_saturation_max_fraction"], 3), "%"),
            ("max_tilt", "Largest tilt", num(m["max_tilt_deg"], 1), "deg"),
            ("max_body_rate", "Largest body rate", num(m["max_body_rate_rad_s"], 2), "rad/s"),
            ("max_thrust", "Largest thrust over the maximum", num(m["max_thrust_ratio"], 2), ""),
        ]
    if safety is not None:
        extra += [
            ("clearance_buffer", "Clearance buffer", num(safety.clearance_buffer, 2), "m"),
            ("separation_buffer", "Separation buffer", num(safety.separation_buffer, 2), "m"),
        ]
        if safety.rounds:
            free = safety.rounds[0].makespan
            last = safety.rounds[-1].makespan
            extra += [
                ("target_violation", "Target violation probability", num(100 * safety.target, 0), "%"),
                ("margin_rounds", "Margin rounds", str(len(safety.rounds)), ""),
                ("margin_runs", "Runs per margin round", str(safety.rounds[-1].runs), ""),
                ("makespan_unbuffered", "Makespan without buffers", num(free), "s"),
                ("buffer_cost", "Makespan cost of the buffers", num(100 * (last / free - 1.0), 1), "%"),
            ]
        claim = str(safety.runs_for_claim)
        extra.append(("runs_for_claim", "Clean runs for a claim of the target", claim, ""))
        v = safety.validation
        if v is not None:
            extra += [
                ("validation_runs", "Validation runs of the margins", str(v.runs), ""),
                ("validation_breaches", "Validation runs that breach", str(v.violating_runs), ""),
                ("validation_upper", "Validated violation probability at most (95% confidence)",
                 num(100 * v.upper, 1), "%"),
            ]
    return kv_table(
        "fidelity",
        "Closed-loop fidelity",
        w,
        [
            ("runs", "Runs", str(m["runs"]), ""),
            ("loop", "Controller / estimator", f"{m['controller'].upper()} / {m['estimator'].upper()}", ""),
            ("tracking_rmse", "Tracking RMSE", num(m["tracking_rmse_m"], 3), "m"),
            ("tracking_p95", "Tracking error p95", num(m["tracking_p95_m"], 3), "m"),
            ("tracking_max", "Tracking error max", num(m["tracking_max_m"], 3), "m"),
            ("estimation_rmse", "Estimation RMSE", num(m["estimation_rmse_m"], 3), "m"),
            ("nees_mean", "Mean NEES", num(m["nees_mean"], 2), f"dof {m['nees_dof']}"),
            ("nees_band", "NEES 95% band", f"{num(m['nees_lower_95'])}-{num(m['nees_upper_95'])}", ""),
            ("nees_inside", "NEES inside band", num(100 * m["nees_inside_fraction"], 1), "%"),
            ("min_separation", "Least separation", num(m.get("min_separation_m")), "m"),
            ("min_clearance", "Least clearance", num(m.get("min_clearance_m")), "m"),
            ("violation_probability", "Violation probability", num(100 * m["violation_probability"], 0), "%"),
            ("separation_margin", "Separation margin p95", num(m.get("separation_margin_p95_m"), 3), "m"),
            ("clearance_margin", "Clearance margin p95", num(m.get("clearance_margin_p95_m"), 3), "m"),
            *extra,
        ],
    )


def safety_table(r: SafetyResult, w: Words) -> Table:
    rows = tuple(
        (
            str(x.round),
            num(x.clearance_buffer),
            num(x.separation_buffer),
            f"{x.violating_runs}/{x.runs}",
            f"{x.clearance_runs} / {x.separation_runs}",
            num(100 * x.probability, 0),
            f"{num(100 * x.ci_low, 1)}-{num(100 * x.ci_high, 1)}",
            num(x.makespan),
        )
        for x in r.rounds
    )
    v = r.validation
    if v is not None:  # the accepted buffers, on draws that sized nothing
        lo, hi = clopper_pearson(v.violating_runs, v.runs)
        last = r.rounds[-1]
        rows += ((
            w("validation"), num(last.clearance_buffer), num(last.separation_buffer),
            f"{v.violating_runs}/{v.runs}", f"{v.clearance_runs} / {v.separation_runs}",
            num(100 * v.probability, 0), f"{num(100 * lo, 1)}-{num(100 * hi, 1)}", num(last.makespan),
        ),)
    return Table(
        "safety",
        w("Margin rounds"),
        (
            w("Round"),
            w.head("Clearance buffer", "m"),
            w.head("Separation buffer", "m"),
            w("Breaching runs"),
            w("Clearance / separation"),
            w.head("Violation probability", "%"),
            w.head("95% interval", "%"),
            w.head("Makespan", "s"),
        ),
        rows,
        "rrrrrrrr",
    )


def strategies_table(r: ScheduleResult, w: Words) -> Table:
    rows = tuple(
        (
            strategy_words(row.strategy, w),
            num(row.makespan),
            num(row.total_time),
            num(row.delay_over_bound),
            str(row.separation_violations),
            num(row.min_separation),
            num(row.solve_time_s, 3),
            w(row.status),
        )
        for row in r.comparison
    )
    return Table(
        "strategies",
        w("Strategy comparison"),
        (
            w("Strategy"),
            w.head("Makespan", "s"),
            w.head("Total time", "s"),
            w.head("Delay", "s"),
            w("Separation violations"),
            w.head("Least separation", "m"),
            w.head("Solve time", "s"),
            w("Status"),
        ),
        rows,
        "lrrrrrrl",
        volatile=True,
    )


def sensitivity_table(r: SensitivityResult, w: Words) -> Table:
    rows = tuple(
        (
            str(x.parameter),
            str(x.value),
            w(str(x.status)),
            num(x.makespan_s),
            num(x.bound_s),
            num(x.delay_s),
            num(x.total_time_s),
            count(x.boxes),
            num(x.min_separation_m),
        )
        for x in r.table.itertuples()
    )
    return Table(
        "sensitivity",
        w("Sensitivity"),
        (
            w("Parameter"),
            w("Value"),
            w("Status"),
            w.head("Makespan", "s"),
            w.head("Bound", "s"),
            w.head("Delay", "s"),
            w.head("Total time", "s"),
            w("Boxes"),
            w.head("Least separation", "m"),
        ),
        rows,
        "llrrrrrrr",
    )


