"""The plans flown by the rigid-body quadrotor in closed loop: the smooth flights against the
time-optimal ones as they are, in still air without noise and in the default wind and noise.

    .venv/bin/python benchmarks/bench_rigid.py [--runs 4] [--only NAME ...] [--methods smooth topp]
        [--air still wind] [--set section.key=value ...]

``--only`` names any scenario of ``bench_plan.py`` (by default the eight below).

For each scenario, trajectory method (``smooth``, the default, and ``topp``) and air (``still``:
``fidelity.wind_scale=0 noise_scale=0``; ``wind``: the defaults), the pipeline runs through
``fidelity`` with ``fidelity.plant=rigid`` and ``safety.margin=0`` (the margins loop would plan
each row differently), and one row gives the tracking error (RMSE and largest), the share of the
flight time with a rotor saturated (all drones, and the worst drone), the largest tilt, body
rate and thrust over the maximum, and the violation probability against the planning distances
(no margin: a plan that touches a distance breaches it with any error).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_plan import SCENARIOS as PLANNED  # noqa: E402

from solver.pipeline.runner import Runner  # noqa: E402

NAMES = ("city", "swap", "plane", "sanity", "window_6", "forest_10", "swap_16_s1", "city_12_s2")
AIR = {"still": ["fidelity.wind_scale=0", "fidelity.noise_scale=0"], "wind": []}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--methods", nargs="*", default=["smooth", "topp"], choices=["smooth", "topp"])
    ap.add_argument("--air", nargs="*", default=list(AIR), choices=list(AIR))
    ap.add_argument("--set", action="append", default=[], dest="overrides")
    args = ap.parse_args()
    cols = ["scenario", "method", "air", "rmse_m", "max_m", "saturated_%", "worst_%", "tilt_deg",
            "rate_rad_s", "thrust", "violation"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for name, make in PLANNED:
        if name not in (args.only or NAMES):
            continue
        scenario = make()
        for method in args.methods:
            for air in args.air:
                extra = AIR[air]
                overrides = [
                    "safety.margin=0", f"fidelity.runs={args.runs}", "fidelity.plant=rigid",
                    f"trajectory.method={method}", *extra, *args.overrides,
                ]
                with tempfile.TemporaryDirectory() as folder:
                    report = Runner(scenario, folder, overrides=overrides, log=None).run(until="fidelity")
                m = report.results["fidelity"].metrics
                cells = [
                    name, method, air, f"{m['tracking_rmse_m']:.3f}", f"{m['tracking_max_m']:.3f}",
                    f"{100 * m['rotor_saturation_fraction']:.3f}",
                    f"{100 * m['rotor_saturation_max_fraction']:.3f}", f"{m['max_tilt_deg']:.1f}",
                    f"{m['max_body_rate_rad_s']:.2f}", f"{m['max_thrust_ratio']:.2f}",
                    f"{m['violation_probability']:.2f}",
                ]
                print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
