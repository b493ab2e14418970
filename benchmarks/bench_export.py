"""``solver export`` on a finished run: the wall time of each format, measured in-process (the
interpreter's start-up left out), and what each wrote.

    .venv/bin/python benchmarks/bench_export.py [RUN] [--repeat 3]

Without ``RUN`` the benchmark forest of 50 drones (``benchmarks/inputs/forest_50.yaml``) is run
through ``trajectory`` first (``--set safety.margin=0``, about a minute), into a temporary folder.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from solver.export import ExportOptions, export_run  # noqa: E402
from solver.pipeline.runner import Runner  # noqa: E402
from solver.scenario import load_scenario  # noqa: E402

CASES = [
    ("crazyswarm", ExportOptions()),
    ("crazyswarm", ExportOptions(yaw="heading")),
    ("crazyswarm", ExportOptions(refit=0.01)),
    ("setpoints", ExportOptions()),
    ("qgc", ExportOptions(origin=(47.3977, 8.5456, 488.0))),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", nargs="?", type=Path)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run = args.run
        if run is None:
            scenario_file = ROOT / "benchmarks" / "inputs" / "forest_50.yaml"
            run = Path(tmp) / "run"
            runner = Runner(load_scenario(scenario_file), run, overrides=["safety.margin=0"], log=None)
            runner.run(until="trajectory")
        print("| format | options | best of runs s | files | what it wrote |")
        print("|---|---|---|---|---|")
        for fmt, options in CASES:
            best = float("inf")
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                done = export_run(run, fmt, Path(tmp) / "out" / fmt, options)
                best = min(best, time.perf_counter() - t0)
            extra = "yaw heading" if options.yaw == "heading" else ""
            extra = f"refit {options.refit:g} m" if options.refit else extra
            print(f"| {fmt} | {extra} | {best:.2f} | {len(done.files)} | {done.line} |")


if __name__ == "__main__":
    main()
