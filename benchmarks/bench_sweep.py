"""Benchmark of `solver sweep` (a script that prints figures, not a timed test).

    .venv/bin/python benchmarks/bench_sweep.py [SCENARIO.yaml]

A 40-variant sweep (safety.separation at 8 values x every drone's v_max at 5 factors) of the
city dataset through the schedule stage, run three times side by side in one run, each into a
fresh folder (no stored rows, no shared cache between them): the local executor with 1 and 2
workers (the speed-up), and Dask with a LocalCluster of 2 worker processes (its overhead per
variant against the local executor with 2 workers). The rows of all three must be equal
(timing columns aside).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from solver import sweep as sw  # noqa: E402
from solver.scenario import load_scenario  # noqa: E402


def main() -> None:
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "data" / "city.yaml"
    scenario = load_scenario(path)
    params = [
        sw.parse_param("safety.separation=8:22:2"),
        sw.parse_param("drones.*.v_max=x0.8,x0.9,x1,x1.1,x1.2"),
    ]
    runs = [("local", 1), ("local", 2), ("dask", 2)]
    times, frames = {}, {}
    for executor, workers in runs:
        with tempfile.TemporaryDirectory() as tmp:
            specs = sw.plan_sweep(scenario, params, Path(tmp))
            t0 = time.perf_counter()
            rows = sw.execute(specs, executor, workers)
            times[(executor, workers)] = time.perf_counter() - t0
            frame = sw.results_frame(params, rows).drop(columns=list(sw.TIMING))
            frames[(executor, workers)] = frame
        n = len(rows)
        print(f"{executor:>5} x{workers}: {n} variants in {times[(executor, workers)]:.1f} s "
              f"({times[(executor, workers)] / n:.2f} s per variant), "
              f"{int((frame['status'] == 'ok').sum())} solved", flush=True)
    base = frames[("local", 1)]
    same = all(f.equals(base) for f in frames.values())
    speedup = times[("local", 1)] / times[("local", 2)]
    overhead = (times[("dask", 2)] - times[("local", 2)]) / len(base)
    print(f"speed-up of 2 local workers over 1: x{speedup:.2f} (goal >= 1.7)")
    print(f"Dask LocalCluster (2 processes) against local x2: {overhead * 1000:+.0f} ms per variant "
          f"({times[('dask', 2)] / times[('local', 2)]:.2f} x the time)")
    print(f"rows identical across executors: {same}")


if __name__ == "__main__":
    main()
