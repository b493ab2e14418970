"""Every row of the bad-input table in docs/bad-input.md, run through the command line.

The table (docs/bad-input.md, "Every kind of bad input") is the specification: each row has an id, the
exit status and a fragment of the one line the user gets. This module has one case per id that
builds that input; a test checks that the two lists are the same, and each case checks its row:
the status, one line on stderr holding the fragment, no traceback, and for status 2 nothing
written or overwritten (an earlier run's folder, the scenario file and a file that ``generate``
would replace are compared byte for byte).
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from solver.cli import main
from tests.conftest import BASE, REPO

TABLE_FILE = REPO / "docs" / "bad-input.md"
ROW = re.compile(r"^\| `([a-z0-9-]+)` \|(.*)\| (\d+) \| `([^`]+)` \|\s*$")


def _table() -> dict[str, tuple[int, str]]:
    rows = {}
    for line in TABLE_FILE.read_text(encoding="utf-8").splitlines():
        m = ROW.match(line)
        if m:
            assert m.group(1) not in rows, f"docs/bad-input.md: row {m.group(1)} twice"
            rows[m.group(1)] = (int(m.group(3)), m.group(4))
    return rows


TABLE = _table()


def _yaml(tmp: Path, mutate: Callable[[dict], object] | None = None, name: str = "s.yaml") -> str:
    data = copy.deepcopy(BASE)
    if mutate is not None:
        mutate(data)
    path = tmp / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return str(path)


def _text(tmp: Path, text: str | bytes) -> str:
    path = tmp / "s.yaml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return str(path)


def _run(tmp: Path, mutate=None, *extra: str) -> list[str]:
    return ["run", _yaml(tmp, mutate), "--until", "scenario", *extra]


def _drone(k: int, **fields) -> Callable[[dict], object]:
    return lambda d: d["drones"][k].update(fields)


def _bomb() -> str:
    lines = ["name: tiny", "description:", "  - &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"  - &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 8)]
    return "\n".join(lines) + "\n"


def _walled(d: dict) -> None:
    d["obstacles"] = [
        {"type": "box", "min": [30, 75, 0], "max": [70, 80, 40]},
        {"type": "box", "min": [30, 75, 0], "max": [35, 100, 40]},
        {"type": "box", "min": [65, 75, 0], "max": [70, 100, 40]},
    ]


def _many_drones(d: dict) -> None:
    d["drones"] = [{"id": f"D{k}", "start": [5, 5, 20], "goal": [95, 95, 20]} for k in range(1001)]


def _two_d(d: dict) -> None:
    d["world"] = {"bounds": {"min": [0, 0], "max": [100, 100]}, "resolution": 5.0, "dimension": 2}
    d["obstacles"] = []
    d["drones"] = [{"id": "A", "start": [5, 50, 20], "goal": [95, 50]}]


CASES: dict[str, Callable[[Path], list[str]]] = {
    # the file
    "missing-file": lambda t: ["run", str(t / "nope.yaml")],
    "directory": lambda t: ["run", str(t)],
    "too-large": lambda t: ["run", _text(t, "name: x\n" + "#" * 2_100_000 + "\n")],
    "not-utf8": lambda t: ["run", _text(t, b"name: \xff\xfe\n")],
    "yaml-syntax": lambda t: ["run", _text(t, "name: tiny\nworld: [unclosed\n")],
    "duplicate-key": lambda t: ["run", _text(t, "name: a\nname: b\n")],
    "alias-bomb": lambda t: ["run", _text(t, _bomb())],
    "alias-cycle": lambda t: ["run", _text(t, "name: tiny\ndescription: &a [1, *a]\n")],
    "deep-nesting": lambda t: ["run", _text(t, "name: " + "[" * 3000 + "]" * 3000 + "\n")],
    "empty": lambda t: ["run", _text(t, "# nothing but a comment\n")],
    "not-mapping": lambda t: ["run", _text(t, "- name: tiny\n")],
    # keys and types
    "missing-key": lambda t: _run(t, lambda d: d.pop("safety")),
    "unknown-key": lambda t: _run(t, lambda d: d["safety"].update(separaton=1)),
    "wrong-type": lambda t: _run(t, lambda d: d["drone_defaults"].update(v_max="fast")),
    "boolean-as-number": lambda t: _run(t, lambda d: d["drone_defaults"].update(v_max=True)),
    "nan": lambda t: _run(t, lambda d: d["drone_defaults"].update(v_max=float("nan"))),
    "infinite": lambda t: _run(t, lambda d: d["safety"].update(separation=float("inf"))),
    "huge-number": lambda t: _run(t, lambda d: d["drone_defaults"].update(a_max=1e300)),
    "huge-integer": lambda t: _run(t, lambda d: d["drone_defaults"].update(a_max=10**400)),
    "long-text": lambda t: _run(t, lambda d: d.update(description="x" * 20_000)),
    # values
    "non-positive-limit": lambda t: _run(t, _drone(1, v_max=0)),
    "non-positive-resolution": lambda t: _run(t, lambda d: d["world"].update(resolution=-5)),
    "non-positive-radius": lambda t: _run(t, lambda d: d["obstacles"][0].update(radius=0)),
    "negative-safety": lambda t: _run(t, lambda d: d["safety"].update(separation=-1)),
    "inverted-bounds": lambda t: _run(t, lambda d: d["world"]["bounds"].update(min=[100, 0, 0], max=[0, 100, 40])),
    "inverted-box": lambda t: _run(t, lambda d: d["obstacles"][1].update(min=[30, 90, 20], max=[10, 70, 0])),
    "unknown-obstacle-type": lambda t: _run(t, lambda d: d["obstacles"][0].update(type="cylindre")),
    "point-2d-in-3d": lambda t: _run(t, _drone(0, start=[5, 50])),
    "point-3d-in-2d": lambda t: _run(t, _two_d),
    "start-outside-world": lambda t: _run(t, _drone(0, start=[-1, 50, 20])),
    "goal-inside-obstacle": lambda t: _run(t, _drone(0, goal=[50, 50, 20])),
    "station-too-close": lambda t: _run(t, _drone(0, goal=[50, 38, 20])),
    "start-equals-goal": lambda t: _run(t, _drone(0, goal=[5, 50, 20])),
    "duplicate-id": lambda t: _run(t, _drone(1, id="A")),
    "too-many-drones": lambda t: _run(t, _many_drones),
    "window-closes-first": lambda t: _run(t, _drone(0, earliest_departure=10, latest_departure=5)),
    "v-min-above-v-max": lambda t: _run(t, _drone(0, v_min=12)),
    "coupling-unknown-type": lambda t: _run(
        t, lambda d: d.update(couplings=[{"type": "radio_silence", "drones": ["A", "B"], "obstacle": 0}])
    ),
    "coupling-unknown-drone": lambda t: _run(
        t, lambda d: d.update(couplings=[{"type": "line_of_sight_blocked", "drones": ["A", "Z"], "obstacle": 0}])
    ),
    "coupling-unknown-obstacle": lambda t: _run(
        t, lambda d: d.update(couplings=[{"type": "line_of_sight_blocked", "drones": ["A", "B"], "obstacle": 9}])
    ),
    "unknown-objective": lambda t: _run(t, lambda d: d.update(objective="fastest")),
    "undeclared-parameter": lambda t: _run(
        t, lambda d: d.update(parameters={"vB": 8}) or d["drones"][1].update(v_max="${vA}")
    ),
    "name-escapes-outputs": lambda t: _run(t, lambda d: d.update(name="../../etc")),
    "grid-too-large": lambda t: _run(t, lambda d: d["world"].update(resolution=0.01)),
    "bad-settings-block": lambda t: _run(t, lambda d: d.update(settings={"paths": {"climb_wieght": 2}})),
    # the command line
    "set-unknown-stage": lambda t: _run(t, None, "--set", "pahts.climb_weight=2"),
    "set-unknown-key": lambda t: _run(t, None, "--set", "paths.climb_wieght=2"),
    "set-renamed-key": lambda t: _run(t, None, "--set", "schedule.buffer=1"),
    "set-wrong-type": lambda t: _run(t, None, "--set", "paths.climb_weight=steep"),
    "set-out-of-range": lambda t: _run(t, None, "--set", "fidelity.runs=0"),
    "set-no-value": lambda t: _run(t, None, "--set", "paths.climb_weight"),
    "param-unknown-path": lambda t: ["sweep", _yaml(t), "--param", "safety.seperation=5,10"],
    "param-unknown-drone": lambda t: ["sweep", _yaml(t), "--param", "drones.Z.v_max=5,10"],
    "param-wrong-type": lambda t: ["sweep", _yaml(t), "--param", "safety.separation=near,far"],
    "param-too-many-values": lambda t: ["sweep", _yaml(t), "--param", "safety.separation=0:1e9:1e-3"],
    "out-is-a-file": lambda t: _run(t, None, "--out", _yaml(t, name="other.yaml")),
    "templates-missing": lambda t: _run(t, None, "--templates", str(t / "nowhere")),
    "unknown-argument-value": lambda t: ["run", _yaml(t), "--until", "everything"],
    "only-without-upstream": lambda t: ["run", _yaml(t), "--only", "schedule", "--out", str(t / "fresh")],
    "generate-bad-count": lambda t: ["generate", "--kind", "forest", "--drones", "0", "--seed", "1",
                                     "-o", str(t / "outputs" / "existing.yaml")],
    "generate-bad-seed": lambda t: ["generate", "--kind", "forest", "--drones", "3", "--seed", "-1",
                                    "-o", str(t / "outputs" / "existing.yaml")],
    # solver export (outputs/tiny holds an earlier run's paths stage only)
    "export-no-trajectory": lambda t: ["export", str(t / "outputs" / "tiny"), "--format", "crazyswarm"],
    "export-unknown-format": lambda t: ["export", str(t / "outputs" / "tiny"), "--format", "kml"],
    "export-origin-out-of-range": lambda t: [
        "export", str(t / "outputs" / "tiny"), "--format", "qgc", "--origin", "95,8.5,400"
    ],
    "export-origin-not-three-numbers": lambda t: [
        "export", str(t / "outputs" / "tiny"), "--format", "qgc", "--origin", "47.4,8.5"
    ],
    "export-qgc-without-origin": lambda t: ["export", str(t / "outputs" / "tiny"), "--format", "qgc"],
    "export-option-of-another-format": lambda t: [
        "export", str(t / "outputs" / "tiny"), "--format", "crazyswarm", "--rate", "20"
    ],
    # valid problems without a solution
    "walled-off-goal": lambda t: ["run", _yaml(t, _walled), "--until", "paths"],
    "impossible-deadlines": lambda t: ["run", _yaml(t, _drone(0, latest_arrival=3.0)), "--until", "schedule"],
    "limits-beyond-stretch": lambda t: [
        "run", _yaml(t), "--until", "trajectory", "--set", "schedule.accel_reserve=0",
        "--set", "schedule.speed_reserve=0", "--set", "trajectory.method=minsnap",
        "--set", "trajectory.max_stretch=1",
    ],
}




def _no_timetable(t: Path, mp: pytest.MonkeyPatch) -> list[str]:
    """HiGHS stopping without a solution (at its time limit, say): forced, since a real one
    depends on the machine's speed."""
    from solver.stages.schedule import milp

    mp.setattr(milp, "solve_status", lambda model, solver: ("no_solution", float("nan")))
    return ["run", _yaml(t), "--until", "schedule"]


def _clarabel_fails(t: Path, mp: pytest.MonkeyPatch) -> list[str]:
    """Clarabel raising on every QP of the minimum-snap ablation (the drones need the QP: a tight
    acceleration limit)."""
    import cvxpy

    def fail(self, *args, **kwargs):
        raise cvxpy.error.SolverError("Solver 'CLARABEL' failed. Try another solver")

    mp.setattr(cvxpy.Problem, "solve", fail)
    return [
        "run", _yaml(t, lambda d: d["drone_defaults"].update(a_max=0.5)), "--until", "trajectory",
        "--set", "trajectory.method=minsnap",
    ]


def _die(k: int):
    import os

    os._exit(9)  # what the kernel's out-of-memory killer leaves: no exception, no result


def _worker_dies(t: Path, mp: pytest.MonkeyPatch) -> list[str]:
    from solver.stages.paths import search

    mp.setattr(search, "plan_shared", _die)
    return ["run", _yaml(t), "--until", "paths", "--set", "paths.workers=2"]


FAULTS: dict[str, Callable[[Path, pytest.MonkeyPatch], list[str]]] = {
    "solver-gives-up": _no_timetable,
    "clarabel-fails": _clarabel_fails,
    "worker-dies": _worker_dies,
}


def test_every_row_of_the_table_has_a_case_and_every_case_a_row():
    assert len(TABLE) >= 60
    assert sorted(TABLE) == sorted([*CASES, *FAULTS])


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("case", sorted([*CASES, *FAULTS]))
def test_bad_input_row(case, tmp_path, monkeypatch, capsys):
    status, fragment = TABLE[case]
    monkeypatch.chdir(tmp_path)
    # what an earlier run left, which a refused input must leave alone
    earlier = tmp_path / "outputs" / "tiny" / "paths"
    earlier.mkdir(parents=True)
    (earlier / "manifest.json").write_text('{"stage": "paths"}')
    (tmp_path / "outputs" / "existing.yaml").write_text("name: kept\n")
    argv = FAULTS[case](tmp_path, monkeypatch) if case in FAULTS else CASES[case](tmp_path)
    before = _snapshot(tmp_path)
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1] if err.strip() else ""
    assert code == status, err
    assert "Traceback" not in err
    assert fragment in last, last
    if status == 2:
        assert err.count("\n") == 1, err
        assert _snapshot(tmp_path) == before
    else:
        assert last.startswith("error: ")

