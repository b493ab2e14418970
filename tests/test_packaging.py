"""A non-editable install (a wheel built by pip from a copy of the sources, installed into a
folder of its own) writes a report: the templates ship inside the package."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
QUICK = ["safety.margin=0", "fidelity.runs=2", "sensitivity.enabled=false", "animations.max_frames=20",
         "figures.formats=png", "figures.dpi=50", "report.pdf=off"]
"""The whole pipeline, each stage at its cheapest: what is tested is that the install writes."""


@pytest.mark.slow
def test_a_non_editable_install_runs_the_pipeline_to_a_report(tmp_path):
    src = tmp_path / "src"  # pip builds in the tree it is given: a copy, not this checkout
    shutil.copytree(ROOT / "solver", src / "solver", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    site = tmp_path / "site"
    pip = subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(src)],
        capture_output=True, text=True,
    )
    if pip.returncode != 0 and "Could not find a version that satisfies the requirement setuptools" in pip.stderr:
        pytest.skip("pip cannot fetch setuptools for the build (no package index)")
    assert pip.returncode == 0, pip.stderr
    shutil.rmtree(src)  # nothing of the sources is left to import from
    # numba would compile the kernels afresh for the new location (half the test's time): they
    # run as Python here, the same code (each kernel's own tests test it compiled)
    env = {**os.environ, "PYTHONPATH": str(site), "LC_ALL": "C.UTF-8", "LANG": "C.UTF-8", "NUMBA_DISABLE_JIT": "1"}
    where = subprocess.run(
        [sys.executable, "-c", "import solver; print(solver.__file__)"],
        cwd=tmp_path, env=env, capture_output=True, text=True, check=True,
    )
    assert Path(where.stdout.strip()).is_relative_to(site)
    out = tmp_path / "out"
    run = subprocess.run(
        [sys.executable, "-m", "solver", "run", str(ROOT / "data" / "sanity.yaml"), "--out", str(out),
         *[arg for item in QUICK for arg in ("--set", item)]],
        cwd=tmp_path, env=env, capture_output=True, text=True,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    report = (out / "report" / "report.md").read_text()
    assert report.startswith("#") and "{{" not in report and "{%" not in report
    assert (out / "report" / "report.tex").exists() and (out / "index.html").exists()
