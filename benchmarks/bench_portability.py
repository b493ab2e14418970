"""Same input, same tables, across processors: the bundled datasets (and a few generated
scenarios) planned under several emulated CPU targets, side by side in one run.

    .venv/bin/python benchmarks/bench_portability.py [--datasets sanity,plane] [--generated]
        [--until tables] [--astar]

A target is the environment that picks the processor-dependent code paths of the libraries the
toolkit runs on:

* ``OPENBLAS_CORETYPE``: the OpenBLAS kernels behind numpy's ``@``, ``np.dot`` and
  ``np.linalg`` (chosen for the processor at start-up; each sums in its own order);
* ``NUMBA_CPU_NAME``: the processor the numba kernels are compiled for (``generic``: any x86-64);
* ``NPY_DISABLE_CPU_FEATURES``: numpy's own SIMD loops (AVX-512 and AVX2 versions of ``sin``,
  ``exp``, ``arccos``, ... that differ from the C library in the last bits);
* ``GLIBC_TUNABLES``: the C library's versions of ``exp``, ``sin``, ``atan``, ... for FMA and AVX2.

Only targets the machine can run are used (a kernel set needs its instructions). Each target
runs every dataset ``--until`` a stage (default ``tables``, with the closed-loop margins at
``fidelity.runs=4``) into a folder of its own; the script then prints, per dataset, the wall
time of each target and every table that differs from the first target's (solve times left
out), and lists the other artifacts that differ. The machine is shared: read the ratios of the
times, not the seconds. A first run of each target compiles its numba kernels (``make setup``
compiles only the host's): the script warms each target up on ``sanity`` first. ``--astar``
also times the A* kernel compiled for the host and for a generic x86-64, in turn.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]

SIMD_OFF = "AVX512_ICL AVX512_SPR X86_V4 X86_V3"
GLIBC_OFF = "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX512F,-AVX512DQ,-AVX512VL,-AVX,-FMA4"


def targets() -> dict[str, dict[str, str | None]]:
    """The emulated targets this machine can run: name -> environment (None unsets)."""
    flags = set(Path("/proc/cpuinfo").read_text().split()) if Path("/proc/cpuinfo").exists() else set()
    out: dict[str, dict[str, str | None]] = {"host": {}}
    if "avx512f" in flags:
        out["blas-skylakex"] = {"OPENBLAS_CORETYPE": "SkylakeX", "OPENBLAS_L2_SIZE": None}
    if "avx2" in flags:
        out["blas-haswell"] = {"OPENBLAS_CORETYPE": "Haswell"}
    out["generic"] = {
        "OPENBLAS_CORETYPE": "Prescott",
        "NUMBA_CPU_NAME": "generic",
        "NUMBA_CPU_FEATURES": "",
        "NPY_DISABLE_CPU_FEATURES": SIMD_OFF,
        "GLIBC_TUNABLES": GLIBC_OFF,
    }
    return out


def environment(changes: dict[str, str | None]) -> dict[str, str]:
    env = dict(os.environ)
    for key, value in changes.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    return env


def generated(folder: Path) -> dict[str, Path]:
    """A few generated scenarios (kinds, sizes and seeds none of the bundled ones have)."""
    out = {}
    for kind, drones, seed in (("forest", 8, 3), ("city", 6, 11), ("swap", 10, 5)):
        path = folder / f"{kind}{drones}_s{seed}.yaml"
        subprocess.run(
            [sys.executable, "-m", "solver", "generate", "--kind", kind, "--drones", str(drones),
             "--seed", str(seed), "--output", str(path)],
            cwd=ROOT, check=True, capture_output=True,
        )
        out[path.stem] = path
    return out


def run(dataset: Path, out: Path, env: dict[str, str], until: str) -> float:
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "solver", "run", str(dataset), "--out", str(out), "--until", until,
         "--quiet", "--set", "fidelity.runs=4", "--set", "fidelity.workers=1"],
        cwd=ROOT, env=env, check=True, capture_output=True,
    )
    return time.perf_counter() - t0


VOLATILE = re.compile(r"solve|wall", re.IGNORECASE)


def table(path: Path) -> pd.DataFrame:
    """A table without its volatile cells (solve and wall times)."""
    frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    frame = frame[[c for c in frame.columns if not VOLATILE.search(c)]]
    first = frame.columns[0] if len(frame.columns) else None
    if first is not None:
        frame = frame[~frame[first].str.contains(VOLATILE)]
    return frame.reset_index(drop=True)


def table_differences(a: Path, b: Path) -> list[str]:
    out = []
    for csv in sorted((a / "tables").glob("*.csv")):
        other = b / "tables" / csv.name
        if not other.exists():
            out.append(f"{csv.name}: missing")
            continue
        x, y = table(csv), table(other)
        if x.shape != y.shape:
            out.append(f"{csv.name}: {x.shape} against {y.shape}")
            continue
        cells = [
            f"row {r} {c}: {x.at[r, c]} / {y.at[r, c]}"
            for r in range(len(x)) for c in x.columns if x.at[r, c] != y.at[r, c]
        ]
        if cells:
            more = f" (+{len(cells) - 4})" if len(cells) > 4 else ""
            out.append(f"{csv.name}: " + "; ".join(cells[:4]) + more)
    return out


SKIP = re.compile(r"manifest|timing|solver\.json|strategies|/tables/|fidelity/metrics\.json|\.log$")


def artifact_differences(a: Path, b: Path) -> list[str]:
    """The artifacts (other than the tables and the files of wall times) whose bytes differ."""
    out = []
    for f in sorted(p for p in a.rglob("*") if p.is_file()):
        rel = f.relative_to(a).as_posix()
        if SKIP.search("/" + rel):
            continue
        g = b / rel
        if not g.exists() or f.read_bytes() != g.read_bytes():
            out.append(rel)
    return out


def astar_rates(rounds: int = 3) -> dict[str, float]:
    """Median A* expansions per second (``bench_paths.bench_astar``) with the kernels compiled
    for the host and for a generic x86-64, the two in turn, ``rounds`` times each."""
    code = "import bench_paths; print(bench_paths.bench_astar()['expansions_per_s'])"
    rates: dict[str, list[float]] = {"host": [], "generic": []}
    for _ in range(rounds):
        for name, env in (("host", {}), ("generic", {"NUMBA_CPU_NAME": "generic", "NUMBA_CPU_FEATURES": ""})):
            out = subprocess.run(
                [sys.executable, "-c", code], cwd=ROOT / "benchmarks", env=environment(env),
                check=True, capture_output=True, text=True,
            )
            rates[name].append(float(out.stdout.split()[-1]))
    return {name: sorted(r)[len(r) // 2] for name, r in rates.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--datasets", default="sanity,plane,swap,city")
    ap.add_argument("--generated", action="store_true", help="add three generated scenarios")
    ap.add_argument("--until", default="tables")
    ap.add_argument("--astar", action="store_true", help="also time A* compiled for host and generic")
    args = ap.parse_args()
    if args.astar:
        r = astar_rates()
        print(
            f"A* (bench_paths, 200x200x40): {r['host'] / 1e6:.2f} M expansions/s compiled for the host, "
            f"{r['generic'] / 1e6:.2f} M/s for a generic x86-64 "
            f"(host / generic {r['host'] / r['generic']:.2f})\n"
        )
    tg = targets()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cases = {name: ROOT / "data" / f"{name}.yaml" for name in args.datasets.split(",") if name}
        if args.generated:
            cases.update(generated(folder))
        for name, env in tg.items():  # compiles each target's numba kernels before the timing
            run(ROOT / "data" / "sanity.yaml", folder / "warm" / name, environment(env), "paths")
        for n, env in tg.items():
            print(f"- {n}: {env or 'the environment as the machine sets it'}")
        heads = " | ".join(f"{n} [s]" for n in tg)
        print(f"\n| dataset | {heads} | tables equal | other artifacts that differ |")
        print("|---|" + "---|" * len(tg) + "---|---|")
        notes = []
        for case, path in cases.items():
            seconds = {n: run(path, folder / case / n, environment(env), args.until) for n, env in tg.items()}
            ref = next(iter(tg))
            tables, others = [], []
            for n in list(tg)[1:]:
                diff = table_differences(folder / case / ref, folder / case / n)
                tables += [f"{case}, {n}: {d}" for d in diff]
                files = artifact_differences(folder / case / ref, folder / case / n)
                if files:
                    others.append(f"{n}: {', '.join(files)}")
            ratio = " | ".join(f"{seconds[n]:.1f}" for n in tg)
            same = "yes" if not tables else "no"
            print(f"| {case} | {ratio} | {same} | {'; '.join(others) or '-'} |")
            notes += tables
        if notes:
            print("\ntables that differ:")
            for line in notes:
                print(f"- {line}")


if __name__ == "__main__":
    main()
