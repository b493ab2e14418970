"""Benchmark of the animations and figures stages (a script that prints figures, not a test).

    .venv/bin/python benchmarks/bench_figures.py

Runs the pipeline on data/city.yaml up to ``study`` into outputs/city/ (a cache hit after
``make report``), then times ``--only animations`` and ``--only figures`` (median of 3).
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from solver.pipeline import Runner  # noqa: E402
from solver.scenario import load_scenario  # noqa: E402


def main() -> None:
    city = load_scenario(ROOT / "data" / "city.yaml")
    out = ROOT / "outputs" / "city"
    Runner(city, out).run(until="study")
    times = {}
    for stage in ("animations", "figures"):
        walls = []
        for _ in range(3):
            t0 = time.perf_counter()
            Runner(city, out, log=None).run(only=stage)
            walls.append(time.perf_counter() - t0)
        times[stage] = statistics.median(walls)
        print(f"{stage}: {times[stage]:.1f} s (median of {walls})", flush=True)
    count = len(json.loads((out / "figures" / "index.json").read_text())["figures"])
    print(
        f"animations {times['animations']:.1f} s + figures {times['figures']:.1f} s "
        f"({count} figures) = {sum(times.values()):.1f} s (goal < 60 s)"
    )


if __name__ == "__main__":
    main()
