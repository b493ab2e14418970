"""Plans that stay safe in flight: the margin loop on the bundled and generated scenarios.

    .venv/bin/python benchmarks/bench_safety.py [--runs N] [--only NAME ...] [--set section.key=value ...]

For each scenario the pipeline runs through ``fidelity`` with ``safety.margin=auto`` and
``fidelity.runs=N`` (default 100) in a fresh folder, and one row per round of the loop gives
its buffers, how many closed-loop runs breach the scenario's distances (with the Clopper-Pearson
95 % interval) and the makespan of its verified plan; the last row of a scenario is the plan
handed out. ``cost`` is that plan's makespan over the margin-free one (round 1). A scenario
whose target is not met within ``safety.rounds`` says so (exit status 3 of the run).

Same inputs, same numbers (the wall time aside).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from solver.errors import SolverError  # noqa: E402
from solver.pipeline import Runner  # noqa: E402
from solver.scenario import load_scenario, parse_scenario  # noqa: E402
from solver.scenario.generate import generate  # noqa: E402

SCENARIOS = [
    ("city", lambda: load_scenario(ROOT / "data" / "city.yaml")),
    ("plane", lambda: load_scenario(ROOT / "data" / "plane.yaml")),
    ("swap", lambda: load_scenario(ROOT / "data" / "swap.yaml")),
    ("forest_20", lambda: load_scenario(ROOT / "benchmarks" / "inputs" / "forest_20.yaml")),
    ("forest_50", lambda: load_scenario(ROOT / "benchmarks" / "inputs" / "forest_50.yaml")),
    ("city_12_s2", lambda: parse_scenario(generate("city", 12, None, 2))),
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--set", action="append", default=[], dest="overrides")
    args = ap.parse_args()
    print("| scenario | round | clearance buffer [m] | separation buffer [m] | breaching runs | "
          "probability | 95 % interval | makespan [s] | cost | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, make in SCENARIOS:
        if args.only and name not in args.only:
            continue
        sc = make()
        overrides = [f"safety.runs={args.runs}", "fidelity.runs=1", *args.overrides]
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            try:
                # through fidelity: a run that stops before it does not fly the loop
                report = Runner(sc, Path(tmp), overrides=overrides, log=None).run(until="fidelity")
            except SolverError as exc:
                print(f"| {name} | - | - | - | - | - | - | - | - | {time.perf_counter() - t0:.0f} | {exc} |")
                continue
        wall = time.perf_counter() - t0
        result = report.results["safety"]
        free = result.rounds[0].makespan
        for r in result.rounds:
            print(
                f"| {name} | {r.round} | {r.clearance_buffer:.2f} | {r.separation_buffer:.2f} | "
                f"{r.violating_runs}/{r.runs} (c {r.clearance_runs}, s {r.separation_runs}) | "
                f"{r.probability:.2f} | {r.ci_low:.3f}-{r.ci_high:.3f} | {r.makespan:.2f} | "
                f"{r.makespan / free:.3f} | {wall:.0f} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
