"""The command line: exit statuses, one-line errors, nothing written on bad input."""

from __future__ import annotations

import copy
import subprocess
import sys

import pytest
import yaml

from solver.cli import main
from tests.conftest import DATA, REPO


def _write(tmp_path, data, name="s.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def _tree(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_run_writes_every_stage_into_the_default_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    cheap = ["fidelity.runs=1", "fidelity.workers=1", "animations.max_frames=20", "safety.margin=0", "report.pdf=off",
             "report.docx=false", "figures.dpi=50"]  # every stage writes; the PDF, the Word copy and the margin loop have tests of their own
    assert main(["run", str(DATA / "sanity.yaml"), *[a for item in cheap for a in ("--set", item)]]) == 0
    out = tmp_path / "outputs" / "sanity"
    for rel in [
        "scenario/scenario.yaml",
        "paths/waypoints.csv",
        "paths/grid_paths.csv",
        "paths/stats.csv",
        "paths/manifest.json",
        "paths/config.json",
        "conflicts/conflicts.csv",
        "conflicts/summary.csv",
        "fidelity/metrics.json",
        "animations/flight.mp4",
        "animations/flight.gif",
        "figures/top_view.pdf",
        "figures/index.json",
    ]:
        assert (out / rel).is_file(), rel
    err = capsys.readouterr().err
    assert "paths" in err and "conflicts" in err and " s " in err
    head = (out / "paths" / "waypoints.csv").read_text().splitlines()[0]
    assert head == "drone,k,x,y,z"
    head = (out / "conflicts" / "conflicts.csv").read_text().splitlines()[0]
    assert head.startswith("drone_i,drone_j,box,a1,a2,b1,b2,min_distance,x,y,z")


@pytest.mark.parametrize(
    "mutate,match",
    [
        (lambda d: d["drones"][0].update(start=[-1, 50, 20]), "lies outside world.bounds"),
        (lambda d: d.update(name="../../etc"), "is not a plain name"),
        (lambda d: d["world"].update(resolution=1e-4), "world.resolution"),
        (lambda d: d["safety"].update(separaton=1), "did you mean 'separation'"),
    ],
)
def test_bad_scenario_one_line_status_2_nothing_written(tiny, tmp_path, monkeypatch, capsys, mutate, match):
    monkeypatch.chdir(tmp_path)
    data = copy.deepcopy(tiny)
    mutate(data)
    path = _write(tmp_path, data)
    before = _tree(tmp_path)
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and match in err
    assert "Traceback" not in err
    assert _tree(tmp_path) == before


def test_bad_input_does_not_overwrite_earlier_results(tiny, tmp_path, capsys):
    path = _write(tmp_path, tiny)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--until", "trajectory",
                 "--set", "safety.margin=0"]) == 0
    snapshot = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert main(["run", str(path), "--out", str(out), "--set", "paths.nope=1"]) == 2
    tiny["drones"][0]["v_max"] = "fast"
    _write(tmp_path, tiny)
    assert main(["run", str(path), "--out", str(out)]) == 2
    assert snapshot == {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}


def test_walled_off_goal_exits_3_naming_the_drone(tiny, tmp_path, capsys):
    tiny["obstacles"] = [
        {"type": "box", "min": [30, 75, 0], "max": [70, 80, 40]},
        {"type": "box", "min": [30, 75, 0], "max": [35, 100, 40]},
        {"type": "box", "min": [65, 75, 0], "max": [70, 100, 40]},
    ]
    tiny["drones"][1]["goal"] = [50, 95, 20]
    path = _write(tmp_path, tiny)
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 3
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("error: drone B: goal (50.0, 95.0, 20.0) cannot be reached")


def test_yaml_error_and_empty_file(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    assert main(["validate", str(bad)]) == 2
    assert "YAML syntax error at line 2" in capsys.readouterr().err
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert main(["validate", str(empty)]) == 2
    assert "the file is empty" in capsys.readouterr().err


def test_validate_prints_a_summary(capsys):
    assert main(["validate", str(DATA / "city.yaml")]) == 0
    out = capsys.readouterr().out
    assert "valid scenario 'city' (3D)" in out and "8 drones" not in out
    assert "drones     8" in out and "120 x 120 x 24" in out and "10 boxes, 3 cylinders" in out
    assert len(out.splitlines()) <= 24


def test_generate_is_deterministic_and_valid(tmp_path, capsys):
    a, b, c = tmp_path / "a.yaml", tmp_path / "b.yaml", tmp_path / "c.yaml"
    for kind in ("forest", "city", "swap"):
        assert main(["generate", "--kind", kind, "--drones", "6", "--seed", "5", "-o", str(a)]) == 0
        assert main(["generate", "--kind", kind, "--drones", "6", "--seed", "5", "-o", str(b)]) == 0
        assert main(["generate", "--kind", kind, "--drones", "6", "--seed", "6", "-o", str(c)]) == 0
        assert a.read_bytes() == b.read_bytes() != c.read_bytes()
        assert main(["validate", str(a)]) == 0
    data = yaml.safe_load(a.read_text())
    assert len(data["drones"]) == 6


def test_generate_forest_benchmark_shape(tmp_path):
    out = tmp_path / "f.yaml"
    assert (
        main(
            [
                "generate",
                "--kind",
                "forest",
                "--drones",
                "50",
                "--obstacles",
                "45",
                "--seed",
                "1",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    data = yaml.safe_load(out.read_text())
    assert len(data["drones"]) == 50 and len(data["obstacles"]) == 45
    assert data["world"]["bounds"]["max"] == [1500.0, 1500.0, 120.0] and data["world"]["resolution"] == 5.0


def test_generate_refuses_bad_counts(tmp_path, capsys):
    assert (
        main(["generate", "--kind", "swap", "--drones", "0", "--seed", "1", "-o", str(tmp_path / "x.yaml")])
        == 2
    )
    assert "--drones must be in 1..1000" in capsys.readouterr().err
    assert not (tmp_path / "x.yaml").exists()


def test_argument_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["run", "x.yaml", "--until", "nowhere"])
    assert exc.value.code == 2


def test_validate_and_generate_load_no_stage(tmp_path):
    """Checking a file loads the scenario's modules only: no solver, plotting or compiled kernels."""
    code = (
        "import sys; from solver.cli import main; "
        f"assert main(['validate', {str(DATA / 'city.yaml')!r}]) == 0; "
        f"assert main(['generate', '--kind', 'swap', '--drones', '3', '--seed', '1', '-o', {str(tmp_path / 'g.yaml')!r}]) == 0; "
        "heavy = {'matplotlib', 'pulp', 'numba', 'cvxpy', 'pandas', 'plotly', 'highspy', 'filterpy', 'jinja2'}; "
        "print(sorted({m.split('.')[0] for m in sys.modules} & heavy))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[]"


def test_every_registered_stage_loads_under_its_name():
    from solver.pipeline import STAGES
    from solver.pipeline.registry import STAGE_NAMES

    assert tuple(s.name for s in STAGES) == STAGE_NAMES


def test_module_entry_point_runs(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "solver", "validate", str(DATA / "sanity.yaml")],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert proc.returncode == 0 and "valid scenario 'sanity'" in proc.stdout
    proc = subprocess.run(
        [sys.executable, "-m", "solver", "validate", str(tmp_path / "missing.yaml")],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "no such file" in proc.stderr


def test_impossible_deadlines_exit_3_naming_the_drones(tiny, tmp_path, capsys):
    tiny["drones"][0]["latest_arrival"] = 5.0  # 90 m at 10 m/s from rest cannot take 5 s
    path = _write(tmp_path, tiny)
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 3
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("error: drone A: even flying alone at full speed it cannot meet its window")


def test_schedule_outputs_and_strategy_setting(tmp_path, capsys):
    out = tmp_path / "o"
    args = ["run", str(DATA / "sanity.yaml"), "--out", str(out), "--until", "schedule", "--set", "safety.margin=0"]
    assert main([*args, "--set", "schedule.strategy=none"]) == 0
    for name in [
        "schedule.csv",
        "solver.json",
        "boxes.csv",
        "verification.csv",
        "strategies.csv",
        "drones.csv",
    ]:
        assert (out / "schedule" / name).is_file(), name
    head = (out / "schedule" / "schedule.csv").read_text().splitlines()[0]
    assert head == "drone,k,x,y,z,s,t"
    assert "VIOLATIONS" in capsys.readouterr().err
    assert main([*args, "--set", "schedule.strategy=fast"]) == 2
    assert "schedule.strategy must be one of milp, prioritized, baseline, none" in capsys.readouterr().err


def test_trajectory_samples_follow_the_contract(tmp_path):
    import numpy as np
    import pandas as pd

    from solver.scenario import load_scenario

    out = tmp_path / "o"
    assert main(["run", str(DATA / "sanity.yaml"), "--out", str(out), "--quiet", "--until", "trajectory",
                 "--set", "safety.margin=0"]) == 0
    df = pd.read_csv(out / "trajectory" / "samples.csv", dtype={"drone": str})
    assert list(df.columns) == ["drone", "t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az"]
    scenario = load_scenario(DATA / "sanity.yaml")
    for d in scenario.drones:
        rows = df[df["drone"] == d.id]
        t = rows["t"].to_numpy()
        assert np.allclose(np.diff(t)[:-1], 0.05) and 0 < t[-1] - t[-2] <= 0.05 + 1e-9
        first, last = rows.iloc[0], rows.iloc[-1]
        assert np.allclose(first[["x", "y", "z"]].to_numpy(float), d.start, atol=1e-6)
        assert np.allclose(last[["x", "y", "z"]].to_numpy(float), d.goal, atol=1e-6)
        # at rest (the time-optimal flight leaves and arrives at full acceleration)
        assert np.abs(first[["vx", "vy", "vz"]].to_numpy(float)).max() <= 1e-6
        assert np.abs(last[["vx", "vy", "vz"]].to_numpy(float)).max() <= 1e-6
        speed = np.linalg.norm(rows[["vx", "vy", "vz"]].to_numpy(float), axis=1)
        assert speed.max() <= d.v_max + 1e-6
    for name in ["polynomials.json", "stats.csv", "verification.csv"]:
        assert (out / "trajectory" / name).is_file()
    assert len(pd.read_csv(out / "trajectory" / "verification.csv")) == 0


def test_validate_shows_fixed_speed_drones_couplings_and_the_study(capsys):
    assert main(["validate", str(DATA / "shenzhen2023c.yaml")]) == 0
    out = capsys.readouterr().out
    assert "fixed speed 10 m/s, turning radius >= 30 m" in out
    assert "coupling   line_of_sight_blocked: A and B, obstacle 0" in out
    assert "study      Q1, Q2, Q3, Q4, Q5" in out
