"""How the toolkit scales with the fleet: one table, the machine described (``make bench``).

    .venv/bin/python benchmarks/bench_scale.py [--quick]

1. A* node expansions per second: the compiled kernel against a plain-Python ``heapq`` A* (kept
   here only, as the baseline) on one grid, side by side in one run.
2. Paths and conflicts for 50, 100 and 200 drones (``solver generate --kind forest``).
3. The MILP for 5, 10, 20, 50 and 100 drones, HiGHS against CBC in the same run.
4. Minimum snap for one drone of the 50-drone forest: the compiled closed form against the
   same problem in cvxpy (equalities only), in the same run.
5. MPC milliseconds per control step (median, p95, max) over a 4-drone cruise.
6. The whole pipeline through ``trajectory`` for 10, 20, 50 and 100 drones, each in its own
   process, with its peak memory; each stage's growth with the drones as a fitted exponent
   ``t ~ n^b``, plotted to ``benchmarks/scaling.png``.

``--quick`` stops at 50 drones (parts 2, 3 and 6); ``--only=pipeline`` runs part 6 alone. The
inputs are kept in
``benchmarks/inputs/`` (forests of seed 1: ``forest_<n>.yaml``).
"""

from __future__ import annotations

import contextlib
import heapq
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_paths import free_edges, pillar_grid  # noqa: E402
from bench_trajectory import equality_qp  # noqa: E402

from solver.scenario import parse_scenario  # noqa: E402
from solver.scenario.generate import generate  # noqa: E402
from solver.stages.conflicts import ConflictsConfig, find_conflicts  # noqa: E402
from solver.stages.paths import PathsConfig, plan_paths  # noqa: E402
from solver.stages.paths.astar_kernel import DIRECTIONS, astar  # noqa: E402
from solver.stages.schedule import ScheduleConfig, plan_schedule  # noqa: E402

INPUTS = ROOT / "benchmarks" / "inputs"
ROWS: list[tuple[str, str, str]] = []  # (part, figure, value)


def row(part: str, figure: str, value: str) -> None:
    ROWS.append((part, figure, value))
    print(f"  {figure}: {value}", flush=True)


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError):  # no /proc (not Linux): keep what platform says
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    try:
        kb = next(
            int(x.split()[1])
            for x in Path("/proc/meminfo").read_text().splitlines()
            if x.startswith("MemTotal")
        )
        ram = f"{kb / 2**20:.0f} GB"
    except (OSError, StopIteration):
        ram = "?"
    from importlib.metadata import version

    import clarabel
    import cvxpy
    import highspy  # noqa: F401
    import pulp

    return (
        f"{cpu}, {os.cpu_count()} cores, {ram} RAM, {platform.system()} {platform.release()}; "
        f"Python {platform.python_version()}, numpy {np.__version__}, cvxpy {cvxpy.__version__}, "
        f"clarabel {clarabel.__version__}, highspy {version('highspy')}, pulp {pulp.__version__}"
    )


# ----------------------------------------------------------------------------------------------
# 1. A* against a plain-Python heapq A*
# ----------------------------------------------------------------------------------------------


def heapq_astar(
    free: np.ndarray, edges: np.ndarray, start: tuple, goal: tuple, h: float
) -> tuple[float, int]:
    """Textbook A* with ``heapq`` over the same 26-neighbour edges as the kernel (a bit per
    direction in ``edges``), step cost ``h |step|``, Euclidean heuristic. Returns the cost and
    the expansions."""
    steps = [tuple(int(x) for x in d) for d in DIRECTIONS]
    lengths = [h * math.sqrt(dx * dx + dy * dy + dz * dz) for dx, dy, dz in steps]
    gx, gy, gz = goal

    def heur(x: int, y: int, z: int) -> float:
        return h * math.sqrt((x - gx) ** 2 + (y - gy) ** 2 + (z - gz) ** 2)

    best = {start: 0.0}
    closed = set()
    frontier = [(heur(*start), 0.0, start)]
    expansions = 0
    while frontier:
        _, g, node = heapq.heappop(frontier)
        if node in closed:
            continue
        closed.add(node)
        expansions += 1
        if node == goal:
            return g, expansions
        x, y, z = node
        bits = int(edges[x, y, z])
        for d, ((dx, dy, dz), cost) in enumerate(zip(steps, lengths)):
            if not bits >> d & 1:
                continue
            nxt = (x + dx, y + dy, z + dz)
            ng = g + cost
            if ng < best.get(nxt, math.inf):
                best[nxt] = ng
                heapq.heappush(frontier, (ng + heur(*nxt), ng, nxt))
    return math.inf, expansions


def part_astar() -> None:
    print("1. A*: compiled kernel against plain-Python heapq, one grid", flush=True)
    shape = (120, 120, 24)
    free = pillar_grid(shape, n_pillars=150)
    edges = free_edges(free)
    s, g = (2, 2, 2), (117, 117, 18)
    flat_s = int(np.ravel_multi_index(s, shape))
    flat_g = int(np.ravel_multi_index(g, shape))
    args = (edges, shape, 5.0, (np.array([flat_s]), np.zeros(1)), (np.array([flat_g]), np.zeros(1)), g)
    astar(*args, climb_weight=1.0)  # JIT warm-up
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        res = astar(*args, climb_weight=1.0)
        times.append(time.perf_counter() - t0)
    t_fast = statistics.median(times)
    t0 = time.perf_counter()
    cost, exp_py = heapq_astar(free, edges, s, g, 5.0)
    t_py = time.perf_counter() - t0
    fast_rate, py_rate = res.expansions / t_fast, exp_py / t_py
    row(
        "A*",
        f"compiled kernel, {'x'.join(map(str, shape))} grid",
        f"{fast_rate / 1e6:.2f} M expansions/s ({res.expansions:,} expansions)",
    )
    row(
        "A*",
        "plain-Python heapq A*, same grid",
        f"{py_rate / 1e3:.0f} k expansions/s ({exp_py:,} expansions, cost {cost:.1f} m)",
    )
    row("A*", "ratio (expansions per second)", f"x{fast_rate / py_rate:.0f}")


# ----------------------------------------------------------------------------------------------
# 2-3. Paths, conflicts, MILP
# ----------------------------------------------------------------------------------------------


def forest(n: int):
    INPUTS.mkdir(parents=True, exist_ok=True)
    path = INPUTS / f"forest_{n}.yaml"
    if not path.exists():
        import yaml

        path.write_text(yaml.safe_dump(generate("forest", n, 45, 1), sort_keys=False))
    return path


def part_conflicts(sizes) -> dict:
    print("2. paths and conflicts (forest, 45 trees, 1.5 km x 1.5 km x 120 m at 5 m)", flush=True)
    from solver.scenario import load_scenario

    plan_paths(parse_scenario(generate("forest", 2, 45, 1)), PathsConfig())  # JIT warm-up
    out = {}
    for n in sizes:
        sc = load_scenario(forest(n))
        t0 = time.perf_counter()
        paths = plan_paths(sc, PathsConfig())
        t_paths = time.perf_counter() - t0
        t0 = time.perf_counter()
        conflicts = find_conflicts(sc, paths, ConflictsConfig())
        t_conf = time.perf_counter() - t0
        out[n] = (sc, paths, conflicts)
        row(
            "conflicts",
            f"{n} drones",
            f"conflicts {t_conf:.2f} s, {len(conflicts)} boxes in {conflicts.pairs_checked} pairs measured "
            f"(paths {t_paths:.1f} s)",
        )
    return out


def part_milp(cases: dict, sizes) -> None:
    print("3. MILP, makespan, gap 1e-4, time limit 60 s per solver", flush=True)
    for n in sizes:
        sc, paths, conflicts = cases[n]
        res = {}
        for solver in ("highs", "cbc"):
            cfg = ScheduleConfig(solver=solver, compare=False, time_limit=60.0)
            t0 = time.perf_counter()
            r = plan_schedule(sc, paths, conflicts, cfg)
            res[solver] = (time.perf_counter() - t0, r)
        (th, rh), (tc, rc) = res["highs"], res["cbc"]
        row(
            "MILP",
            f"{n} drones, {len(conflicts)} boxes",
            f"HiGHS {th:.2f} s ({rh.stats.status}, gap {rh.stats.gap:.1e}, {rh.stats.solves} components, "
            f"makespan {rh.makespan:.1f} s), CBC {tc:.2f} s ({rc.stats.status}, "
            f"makespan {rc.makespan:.1f} s), "
            f"CBC/HiGHS x{tc / th:.1f}",
        )


# ----------------------------------------------------------------------------------------------
# 4. Minimum snap: closed form against cvxpy
# ----------------------------------------------------------------------------------------------


def part_minsnap(cases: dict) -> None:
    print("4. minimum snap per drone: closed form against cvxpy", flush=True)
    from solver.stages import trajectory as T

    sc, paths, conflicts = cases[50]
    sched = plan_schedule(sc, paths, conflicts, ScheduleConfig(compare=False))
    tt = sched.timetable
    i = int(np.argmax([len(t) for t in tt.t]))
    knots, times, fixed, _, _ = T.corridor.knots_of(tt.points[i], tt.t[i], 1.5)
    T.closed_form(knots, times, fixed=fixed)  # JIT warm-up

    def closed():
        T.closed_form(knots, times, fixed=fixed)

    def qp():
        equality_qp(knots, times, fixed)

    def median(f, k):
        ts = []
        for _ in range(k):
            t0 = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t0)
        return statistics.median(ts)

    qp()
    t_cf, t_qp = median(closed, 21), median(qp, 5)
    row("min snap", f"drone {sc.drones[i].id}, {len(knots) - 1} pieces: closed form", f"{t_cf * 1e3:.2f} ms")
    row(
        "min snap",
        "same problem in cvxpy + Clarabel (equalities only)",
        f"{t_qp * 1e3:.0f} ms, x{t_qp / t_cf:.0f} the closed form",
    )


# ----------------------------------------------------------------------------------------------
# 5. MPC per step
# ----------------------------------------------------------------------------------------------


def part_mpc() -> None:
    print("5. MPC per control step (4-drone cruise, 2 runs)", flush=True)
    from bench_fidelity import CRUISE

    from solver.pipeline import Runner
    from solver.stages.fidelity import FidelityConfig, check_fidelity

    sc = parse_scenario(CRUISE)
    with tempfile.TemporaryDirectory() as tmp:
        plan = Runner(sc, Path(tmp), log=None).run(until="trajectory").results["trajectory"]
    m = check_fidelity(sc, plan, FidelityConfig(runs=2)).metrics
    row(
        "MPC",
        "solve per control step",
        f"median {m['mpc_solve_ms_median']:.3f} ms, p95 {m['mpc_solve_ms_p95']:.2f} ms, "
        f"max {m['mpc_solve_ms_max']:.1f} ms",
    )


# ----------------------------------------------------------------------------------------------
# 6. The whole pipeline
# ----------------------------------------------------------------------------------------------

_CHILD = r"""
import json, re, resource, sys, time
from pathlib import Path
from solver.pipeline import Runner
from solver.scenario import load_scenario
times = {}
class Log:
    def write(self, text):
        for line in text.splitlines():
            m = re.match(r"^(\w+)\s+([\d.]+) s\b", line.strip())
            if m:
                times[m.group(1)] = float(m.group(2))
    def flush(self):
        return None  # nothing is buffered
log = Log()
t0 = time.perf_counter()
Runner(load_scenario(sys.argv[1]), Path(sys.argv[2]), log=log).run(until="trajectory")
wall = time.perf_counter() - t0
me = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 2**20
print(json.dumps({"wall": wall, "stages": times, "main_gb": me, "worker_gb": kids}))
"""

STAGES = ("paths", "conflicts", "schedule", "trajectory")


def part_pipeline(sizes) -> dict:
    print("6. the pipeline through trajectory, one process per size (trajectory on all cores)", flush=True)
    out = {}
    for n in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            proc = subprocess.run(
                [sys.executable, "-c", _CHILD, str(forest(n)), tmp],
                capture_output=True,
                text=True,
                cwd=ROOT,
            )
            wall = time.perf_counter() - t0
        if proc.returncode != 0:
            tail = (proc.stderr.strip().splitlines() or ["?"])[-1]
            row("pipeline", f"{n} drones", f"failed after {wall:.0f} s: {tail}")
            continue
        res = json.loads(proc.stdout.strip().splitlines()[-1])
        out[n] = res
        st = res["stages"]
        parts = ", ".join(f"{s} {st.get(s, math.nan):.1f} s" for s in STAGES)
        row(
            "pipeline",
            f"{n} drones",
            f"{wall:.0f} s in all ({parts}); peak memory {res['main_gb']:.2f} GB main process, "
            f"{res['worker_gb']:.2f} GB largest worker",
        )
    return out


def fit_exponents(results: dict) -> dict:
    sizes = sorted(results)
    fits = {}
    for s in STAGES:
        x = [n for n in sizes if results[n]["stages"].get(s, 0) > 0]
        if len(x) < 2:
            continue
        y = [results[n]["stages"][s] for n in x]
        b, _ = np.polyfit(np.log(x), np.log(y), 1)
        fits[s] = float(b)
    if fits:
        row(
            "growth",
            "fitted exponent b of t ~ n^b (10..100 drones)",
            ", ".join(f"{s} {b:.2f}" for s, b in fits.items()),
        )
        plot(results, fits)
    return fits


def plot(results: dict, fits: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = sorted(results)
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    for s in STAGES:
        y = [results[n]["stages"].get(s, math.nan) for n in sizes]
        label = f"{s} (b = {fits[s]:.2f})" if s in fits else s
        ax.loglog(sizes, y, "o-", label=label)
    ax.loglog(sizes, [results[n]["wall"] for n in sizes], "k--", label="whole run")
    ax.set_xlabel("drones")
    ax.set_ylabel("wall time [s]")
    ax.set_title("Stage time against fleet size (forest, 45 trees; t ~ n^b)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(ROOT / "benchmarks" / "scaling.png")
    plt.close(fig)


def main() -> None:
    quick = "--quick" in sys.argv
    only = next((a.split("=", 1)[1] for a in sys.argv if a.startswith("--only=")), None)
    print(f"machine: {machine()}", flush=True)
    if only != "pipeline":
        part_astar()
        sizes = (5, 10, 20, 50) if quick else (5, 10, 20, 50, 100, 200)
        cases = part_conflicts(sizes)
        part_milp(cases, [n for n in sizes if n <= 100])
        part_minsnap(cases)
        part_mpc()
    runs = part_pipeline((10, 20, 50) if quick else (10, 20, 50, 100))
    fit_exponents(runs)
    print()
    print(f"machine: {machine()}")
    print()
    print("| part | figure | measured |")
    print("| --- | --- | --- |")
    for part, figure, value in ROWS:
        print(f"| {part} | {figure} | {value} |")


if __name__ == "__main__":
    main()
